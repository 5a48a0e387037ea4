"""Whole-body control tasks: small objects that each return their rows.

A task linearises one objective at the current state into velocity-level rows
over the n controlled joints (torso lift + 7 arm joints, n = 8):

* equality rows ``J qdot = xdot``   (thesis (5.8)), met in least squares,
* inequality rows ``A qdot <= b``   (thesis (5.15)), met through slacks (5.16).

Every task has a *fixed* number of rows (``n_eq``, ``n_ineq``) so that the
cascade can be formulated once with cvxpy parameters (DPP); inactive rows are
``0 qdot <= 1``.  Units: qdot in m/s (torso) and rad/s (arm); task velocities
in m/s and rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, Sequence

import numpy as np

from .. import so3


@dataclass
class TaskRows:
    """Rows of one task: eq_J (m_e, n), eq_xd (m_e,), ineq_A (m_i, n), ineq_b (m_i,)."""

    eq_J: np.ndarray
    eq_xd: np.ndarray
    ineq_A: np.ndarray
    ineq_b: np.ndarray


@dataclass
class CollisionPair:
    """Linearised distance between two bodies: d [m], its gradient row (n,).

    ``grad`` is d(distance)/d(qdot) = n^T (J_A(p_A) - J_B(p_B)), with n the unit
    normal from B to A and J the point Jacobians at the witness points.
    """

    distance: float
    grad: np.ndarray


@dataclass
class WbcState:
    """What the tasks read at one control tick (all in the base frame).

    Attributes:
        q: (n,) joint positions.
        ee_pose: (4, 4) TCP pose; ee_jac: (6, n) its geometric Jacobian.
        elbow_pos: (3,) elbow position; elbow_jac: (3, n) its linear Jacobian.
        collisions: one entry per monitored link pair (None = farther than the horizon).
    """

    q: np.ndarray
    ee_pose: np.ndarray | None = None
    ee_jac: np.ndarray | None = None
    elbow_pos: np.ndarray | None = None
    elbow_jac: np.ndarray | None = None
    collisions: Sequence[CollisionPair | None] = field(default_factory=list)


class Task(Protocol):
    """A WBC task: fixed row counts and ``rows(state) -> TaskRows``."""

    name: str
    n_eq: int
    n_ineq: int

    def rows(self, state: WbcState) -> TaskRows: ...


def _empty(n: int, m_eq: int = 0, m_in: int = 0) -> TaskRows:
    return TaskRows(np.zeros((m_eq, n)), np.zeros(m_eq), np.zeros((m_in, n)), np.zeros(m_in))


class JointLimitTask:
    """Level 1: joint position and velocity limits as 2n inequalities.

    -qd_max <= qdot <= qd_max and a first-order barrier on the position bounds,
    qdot <= gain (q_upper - margin - q), -qdot <= gain (q - q_lower - margin).

    Args:
        q_lower, q_upper: (n,) hard limits; margin: (n,) soft margin inside them;
        qd_max: (n,) velocity limits; gain [1/s].
    """

    name = "joint_limits"

    def __init__(self, q_lower, q_upper, qd_max, margin=None, gain: float = 10.0) -> None:
        self.lo = np.asarray(q_lower, float)
        self.hi = np.asarray(q_upper, float)
        self.vmax = np.asarray(qd_max, float)
        self.margin = np.zeros_like(self.lo) if margin is None else np.asarray(margin, float)
        self.gain = gain
        self.n = self.lo.size
        self.n_eq, self.n_ineq = 0, 2 * self.n

    def rows(self, state: WbcState) -> TaskRows:
        q = state.q
        up = np.minimum(self.vmax, self.gain * (self.hi - self.margin - q))
        dn = np.minimum(self.vmax, self.gain * (q - self.lo - self.margin))
        eye = np.eye(self.n)
        return TaskRows(np.zeros((0, self.n)), np.zeros(0), np.vstack([eye, -eye]), np.concatenate([up, dn]))


class SelfCollisionTask:
    """Level 2: distance constraints d(q) >= d_safe, linearised (velocity damper).

    Row per pair: -grad qdot <= gain (d - d_safe), i.e. the distance may shrink at
    most at rate gain (d - d_safe) [m/s]; inactive pairs give 0 qdot <= 1.
    """

    name = "self_collision"

    def __init__(self, n: int, n_pairs: int, d_safe: float = 0.03, gain: float = 5.0) -> None:
        self.n, self.n_eq, self.n_ineq = n, 0, n_pairs
        self.d_safe, self.gain = d_safe, gain

    def rows(self, state: WbcState) -> TaskRows:
        A = np.zeros((self.n_ineq, self.n))
        b = np.ones(self.n_ineq)
        for i, c in enumerate(list(state.collisions)[: self.n_ineq]):
            if c is None:
                continue
            A[i] = -c.grad
            b[i] = self.gain * (c.distance - self.d_safe)
        return TaskRows(np.zeros((0, self.n)), np.zeros(0), A, b)


class PoseTask:
    """Level 3: TCP pose, equality rows J qdot = xdot_ref + K (x_ref - x).

    The reference (the admittance set-point x0, thesis fig. 5.16) is set with
    :meth:`set_target`: position (3,) [m], rotation (3, 3), optional feed-forward
    twist (6,) [m/s, rad/s].  Gains [1/s]: ``kp`` translation, ``kr`` rotation.
    ``rows`` selects components of [v; omega] in base axes (default all six), so a
    pose can be split over two levels (e.g. position + tilt, then yaw).
    """

    name = "ee_pose"

    def __init__(self, n: int, kp: float = 10.0, kr: float = 10.0, rows: tuple[int, ...] = (0, 1, 2, 3, 4, 5),
                 name: str = "ee_pose") -> None:
        if not (np.isfinite(kp) and np.isfinite(kr) and kp >= 0 and kr >= 0):
            raise ValueError(f"{name}: gains kp, kr must be finite and >= 0 [1/s], got kp={kp!r}, kr={kr!r}")
        self.sel = list(rows)
        self.name = name
        self.n, self.n_eq, self.n_ineq = n, len(self.sel), 0
        self.kp, self.kr = kp, kr
        self.p_ref = np.zeros(3)
        self.R_ref = np.eye(3)
        self.twist_ff = np.zeros(6)

    def set_target(self, p_ref: np.ndarray, R_ref: np.ndarray, twist_ff: np.ndarray | None = None) -> None:
        self.p_ref, self.R_ref = np.asarray(p_ref, float), np.asarray(R_ref, float)
        self.twist_ff = np.zeros(6) if twist_ff is None else np.asarray(twist_ff, float)

    def error(self, state: WbcState) -> np.ndarray:
        """(6,) pose error [m; rad] of the current TCP from the target."""
        T = state.ee_pose
        return np.concatenate([self.p_ref - T[:3, 3], so3.rotation_error(self.R_ref, T[:3, :3])])

    def rows(self, state: WbcState) -> TaskRows:
        e = self.error(state)
        xd = self.twist_ff + np.concatenate([self.kp * e[:3], self.kr * e[3:]])
        return TaskRows(state.ee_jac[self.sel], xd[self.sel], np.zeros((0, self.n)), np.zeros(0))


class JointPositionTask:
    """Level 4 (torso height): one joint driven to a reference, qdot_j = k (q_ref - q_j)."""

    name = "torso_height"

    def __init__(self, n: int, index: int = 0, q_ref: float = 0.15, gain: float = 2.0) -> None:
        self.n, self.n_eq, self.n_ineq = n, 1, 0
        self.index, self.q_ref, self.gain = index, q_ref, gain

    def rows(self, state: WbcState) -> TaskRows:
        J = np.zeros((1, self.n))
        J[0, self.index] = 1.0
        return TaskRows(J, np.array([self.gain * (self.q_ref - state.q[self.index])]), np.zeros((0, self.n)), np.zeros(0))


class PositionTask:
    """Level 5 (elbow): a link position, 3 rows J_p qdot = k (p_ref - p)."""

    name = "elbow_position"

    def __init__(self, n: int, p_ref: np.ndarray | None = None, gain: float = 2.0) -> None:
        self.n, self.n_eq, self.n_ineq = n, 3, 0
        self.p_ref = np.zeros(3) if p_ref is None else np.asarray(p_ref, float)
        self.gain = gain

    def rows(self, state: WbcState) -> TaskRows:
        return TaskRows(state.elbow_jac, self.gain * (self.p_ref - state.elbow_pos), np.zeros((0, self.n)), np.zeros(0))
