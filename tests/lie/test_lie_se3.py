"""SE(3) pose helpers (6.28, 6.29, 6.31) against scipy and closed forms."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdkit.lie import se3


def test_matrix_round_trip():
    rng = np.random.default_rng(0)
    R = Rotation.random(30, random_state=rng)
    t = rng.standard_normal((30, 3))
    T = np.tile(np.eye(4), (30, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R.as_matrix(), t
    s = se3.pose_from_matrix(T)
    np.testing.assert_allclose(s[:, 3:], t)
    np.testing.assert_allclose(se3.pose_to_matrix(s), T, atol=1e-10)
    s2 = se3.pose_from_quaternion(R.as_quat(), t)
    np.testing.assert_allclose(se3.pose_to_matrix(s2), T, atol=1e-10)
    q, t2 = se3.pose_to_quaternion(s)
    np.testing.assert_allclose(np.abs(np.sum(q * R.as_quat(), -1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(t2, t)


def test_pose_distance_6_31():
    rng = np.random.default_rng(1)
    R1, R2 = Rotation.random(20, random_state=rng), Rotation.random(20, random_state=rng)
    v1, v2 = rng.standard_normal((2, 20, 3))
    s1 = np.concatenate([R1.as_rotvec(), v1], -1)
    s2 = np.concatenate([R2.as_rotvec(), v2], -1)
    dg = (R1.inv() * R2).magnitude()
    dv = np.linalg.norm(v1 - v2, axis=-1)
    for rho in [(0.5, 0.5), (1.0, 0.0), (0.0, 1.0), (0.2, 0.8)]:
        ref = np.sqrt(rho[0] * dg**2 + rho[1] * dv**2)
        np.testing.assert_allclose(se3.pose_distance(s1, s2, rho), ref, atol=1e-9)
    with pytest.raises(ValueError, match="sum to 1"):
        se3.pose_distance(s1, s2, (0.5, 0.6))


def test_pose_dot_6_29():
    s1 = np.array([0, 0, -np.pi, 1, 2, 3.0])
    s2 = np.array([0, 0, 1.0, 1, 0, 0])
    # canonical form turns -pi z into +pi z
    assert se3.pose_dot(s1, s2) == pytest.approx(np.pi * 1.0 + 1.0)
    t1, t2 = 0.7, 1.3
    u1, u2 = np.array([1.0, 0, 0]), np.array([0.6, 0.8, 0])
    a = np.concatenate([t1 * u1, [0, 0, 0]])
    b = np.concatenate([t2 * u2, [0, 0, 0]])
    assert se3.pose_dot(a, b) == pytest.approx(t1 * t2 * 0.6)  # |t1||t2| cos angle(u1, u2)


def test_pose_distance_default_metric_is_the_geodesic():
    rng = np.random.default_rng(3)
    R1, R2 = Rotation.random(30, random_state=rng), Rotation.random(30, random_state=rng)
    s1 = np.concatenate([R1.as_rotvec(), rng.standard_normal((30, 3))], 1)
    s2 = np.concatenate([R2.as_rotvec(), rng.standard_normal((30, 3))], 1)
    geo = (R1.inv() * R2).magnitude()
    dv2 = ((s1[:, 3:] - s2[:, 3:]) ** 2).sum(-1)
    np.testing.assert_allclose(se3.pose_distance(s1, s2, (0.3, 0.7)), np.sqrt(0.3 * geo**2 + 0.7 * dv2), atol=1e-9)
    chord = np.linalg.norm(R1.as_matrix() - R2.as_matrix(), axis=(-1, -2)) / np.sqrt(2)
    np.testing.assert_allclose(se3.pose_distance(s1, s2, (0.3, 0.7), metric="chordal"),
                               np.sqrt(0.3 * chord**2 + 0.7 * dv2), atol=1e-9)
    with pytest.raises(ValueError, match="metric must be one of"):
        se3.pose_distance(s1, s2, metric="euclidean")
