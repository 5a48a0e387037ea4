"""Small SO(3) helpers (numpy): rotation log/exp and pose errors."""

from __future__ import annotations

import numpy as np


def hat(w: np.ndarray) -> np.ndarray:
    """(3,) -> (3, 3) skew-symmetric matrix with hat(w) @ v = w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp(w: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) [rad] -> rotation matrix (3, 3) (Rodrigues)."""
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3) + hat(w)
    k = hat(np.asarray(w) / th)
    return np.eye(3) + np.sin(th) * k + (1.0 - np.cos(th)) * (k @ k)


def log(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> rotation vector (3,) [rad], angle in [0, pi]."""
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    th = float(np.arccos(c))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * v
    if np.pi - th < 1e-6:  # near pi: axis from the symmetric part
        a = np.sqrt(np.maximum((np.diag(R) + 1.0) / 2.0, 0.0))
        i = int(np.argmax(a))
        axis = R[:, i] + (np.eye(3)[:, i])
        axis = axis / np.linalg.norm(axis)
        return th * axis
    return th / (2.0 * np.sin(th)) * v


def rotation_error(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """(3,) rotation vector of R_desired R^T in the common (world) axes [rad]."""
    return log(R_desired @ R.T)


def rot_z(theta: float) -> np.ndarray:
    """(3, 3) rotation about +z by theta [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
