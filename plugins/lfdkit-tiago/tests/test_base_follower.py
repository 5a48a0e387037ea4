"""Differential-drive base follower (thesis Algorithm 3, kinematics (5.47)) on a walking path."""

from __future__ import annotations

import numpy as np
import pybullet as p

from lfdkit_tiago.base_follower import (
    BaseFollowerParams,
    follow_command,
    follow_path,
    integrate_unicycle,
    walking_path,
    wheel_speeds,
    wrap,
)


def test_branches_of_algorithm_3():
    prm = BaseFollowerParams()
    assert follow_command(np.zeros(3), np.array([0.01, 0, 0.5]), prm)[2] == "align"
    v, w, br = follow_command(np.zeros(3), np.array([-0.3, 0.02, 0.0]), prm)
    assert br == "backward" and v < 0 and w < 0  # rear turns towards the slightly-left goal
    v, w, br = follow_command(np.zeros(3), np.array([1.0, 1.0, 0.0]), prm)
    assert br == "forward" and v > 0 and w > 0


def test_follows_walking_path_with_turns_and_backward_steps():
    dt = 0.02
    path = walking_path(dt)
    poses, cmds, branches = follow_path(path, dt)
    pos_err = np.linalg.norm(poses[:, :2] - path[:, :2], axis=1)
    yaw_err = np.abs([wrap(a - b) for a, b in zip(poses[:, 2], path[:, 2])])
    assert np.sqrt(np.mean(pos_err**2)) < 0.15  # m
    assert pos_err.max() < 0.35
    assert np.median(yaw_err) < 0.15
    assert pos_err[-1] < 0.06 and yaw_err[-1] < 0.05
    assert "backward" in branches and np.min(cmds[:, 0]) < 0
    # no lateral motion: the non-holonomic constraint ydot cos th - xdot sin th = 0 holds
    d = np.diff(poses, axis=0)
    lateral = d[:, 1] * np.cos(poses[:-1, 2]) - d[:, 0] * np.sin(poses[:-1, 2])
    assert np.max(np.abs(lateral)) < 0.02 * dt * 10


def test_wheel_speeds_invert_the_kinematics():
    wl, wr = wheel_speeds(0.4, 0.7)
    r, L = 0.0985, 0.4044
    assert abs(r * (wl + wr) / 2 - 0.4) < 1e-12 and abs(r * (wr - wl) / L - 0.7) < 1e-12


def test_pybullet_base_drives_with_the_wheels(cid):
    from lfdkit_tiago.kinematics import HOME_Q
    from lfdkit_tiago.sim import TiagoSim

    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    p.createMultiBody(0, plane, physicsClientId=cid)
    sim = TiagoSim(cid, fixed_base=False, q0=HOME_Q)
    sim.hold()
    dt = 1.0 / 240.0
    for _ in range(120):
        p.stepSimulation(physicsClientId=cid)
    start = sim.base_xyyaw()
    ref = integrate_unicycle(start, 0.3, 0.0, 2.0)
    for _ in range(int(2.0 / dt)):
        wl, wr = wheel_speeds(0.3, 0.0)
        sim.set_wheels(wl, wr)
        p.stepSimulation(physicsClientId=cid)
    end = sim.base_xyyaw()
    assert np.linalg.norm(end[:2] - ref[:2]) < 0.08
    assert abs(wrap(end[2] - start[2])) < 0.05


def test_plot_like_fig_5_21(tmp_path):
    from lfdkit_tiago.base_plot import plot_base_following

    assert plot_base_following(tmp_path / "base.png").stat().st_size > 10_000
