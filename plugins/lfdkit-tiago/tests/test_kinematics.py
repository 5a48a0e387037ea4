"""pytorch-kinematics FK and Jacobians of lfdkit's TIAGo URDF against PyBullet."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from lfdkit_tiago.kinematics import EE_LINK, ELBOW_LINK, FT_LINK, HOME_Q, Kinematics
from lfdkit_tiago.sim import TiagoSim
from lfdkit_tiago.urdf_gen import urdf_path, urdf_text


def _random_q(sim: TiagoSim, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(sim.q_lower, sim.q_upper, size=(n, len(sim.q_lower)))


def _bullet_frame_jacobian(sim: TiagoSim, link: str) -> np.ndarray:
    li = sim.link_index[link]
    st = p.getLinkState(sim.body, li, computeForwardKinematics=True, physicsClientId=sim.cid)
    local = [0.0, 0.0, 0.0]  # the link frame origin (localPosition is in the link frame)
    qs = [s[0] for s in p.getJointStates(sim.body, sim.movable, physicsClientId=sim.cid)]
    z = [0.0] * len(qs)
    jl, ja = p.calculateJacobian(sim.body, li, local, qs, z, z, physicsClientId=sim.cid)
    cols = [sim.movable.index(j) for j in sim.ub]
    return np.vstack([np.array(jl)[:, cols], np.array(ja)[:, cols]])


def test_packaged_urdf_matches_generator():
    assert urdf_path().read_text() == urdf_text()


def test_reference_poses_match_the_fact_sheet(cid):
    kin = Kinematics("arm_tool_link")
    q = np.zeros(8)
    np.testing.assert_allclose(kin.fk(q)[0, :3, 3], [0.1141, -0.7805, 0.7065], atol=1e-3)
    np.testing.assert_allclose(kin.fk(HOME_Q)[0, :3, 3], [0.1479, 0.1596, 0.6192], atol=1e-3)


@pytest.mark.parametrize("link", [EE_LINK, FT_LINK, ELBOW_LINK])
def test_fk_and_jacobian_match_pybullet(cid, link):
    sim = TiagoSim(cid)
    kin = Kinematics(link)
    qs = _random_q(sim, np.random.default_rng(0), 16)
    poses, jacs = kin.fk_and_jacobian(qs)  # batched
    np.testing.assert_allclose(kin.fk(qs), poses, atol=1e-12)
    for q, T, J in zip(qs, poses, jacs):
        sim.reset_q(q)
        pos, rot = sim.link_pose(link)
        # PyBullet's link frame state is float32-rounded only in its quaternion output
        assert np.max(np.abs(T[:3, 3] - pos)) < 1e-6
        assert np.max(np.abs(T[:3, :3] - rot)) < 1e-6
        assert np.max(np.abs(J - _bullet_frame_jacobian(sim, link))) < 1e-6


def test_point_jacobian_matches_pytorch_kinematics(cid):
    sim = TiagoSim(cid)
    kin = Kinematics(ELBOW_LINK)
    q = _random_q(sim, np.random.default_rng(1), 1)[0]
    sim.reset_q(q)
    T, J = kin.fk_and_jacobian(q)
    off = np.array([0.03, -0.02, 0.05])  # a point fixed in the link, link axes
    pw = T[0, :3, 3] + T[0, :3, :3] @ off
    expected = J[0, :3] - np.cross(pw - T[0, :3, 3], J[0, 3:].T).T  # v_p = v_o + w x r
    np.testing.assert_allclose(sim.point_jacobian(sim.link_index[ELBOW_LINK], pw), expected, atol=1e-6)


def test_controller_kinematics_sources_agree(cid):
    from lfdkit_tiago.controller import UpperBodyController

    sim = TiagoSim(cid, q0=HOME_Q)
    a = UpperBodyController(sim, kinematics="pytorch_kinematics").state()
    b = UpperBodyController(sim, kinematics="pybullet").state()
    assert np.max(np.abs(a.ee_pose - b.ee_pose)) < 1e-6
    assert np.max(np.abs(a.ee_jac - b.ee_jac)) < 1e-6
