"""Rigid-body motions SE(3) as 6-vectors ``s = (theta u, v)``: axis-angle rotation and
translation, thesis (6.28), and the distance (6.31) and dot product (6.29) on them.

A pose is an array of shape ``(..., 6)``: columns 0-2 the axis-angle rotation (radians),
columns 3-5 the translation (the user's length unit). Homogeneous matrices are ``(..., 4, 4)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lfdkit.lie.so3 import (axis_angle_to_quat, canonical_axis_angle, chordal_distance, exp_map,
                            geodesic_distance, log_map, quat_to_axis_angle, quaternion_arc_distance)

#: Rotation distances of :func:`pose_distance`; the first is the default.
METRICS = ("so3", "chordal", "quaternion")


def _as6(s: np.ndarray) -> np.ndarray:
    s = np.asarray(s, dtype=np.float64)
    if s.shape[-1:] != (6,):
        raise ValueError(f"poses must have shape (..., 6) = (axis-angle, translation), got {s.shape}")
    return s


def check_rho(rho: Sequence[float]) -> tuple[float, float]:
    """``(rho1, rho2)`` of (6.31): two weights >= 0 summing to 1 (rotation, translation)."""
    r = tuple(float(x) for x in rho)
    if len(r) != 2 or min(r) < 0 or abs(sum(r) - 1.0) > 1e-9:
        raise ValueError(f"rho must be two weights >= 0 that sum to 1 (rotation, translation), got {list(rho)}")
    return r  # type: ignore[return-value]


def pose_from_matrix(T: np.ndarray) -> np.ndarray:
    """Poses (..., 6) of homogeneous transforms (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape[-2:] != (4, 4):
        raise ValueError(f"homogeneous transforms must have shape (..., 4, 4), got {T.shape}")
    return np.concatenate([log_map(T[..., :3, :3]), T[..., :3, 3]], -1)


def pose_to_matrix(s: np.ndarray) -> np.ndarray:
    """Homogeneous transforms (..., 4, 4) of poses (..., 6)."""
    s = _as6(s)
    T = np.zeros(s.shape[:-1] + (4, 4))
    T[..., :3, :3] = exp_map(s[..., :3])
    T[..., :3, 3] = s[..., 3:]
    T[..., 3, 3] = 1.0
    return T


def pose_from_quaternion(q: np.ndarray, t: np.ndarray, scalar_first: bool = False) -> np.ndarray:
    """Poses (..., 6) from quaternions (..., 4) (``(x, y, z, w)`` unless ``scalar_first``) and translations (..., 3)."""
    return np.concatenate([quat_to_axis_angle(q, scalar_first), np.asarray(t, dtype=np.float64)], -1)


def pose_to_quaternion(s: np.ndarray, scalar_first: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(quaternions (..., 4), translations (..., 3))`` of poses (..., 6)."""
    s = _as6(s)
    return axis_angle_to_quat(s[..., :3], scalar_first), s[..., 3:].copy()


def canonical_pose(s: np.ndarray) -> np.ndarray:
    """Poses with their rotation part in ``B~pi(0)`` (see :func:`lfdkit.lie.so3.canonical_axis_angle`)."""
    s = _as6(s)
    return np.concatenate([canonical_axis_angle(s[..., :3]), s[..., 3:]], -1)


def pose_distance(s1: np.ndarray, s2: np.ndarray, rho: Sequence[float] = (0.5, 0.5),
                  metric: str = METRICS[0]) -> np.ndarray:
    """Thesis (6.31): ``sqrt(rho1 d_rot(r1, r2)^2 + rho2 |v1 - v2|^2)`` (broadcasting), ``d_rot`` the
    rotation distance of ``metric``.

    Args:
        rho: (rotation, translation) weights, >= 0, summing to 1.
        metric: ``"so3"`` (the geodesic of SO(3), default), ``"chordal"`` (``2 sin(d_geo / 2)``, what
            the ``se3`` kernel uses by default) or ``"quaternion"`` ((6.30) as printed).
    """
    s1, s2 = _as6(s1), _as6(s2)
    r1, r2 = check_rho(rho)
    dists = {"so3": geodesic_distance, "chordal": chordal_distance, "quaternion": quaternion_arc_distance}
    if metric not in dists:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    dist = dists[metric]
    dg = dist(s1[..., :3], s2[..., :3])
    dv2 = np.sum((s1[..., 3:] - s2[..., 3:]) ** 2, -1)
    return np.sqrt(r1 * dg**2 + r2 * dv2)


def pose_dot(s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Thesis (6.29): ``<theta1 u1, theta2 u2> + <v1, v2>`` on the canonical poses (broadcasting)."""
    a, b = canonical_pose(s1), canonical_pose(s2)
    return np.sum(a * b, -1)


__all__ = ["canonical_pose", "check_rho", "pose_distance", "pose_dot", "pose_from_matrix",
           "pose_from_quaternion", "pose_to_matrix", "pose_to_quaternion"]
