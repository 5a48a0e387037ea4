"""Rotations SO(3) in the axis-angle representation of thesis 6.1.3 (6.26-6.30), in numpy.

A rotation is an axis-angle vector ``r = theta * u`` (shape ``(..., 3)``, radians) with unit
axis ``u`` and angle ``theta = |r|``. Conversions to and from unit quaternions and rotation
matrices are the exponential and logarithmic maps of SO(3); every function is vectorised
over leading dimensions.

Conventions (those of :class:`scipy.spatial.transform.Rotation`):

- quaternions are ``(x, y, z, w)`` (scalar last) unless ``scalar_first=True``;
- rotation matrices act on column vectors, ``R @ p``.

:func:`canonical_axis_angle` maps any axis-angle vector onto the set ``B~pi(0)`` of (6.27):
``theta in [0, pi]`` and, at ``theta = pi``, the one of ``pi u`` / ``-pi u`` with ``u_z > 0``,
or ``u_z = 0, u_y > 0``, or ``u_z = u_y = 0, u_x > 0``. On that set axis-angle is one to one.

Distances:

- :func:`geodesic_distance` is the Riemannian distance of SO(3), the angle of ``R1^T R2``,
  in ``[0, pi]`` (``2 arccos |<q1, q2>|``); it is the default distance here and in
  :func:`lfdkit.lie.se3.pose_distance`;
- :func:`chordal_distance` is ``2 sin(d_geo / 2) = |R1 - R2|_F / sqrt(2)`` in ``[0, 2]``, the
  chord of the geodesic angle (equal to it up to ``d_geo^3 / 24``); a Euclidean distance of an
  embedding, so SE and Matérn kernels of it are positive definite (the SE(3) kernels' default);
- :func:`quaternion_arc_distance` is (6.30) as printed, ``2 arccos <q1, q2>`` with the
  quaternions of the canonical axis-angle vectors (``w >= 0``), in ``[0, 2 pi]``. It equals
  :func:`geodesic_distance` only while the two quaternions with ``w >= 0`` are less than 90
  degrees apart on S^3; for about 35 % of Haar-random pairs they are not, and it gives
  ``2 pi - d_geo``. It jumps where one rotation crosses ``theta = pi`` (rotations by pi - e
  about z and -z: geodesic 2e, (6.30) 2 pi - 2e). Use it only to reproduce the thesis; see
  ``docs/kernels.md``.
"""

from __future__ import annotations

import numpy as np

#: Below this angle the small-angle series are used (radians).
_SMALL = 1e-6


def _as3(r: np.ndarray) -> np.ndarray:
    r = np.asarray(r, dtype=np.float64)
    if r.shape[-1:] != (3,):
        raise ValueError(f"axis-angle vectors must have shape (..., 3), got {r.shape}")
    return r


def hat(r: np.ndarray) -> np.ndarray:
    """The skew-symmetric matrix ``[r]_x`` (..., 3, 3) with ``[r]_x p = r x p``."""
    r = _as3(r)
    z = np.zeros(r.shape[:-1])
    x, y, w = r[..., 0], r[..., 1], r[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat`: the vector (..., 3) of a skew-symmetric (..., 3, 3) matrix."""
    S = np.asarray(S, dtype=np.float64)
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]], -1)


# ------------------------------------------------------------------ quaternions
def axis_angle_to_quat(r: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """Unit quaternion (..., 4) of the axis-angle vectors ``r`` (..., 3)."""
    r = _as3(r)
    theta = np.linalg.norm(r, axis=-1)
    half = 0.5 * theta
    small = theta < _SMALL
    # sin(theta/2)/theta, with its series 1/2 - theta^2/48 near 0
    s = np.where(small, 0.5 - theta**2 / 48.0, np.sin(half) / np.where(small, 1.0, theta))
    v = r * s[..., None]
    w = np.cos(half)[..., None]
    return np.concatenate([w, v], -1) if scalar_first else np.concatenate([v, w], -1)


def quat_to_axis_angle(q: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """Axis-angle vectors (..., 3) with angle in ``[0, pi]`` of quaternions (..., 4).

    ``q`` need not be normalised; ``q`` and ``-q`` give the same rotation. At exactly
    ``theta = pi`` the sign of the axis is the quaternion's; see :func:`canonical_axis_angle`.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"quaternions must have shape (..., 4), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("zero quaternion")
    q = q / n
    w, v = (q[..., :1], q[..., 1:]) if scalar_first else (q[..., 3:], q[..., :3])
    sign = np.where(w < 0, -1.0, 1.0)
    w, v = w * sign, v * sign
    sv = np.linalg.norm(v, axis=-1, keepdims=True)
    theta = 2.0 * np.arctan2(sv, w)
    small = sv < _SMALL * 0.5
    # theta / sin(theta/2) = 2 asin(s) / s, series 2 (1 + s^2 / 6) near 0
    f = np.where(small, 2.0 * (1.0 + sv**2 / 6.0), theta / np.where(small, 1.0, sv))
    return v * f


# ------------------------------------------------------------------ matrices
def exp_map(r: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of axis-angle vectors (..., 3) (Rodrigues' formula)."""
    r = _as3(r)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    small = theta < _SMALL
    t = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    K = hat(r)
    return np.eye(3) + a * K + b * (K @ K)


def matrix_to_quat(R: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """Unit quaternions (..., 4) with ``w >= 0`` of rotation matrices (..., 3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must have shape (..., 3, 3), got {R.shape}")
    tr = np.trace(R, axis1=-2, axis2=-1)
    d = np.stack([R[..., 0, 0], R[..., 1, 1], R[..., 2, 2], tr], -1)
    k = np.argmax(d, axis=-1)
    q = np.empty(R.shape[:-2] + (4,))  # (x, y, z, w)
    # branch on the largest of (R00, R11, R22, trace) for accuracy
    for i in range(3):
        m = k == i
        if not np.any(m):
            continue
        Rm = R[m]
        j, l = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(np.maximum(1.0 + Rm[:, i, i] - Rm[:, j, j] - Rm[:, l, l], 0.0)) * 2.0
        qm = np.empty((Rm.shape[0], 4))
        qm[:, i] = 0.25 * s
        qm[:, j] = (Rm[:, j, i] + Rm[:, i, j]) / s
        qm[:, l] = (Rm[:, l, i] + Rm[:, i, l]) / s
        qm[:, 3] = (Rm[:, l, j] - Rm[:, j, l]) / s
        q[m] = qm
    m = k == 3
    if np.any(m):
        Rm = R[m]
        s = np.sqrt(np.maximum(1.0 + tr[m], 0.0)) * 2.0
        q[m] = np.stack([(Rm[:, 2, 1] - Rm[:, 1, 2]) / s, (Rm[:, 0, 2] - Rm[:, 2, 0]) / s,
                         (Rm[:, 1, 0] - Rm[:, 0, 1]) / s, 0.25 * s], -1)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q = q * np.where(q[..., 3:] < 0, -1.0, 1.0)
    return np.concatenate([q[..., 3:], q[..., :3]], -1) if scalar_first else q


def quat_to_matrix(q: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (normalised first)."""
    return exp_map(quat_to_axis_angle(q, scalar_first=scalar_first))


def log_map(R: np.ndarray) -> np.ndarray:
    """Axis-angle vectors (..., 3), angle in ``[0, pi]``, of rotation matrices (..., 3, 3).

    Goes through the quaternion, so it is accurate near ``theta = 0`` and ``theta = pi``.
    """
    return quat_to_axis_angle(matrix_to_quat(R))


# ------------------------------------------------------------------ canonical form
def canonical_axis_angle(r: np.ndarray, atol: float = 1e-12) -> np.ndarray:
    """The representative of ``r`` (..., 3) in ``B~pi(0)`` of (6.27): angle in [0, pi], and at
    angle pi (within ``atol``) the axis with ``u_z > 0``, else ``u_y > 0``, else ``u_x > 0``."""
    r = _as3(r)
    out = quat_to_axis_angle(axis_angle_to_quat(r))
    theta = np.linalg.norm(out, axis=-1)
    at_pi = np.abs(theta - np.pi) <= atol
    if np.any(at_pi):
        u = out[at_pi] / theta[at_pi, None]
        x, y, z = u[:, 0], u[:, 1], u[:, 2]
        z0 = np.abs(z) <= atol
        y0 = np.abs(y) <= atol
        flip = (z < -atol) | (z0 & (y < -atol)) | (z0 & y0 & (x < 0))
        u[flip] = -u[flip]
        out[at_pi] = np.pi * u
    return out


# ------------------------------------------------------------------ distances
def _relative_angle(q1: np.ndarray, q2: np.ndarray, absolute: bool) -> np.ndarray:
    """2 atan2(|vec(q1* q2)|, <q1, q2>) for (x, y, z, w) quaternions, broadcasting."""
    v1, w1 = q1[..., :3], q1[..., 3]
    v2, w2 = q2[..., :3], q2[..., 3]
    dot = w1 * w2 + np.sum(v1 * v2, -1)
    vec = w1[..., None] * v2 - w2[..., None] * v1 - np.cross(v1, v2)
    s = np.linalg.norm(vec, axis=-1)
    return 2.0 * np.arctan2(s, np.abs(dot) if absolute else dot)


def geodesic_distance(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Geodesic distance on SO(3) between axis-angle rotations (broadcasting), in [0, pi]:
    the angle of ``R1^T R2``."""
    return _relative_angle(axis_angle_to_quat(r1), axis_angle_to_quat(r2), absolute=True)


def chordal_distance(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Chordal distance ``2 sin(d_geo / 2) = |R1 - R2|_F / sqrt(2)`` between axis-angle rotations
    (broadcasting), in [0, 2]: twice the norm of the vector part of ``q1* q2``."""
    q1, q2 = axis_angle_to_quat(r1), axis_angle_to_quat(r2)
    v1, w1 = q1[..., :3], q1[..., 3]
    v2, w2 = q2[..., :3], q2[..., 3]
    vec = w1[..., None] * v2 - w2[..., None] * v1 - np.cross(v1, v2)
    return 2.0 * np.linalg.norm(vec, axis=-1)


def quaternion_arc_distance(r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Thesis (6.30) as printed: ``2 arccos(cos(t1/2) cos(t2/2) + sin(t1/2) sin(t2/2) u1.u2)``
    on the canonical axis-angle vectors, in [0, 2 pi] (see the module docstring)."""
    q1 = axis_angle_to_quat(canonical_axis_angle(r1))
    q2 = axis_angle_to_quat(canonical_axis_angle(r2))
    return _relative_angle(q1, q2, absolute=False)


def pairwise_geodesic_distance(A: np.ndarray, B: np.ndarray | None = None) -> np.ndarray:
    """Matrix (n1, n2) of :func:`geodesic_distance` between rows of A (n1, 3) and B (n2, 3)."""
    A = _as3(A)
    B = A if B is None else _as3(B)
    return geodesic_distance(A[:, None, :], B[None, :, :])


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` axis-angle vectors (n, 3) of rotations uniformly distributed on SO(3) (Haar)."""
    q = rng.standard_normal((n, 4))
    return quat_to_axis_angle(q)



# ------------------------------------------------------------------ means and Jacobians
def relative_log(r_ref: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Tangent coordinates ``log(R_ref^T R)`` (..., 3) of rotations ``r`` (..., 3) at the reference
    ``r_ref`` (3,) or (..., 3), all axis-angle (rad): the inverse of ``R = R_ref exp(xi)``. The
    norm is the geodesic angle to the reference, in [0, pi]; the map is continuous only for
    angles below pi (the cut locus of the reference)."""
    return log_map(np.swapaxes(exp_map(r_ref), -1, -2) @ exp_map(r))


def chordal_mean(r: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Chordal L2 mean (3,) of rotations ``r`` (n, 3), axis-angle: the unit quaternion
    maximising ``sum_i w_i <q, q_i>^2``, i.e. the principal eigenvector of ``sum_i w_i q_i q_i^T``
    (Hartley et al. 2013, "Rotation averaging"). Invariant to the sign of each ``q_i``."""
    q = axis_angle_to_quat(_as3(r).reshape(-1, 3))
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if len(q) == 0 or w.shape != (len(q),) or np.any(w < 0) or not np.sum(w) > 0:
        raise ValueError("chordal_mean needs at least one rotation and non-negative weights of the same length")
    M = (q * w[:, None]).T @ q
    _, vecs = np.linalg.eigh(M)
    return quat_to_axis_angle(vecs[:, -1])


def karcher_mean(r: np.ndarray, iters: int = 100, tol: float = 1e-13) -> np.ndarray:
    """Karcher (Riemannian L2, geodesic) mean (3,) of rotations ``r`` (n, 3), axis-angle: the
    fixed point of ``R <- R exp(mean_i log(R^T R_i))`` started from :func:`chordal_mean`. Unique
    when the rotations lie in a geodesic ball of radius below pi/2; stops when the update is
    below ``tol`` rad (or after ``iters`` steps)."""
    r = _as3(r).reshape(-1, 3)
    mean = chordal_mean(r)
    for _ in range(iters):
        step = relative_log(mean, r).mean(axis=0)
        mean = log_map(exp_map(mean) @ exp_map(step))
        if np.linalg.norm(step) < tol:
            break
    return mean


def right_jacobian(r: np.ndarray) -> np.ndarray:
    """Right Jacobian ``J_r(xi)`` (..., 3, 3) of SO(3) at ``xi`` (..., 3): ``exp(xi + d) =
    exp(xi) exp(J_r(xi) d + O(|d|^2))``. ``I - (1 - cos t)/t^2 [xi]_x + (t - sin t)/t^3 [xi]_x^2``
    with ``t = |xi|`` (series near 0)."""
    r = _as3(r)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    small = theta < _SMALL
    t = np.where(small, 1.0, theta)
    a = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(t)) / t**2)
    b = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (t - np.sin(t)) / t**3)
    K = hat(r)
    return np.eye(3) - a * K + b * (K @ K)


__all__ = [
    "axis_angle_to_quat", "canonical_axis_angle", "chordal_distance", "chordal_mean", "exp_map",
    "geodesic_distance", "hat", "karcher_mean", "log_map",
    "matrix_to_quat", "pairwise_geodesic_distance", "quat_to_axis_angle", "quat_to_matrix",
    "quaternion_arc_distance", "random_rotations", "relative_log", "right_jacobian", "vee",
]
