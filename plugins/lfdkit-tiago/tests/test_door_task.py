"""Door scene and the door-opening run (admittance + WBC in PyBullet).

The full run is the slowest test here (~10-30 s on 2 busy cores): a short 3 s opening.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from lfdkit_tiago.door import DoorParams, DoorSim, arc_pose, door_layout, fit_door_radius, grasp_rotation, task_to_world, world_to_task
from lfdkit_tiago.door_task import AnalyticDoorPolicy, DoorRunConfig, run_door


def test_task_frame_round_trip_and_handle_on_the_arc(cid):
    prm = DoorParams(radius=0.55)
    lay = door_layout(prm)
    door = DoorSim(cid, prm)
    Rg = grasp_rotation(lay)
    for phi in (0.0, 0.4, 1.2):
        p.resetJointState(door.body, door.hinge_joint, phi, physicsClientId=cid)
        pos, R = task_to_world(lay, Rg, arc_pose(0.55, phi))
        np.testing.assert_allclose(door.handle_pose()[0], pos, atol=1e-6)
        np.testing.assert_allclose(world_to_task(lay, Rg, pos, R), arc_pose(0.55, phi), atol=1e-9)


def test_radius_fit_from_partial_arc():
    th = np.linspace(0.0, 0.5, 12)
    xzt = arc_pose(0.62, th)
    assert fit_door_radius(xzt[:2, 0], xzt[:2, 1]) is None  # too little data
    assert abs(fit_door_radius(xzt[:, 0], xzt[:, 1]) - 0.62) < 1e-9


def test_hinge_damping_resists(cid):
    door = DoorSim(cid, DoorParams(radius=0.5, hinge_damping=5.0, hinge_friction=0.0))
    p.resetJointState(door.body, door.hinge_joint, 0.0, 1.0, physicsClientId=cid)
    for _ in range(120):
        door.apply_damping()
        p.stepSimulation(physicsClientId=cid)
    assert 0.0 < door.rate() < 0.8


def test_opens_an_unseen_door_with_a_mismatched_policy(tmp_path):
    # the policy knows a 0.55 m door; the door has 0.45 m; the adapt callback sees the motion
    calls = []

    def adapt(phases, poses):
        calls.append(len(phases))
        # after a few observations, swap in the policy of the door seen so far
        return AnalyticDoorPolicy(fit) if (fit := fit_door_radius(poses[:, 0], poses[:, 1])) else None

    cfg = DoorRunConfig(door=DoorParams(radius=0.45), duration=3.0, settle=0.5, frames=1, image_size=(64, 48))
    res = run_door(AnalyticDoorPolicy(0.55), cfg, tmp_path, adapt=adapt)
    m = res.metrics()
    assert abs(m["door_angle_deg"] - 80.0) < 5.0
    assert m["joint_limit_violations"] == 0
    assert m["ee_tracking_rmse_m"] < 0.05
    assert abs(m["door_radius_fit_m"] - 0.45) < 0.02
    assert calls and calls == sorted(calls)
    assert m["policy_adaptations"] > 0
    assert len(res.frames) == 2 and all((tmp_path / f).exists() for f in [f.split("/")[-1] for f in res.frames])
    assert math.isfinite(m["wbc_tick_median_ms"])
