"""SO(3) helpers against scipy.spatial.transform.Rotation (an independent implementation)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdkit.lie import so3


@pytest.fixture
def rots():
    rng = np.random.default_rng(0)
    R = Rotation.random(200, random_state=rng)
    # add edge cases: identity, tiny angles, angle pi about several axes, near pi
    extra = Rotation.from_rotvec(np.array([
        [0, 0, 0], [1e-9, 0, 0], [0, 2e-7, -1e-7], [np.pi, 0, 0], [0, np.pi, 0], [0, 0, np.pi],
        [np.pi / np.sqrt(2), -np.pi / np.sqrt(2), 0], [0, 0, np.pi - 1e-9], [3.0, 0.5, -0.2],
    ]))
    return Rotation.concatenate([R, extra])


def _same_rotation(r1, r2, atol=1e-9):
    R1, R2 = so3.exp_map(r1), so3.exp_map(r2)
    np.testing.assert_allclose(R1, R2, atol=atol)


def test_exp_map_matches_scipy(rots):
    np.testing.assert_allclose(so3.exp_map(rots.as_rotvec()), rots.as_matrix(), atol=1e-12)


def test_log_map_matches_scipy(rots):
    r = so3.log_map(rots.as_matrix())
    assert np.all(np.linalg.norm(r, axis=-1) <= np.pi + 1e-12)
    np.testing.assert_allclose(Rotation.from_rotvec(r).as_matrix(), rots.as_matrix(), atol=1e-10)
    ref = rots.as_rotvec()
    away = np.linalg.norm(ref, axis=-1) < np.pi - 1e-6  # at pi the sign of the axis is free
    np.testing.assert_allclose(r[away], ref[away], atol=1e-9)


def test_quaternion_conversions_match_scipy(rots):
    q = rots.as_quat()  # (x, y, z, w)
    r = so3.quat_to_axis_angle(q)
    np.testing.assert_allclose(Rotation.from_rotvec(r).as_matrix(), rots.as_matrix(), atol=1e-10)
    q2 = so3.axis_angle_to_quat(rots.as_rotvec())
    np.testing.assert_allclose(np.abs(np.sum(q2 * q, -1)), 1.0, atol=1e-12)  # same up to sign
    qm = so3.matrix_to_quat(rots.as_matrix())
    assert np.all(qm[:, 3] >= 0)
    np.testing.assert_allclose(np.abs(np.sum(qm * q, -1)), 1.0, atol=1e-12)
    sf = so3.matrix_to_quat(rots.as_matrix(), scalar_first=True)
    np.testing.assert_allclose(sf, np.roll(qm, 1, axis=-1))
    np.testing.assert_allclose(so3.quat_to_matrix(q), rots.as_matrix(), atol=1e-10)
    # unnormalised and negated quaternions give the same rotation
    np.testing.assert_allclose(so3.quat_to_axis_angle(-3.0 * q), r, atol=1e-9)


def test_unbatched_shapes():
    R = Rotation.from_rotvec([0.3, -0.2, 0.1])
    assert so3.exp_map(np.array([0.3, -0.2, 0.1])).shape == (3, 3)
    np.testing.assert_allclose(so3.log_map(R.as_matrix()), [0.3, -0.2, 0.1], atol=1e-12)
    np.testing.assert_allclose(so3.matrix_to_quat(R.as_matrix()), R.as_quat() * np.sign(R.as_quat()[3]), atol=1e-12)


def test_hat_vee():
    rng = np.random.default_rng(1)
    r, p = rng.standard_normal((2, 10, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", so3.hat(r), p), np.cross(r, p), atol=1e-14)
    np.testing.assert_allclose(so3.vee(so3.hat(r)), r)


def test_geodesic_distance_is_relative_angle(rots):
    rng = np.random.default_rng(2)
    other = Rotation.random(len(rots), random_state=rng)
    ref = (rots.inv() * other).magnitude()
    d = so3.geodesic_distance(rots.as_rotvec(), other.as_rotvec())
    np.testing.assert_allclose(d, ref, atol=1e-9)
    assert np.all((d >= 0) & (d <= np.pi + 1e-12))
    # representation independent: r and its 2 pi - theta equivalent give the same distance
    r = rots.as_rotvec()
    th = np.linalg.norm(r, axis=-1, keepdims=True)
    alt = -r / np.where(th > 0, th, 1) * (2 * np.pi - th)
    np.testing.assert_allclose(so3.geodesic_distance(alt, other.as_rotvec()), ref, atol=1e-9)
    D = so3.pairwise_geodesic_distance(r[:20], other.as_rotvec()[:7])
    ref2 = np.array([[(rots[i].inv() * other[j]).magnitude() for j in range(7)] for i in range(20)])
    np.testing.assert_allclose(D, ref2, atol=1e-9)


def test_quaternion_arc_distance_is_thesis_formula():
    rng = np.random.default_rng(3)
    r1, r2 = so3.random_rotations(50, rng), so3.random_rotations(50, rng)
    t1, t2 = np.linalg.norm(r1, axis=-1), np.linalg.norm(r2, axis=-1)
    u1, u2 = r1 / t1[:, None], r2 / t2[:, None]
    c = np.cos(t1 / 2) * np.cos(t2 / 2) + np.sin(t1 / 2) * np.sin(t2 / 2) * np.sum(u1 * u2, -1)
    np.testing.assert_allclose(so3.quaternion_arc_distance(r1, r2), 2 * np.arccos(c), atol=1e-7)
    geo = so3.geodesic_distance(r1, r2)
    arc = so3.quaternion_arc_distance(r1, r2)
    np.testing.assert_allclose(np.minimum(arc, 2 * np.pi - arc), geo, atol=1e-9)
    # the discontinuity at pi: pi - e about z and about -z are 2e apart, (6.30) says 2 pi - 2e
    e = 1e-3
    a, b = np.array([0, 0, np.pi - e]), np.array([0, 0, -(np.pi - e)])
    assert so3.geodesic_distance(a, b) == pytest.approx(2 * e, abs=1e-9)
    assert so3.quaternion_arc_distance(a, b) == pytest.approx(2 * np.pi - 2 * e, abs=1e-9)


def test_canonical_axis_angle_set():
    r = np.array([[0, 0, -np.pi], [0, -np.pi, 0], [-np.pi, 0, 0], [0, 0, 4.0], [0.1, 0.2, 0.3],
                  [0, 0, 2 * np.pi + 0.1]])
    c = so3.canonical_axis_angle(r)
    np.testing.assert_allclose(c[:3], [[0, 0, np.pi], [0, np.pi, 0], [np.pi, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(c[3], [0, 0, 4.0 - 2 * np.pi], atol=1e-12)
    np.testing.assert_allclose(c[4], r[4], atol=1e-12)
    np.testing.assert_allclose(c[5], [0, 0, 0.1], atol=1e-12)
    np.testing.assert_allclose(so3.exp_map(c), so3.exp_map(r), atol=1e-12)


def test_random_rotations_are_uniform():
    rng = np.random.default_rng(4)
    th = np.linalg.norm(so3.random_rotations(20000, rng), axis=-1)
    # Haar measure: density of the angle is (1 - cos t) / pi, mean = pi/2 + 2/pi
    assert th.mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.02)


def test_chordal_distance_is_the_frobenius_chord(rots):
    rng = np.random.default_rng(5)
    other = Rotation.random(len(rots), random_state=rng)
    ref = np.linalg.norm(rots.as_matrix() - other.as_matrix(), axis=(-1, -2)) / np.sqrt(2)
    d = so3.chordal_distance(rots.as_rotvec(), other.as_rotvec())
    np.testing.assert_allclose(d, ref, atol=1e-12)
    np.testing.assert_allclose(d, 2 * np.sin(so3.geodesic_distance(rots.as_rotvec(), other.as_rotvec()) / 2),
                               atol=1e-12)
    assert np.all(d <= 2 + 1e-12)


def test_quaternion_metric_differs_from_the_geodesic_on_a_third_of_haar_pairs():
    """(6.30) gives 2 pi - d_geo whenever the w >= 0 quaternions are more than 90 degrees apart:
    about 35 % of Haar-random pairs (not 25 %); pi - e about +-z: 0.002 against 6.28."""
    rng = np.random.default_rng(6)
    r1, r2 = so3.random_rotations(100000, rng), so3.random_rotations(100000, rng)
    geo, arc = so3.geodesic_distance(r1, r2), so3.quaternion_arc_distance(r1, r2)
    differ = np.abs(geo - arc) > 1e-9
    assert 0.34 < differ.mean() < 0.36
    np.testing.assert_allclose(arc[differ], 2 * np.pi - geo[differ], atol=1e-7)
    a, b = np.array([0, 0, np.pi - 1e-3]), np.array([0, 0, -(np.pi - 1e-3)])
    assert so3.geodesic_distance(a, b) == pytest.approx(0.002, abs=1e-12)
    assert so3.chordal_distance(a, b) == pytest.approx(2 * np.sin(0.001), abs=1e-12)
    assert so3.quaternion_arc_distance(a, b) == pytest.approx(2 * np.pi - 0.002, abs=1e-9)


# ------------------------------------------------------------------ means, relative log, right Jacobian
def _cluster(n: int, spread: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centre = Rotation.from_rotvec([0.4, -1.1, 0.8])
    return (centre * Rotation.from_rotvec(spread * rng.standard_normal((n, 3)))).as_rotvec()


def test_relative_log_inverts_composition_with_the_reference() -> None:
    r = _cluster(50, 0.6, 1)
    ref = np.array([0.2, 0.1, -0.3])
    xi = so3.relative_log(ref, r)
    back = so3.exp_map(ref) @ so3.exp_map(xi)
    np.testing.assert_allclose(back, so3.exp_map(r), atol=1e-12)
    # its norm is the geodesic angle to the reference
    np.testing.assert_allclose(np.linalg.norm(xi, axis=1), so3.geodesic_distance(ref, r), atol=1e-12)


def test_chordal_mean_matches_scipy_and_ignores_quaternion_signs() -> None:
    r = _cluster(40, 0.5, 2)
    ours = so3.chordal_mean(r)
    theirs = Rotation.from_rotvec(r).mean().as_rotvec()  # scipy: the chordal L2 mean, an independent implementation
    assert so3.geodesic_distance(ours, theirs) < 1e-10
    # the same rotations given through quaternions of random sign
    q = so3.axis_angle_to_quat(r) * np.where(np.random.default_rng(3).random(40) < 0.5, -1.0, 1.0)[:, None]
    assert so3.geodesic_distance(so3.chordal_mean(so3.quat_to_axis_angle(q)), ours) < 1e-12


def test_karcher_mean_is_the_point_where_the_mean_log_vanishes() -> None:
    r = _cluster(60, 0.7, 4)
    m = so3.karcher_mean(r)
    assert np.linalg.norm(so3.relative_log(m, r).mean(axis=0)) < 1e-12  # first-order condition
    # it minimises the sum of squared geodesic distances: any small move increases it
    cost = lambda c: np.sum(so3.geodesic_distance(c, r) ** 2)  # noqa: E731
    base = cost(m)
    for d in np.eye(3) * 1e-3:
        assert cost(so3.log_map(so3.exp_map(m) @ so3.exp_map(d))) > base
        assert cost(so3.log_map(so3.exp_map(m) @ so3.exp_map(-d))) > base
    # for a spread cluster it differs from the chordal mean (they agree only to second order)
    assert so3.geodesic_distance(m, so3.chordal_mean(r)) > 1e-5


def test_karcher_mean_of_one_rotation_is_itself() -> None:
    r = np.array([[0.3, -2.0, 1.0]])
    assert so3.geodesic_distance(so3.karcher_mean(r), r[0]) < 1e-12


def test_right_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(5)
    for xi in [*rng.standard_normal((5, 3)), np.array([1e-8, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 3.0])]:
        J = so3.right_jacobian(xi)
        h = 1e-6
        num = np.column_stack([so3.relative_log(xi, xi + h * e) / h for e in np.eye(3)])
        np.testing.assert_allclose(J, num, atol=2e-5)


def test_chordal_mean_refuses_empty_input() -> None:
    with pytest.raises(ValueError):
        so3.chordal_mean(np.zeros((0, 3)))
