"""The kinematic human model and generated motions (lfdkit_xsens.motion)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit_xsens.motion import RATIOS, HumanModel, elbow_angle, limb, pose, spiral, walk
from lfdkit_xsens.rotations import matrix_to_quat, quat_to_matrix, rot_y, rot_z
from lfdkit_xsens.segments import segment_index as si


@pytest.fixture(scope="module")
def spiral_motion():
    return spiral(duration=4.0, rate=30.0)


@pytest.fixture(scope="module")
def walk_motion():
    return walk(duration=20.0, rate=20.0)


def test_quaternion_conversion_round_trips():
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q *= np.sign(q[0])
        assert np.allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)
    assert np.allclose(quat_to_matrix(matrix_to_quat(rot_z(3.0) @ rot_y(-2.0))), rot_z(3.0) @ rot_y(-2.0))


def test_neutral_pose_matches_the_anthropometric_table():
    m = HumanModel(1.80)
    p, R = pose(m, np.array([0.0, 0.0, RATIOS["hip_height"] * 1.8]), 0.0)
    H = 1.8
    assert p[si("Right Upper Arm"), 2] == pytest.approx(0.818 * H)
    assert p[si("Right Upper Arm"), 1] == pytest.approx(-0.259 * H / 2)
    assert p[si("Left Upper Leg"), 1] == pytest.approx(0.191 * H / 2)
    assert np.linalg.norm(p[si("Right Forearm")] - p[si("Right Upper Arm")]) == pytest.approx(0.188 * H)
    assert np.linalg.norm(p[si("Right Hand")] - p[si("Right Forearm")]) == pytest.approx(0.145 * H)
    assert p[si("Right Foot"), 2] == pytest.approx(0.039 * H, abs=0.01)
    assert p[si("Head"), 2] == pytest.approx(0.870 * H)
    for name in ("Pelvis", "T8", "Head", "Right Foot"):
        assert np.allclose(R[si(name)], np.eye(3))


def test_limb_solves_the_law_of_cosines():
    root, end = np.zeros(3), np.array([0.3, 0.1, -0.2])
    mid, R1, R2 = limb(root, end, 0.3, 0.25, np.array([0.0, 0.0, -1.0]), flip=False)
    assert np.linalg.norm(mid - root) == pytest.approx(0.3)
    assert np.linalg.norm(end - mid) == pytest.approx(0.25)
    for R in (R1, R2):
        assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(root + R1 @ [0, 0, -0.3], mid) and np.allclose(mid + R2 @ [0, 0, -0.25], end)
    assert mid[2] < 0  # elbow on the side of the hint (down)


def test_elbow_angle_of_a_right_angle():
    assert elbow_angle(np.array([0, 0, 1.0]), np.zeros(3), np.array([1.0, 0, 0])) == pytest.approx(np.pi / 2)


def _bone(m, a, b):
    return np.linalg.norm(m.positions[:, si(b)] - m.positions[:, si(a)], axis=1)


@pytest.mark.parametrize("fixture", ["spiral_motion", "walk_motion"])
def test_segment_lengths_are_constant_and_orientations_agree_with_positions(request, fixture):
    m = request.getfixturevalue(fixture)
    h = HumanModel()
    assert np.allclose(_bone(m, "Right Upper Arm", "Right Forearm"), h.upper_arm)
    assert np.allclose(_bone(m, "Left Forearm", "Left Hand"), h.forearm)
    assert np.allclose(_bone(m, "Right Upper Leg", "Right Lower Leg"), h.thigh)
    assert np.allclose(_bone(m, "Left Lower Leg", "Left Foot"), h.shank)
    assert np.allclose(np.linalg.norm(m.quaternions, axis=2), 1.0)
    for k in range(0, m.t.size, 7):
        R = quat_to_matrix(m.quaternions[k, si("Right Upper Arm")])
        assert np.allclose(m.positions[k, si("Right Upper Arm")] + R @ [0, 0, -h.upper_arm],
                           m.positions[k, si("Right Forearm")], atol=1e-9)


def test_spiral_hand_draws_a_widening_spiral_with_a_bent_elbow(spiral_motion):
    m = spiral_motion
    w = m.positions[:, si("Right Hand")]
    centre = w.mean(axis=0)
    r = np.linalg.norm(w[:, 1:] - centre[1:], axis=1)
    assert r[-1] > 3 * r[0]
    assert np.ptp(w[:, 0]) < 1e-9  # frontal plane
    phi = elbow_angle(m.positions[:, si("Right Upper Arm")], m.positions[:, si("Right Forearm")], w)
    assert 1.5 < phi.min() and phi.max() < 3.1 and np.ptp(phi) > 0.1
    assert np.ptp(m.positions[:, si("Pelvis")], axis=0).max() == 0.0


def test_walk_turns_steps_back_and_keeps_feet_on_the_floor(walk_motion):
    m = walk_motion
    h = HumanModel()
    pelvis = m.positions[:, si("Pelvis")]
    R = np.array([quat_to_matrix(q) for q in m.quaternions[:, si("Pelvis")]])
    heading = np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0]))
    assert heading.max() == pytest.approx(np.pi / 2, abs=0.05)  # a left turn ...
    assert heading[-1] == pytest.approx(0.0, abs=0.05)          # ... and a right one back
    v = np.diff(pelvis[:, :2], axis=0) * 20.0
    fwd = np.stack([np.cos(heading[:-1]), np.sin(heading[:-1])], axis=1)
    along = np.sum(v * fwd, axis=1)
    assert along.max() > 0.5 and along.min() < -0.2              # walking, and a backward step
    side = np.abs(v[:, 0] * -fwd[:, 1] + v[:, 1] * fwd[:, 0])
    assert side.max() < 0.05                                     # no side steps
    for foot in ("Right Foot", "Left Foot"):
        z = m.positions[:, si(foot), 2]
        assert z.min() == pytest.approx(h.ankle_height, abs=1e-9)
        assert 0.03 < z.max() - h.ankle_height < 0.07
    # feet alternate: while one swings the other is planted
    zr = m.positions[:, si("Right Foot"), 2] - h.ankle_height
    zl = m.positions[:, si("Left Foot"), 2] - h.ankle_height
    assert not np.any((zr > 1e-6) & (zl > 1e-6))
