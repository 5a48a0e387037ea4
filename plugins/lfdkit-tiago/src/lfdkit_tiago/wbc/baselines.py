"""Baselines for the cascade: closed-form null-space projection and a single weighted QP.

* :func:`nullspace_projection`: thesis (5.10)-(5.14), the recursive task-priority
  solution qdot_i = qdot_{i-1} + (J_i N_{A,i-1})^+ (xdot_i - J_i qdot_{i-1}) with
  damped pseudo-inverses; inequalities cannot be expressed, so joint velocities are
  clipped to the limit box afterwards (which may break the priorities).
* :class:`WeightedQP`: one QP, min sum_i w_i ||J_i qdot - xdot_i||^2 + eps ||qdot||^2
  subject to the hard inequalities; priorities are only approximated by the weights.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .cascade import stack_rows
from .qp import LevelQP
from .tasks import Task, WbcState


def damped_pinv(J: np.ndarray, damping: float = 1e-4) -> np.ndarray:
    """(n, m) damped least-squares inverse J^T (J J^T + d^2 I)^-1 (thesis (5.12) for d = 0)."""
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(m), np.eye(m))


def nullspace_projection(eq_tasks: Sequence[Task], state: WbcState, n: int, qd_lo: np.ndarray | None = None,
                         qd_hi: np.ndarray | None = None, damping: float = 1e-4) -> np.ndarray:
    """Closed-form prioritised qdot (n,) from equality tasks (top first), thesis (5.13)-(5.14)."""
    qd = np.zeros(n)
    N = np.eye(n)  # projector onto the null space of the augmented Jacobian (5.10)
    JA = np.zeros((0, n))
    for task in eq_tasks:
        r = task.rows(state)
        J, xd = r.eq_J, r.eq_xd
        qd = qd + damped_pinv(J @ N, damping) @ (xd - J @ qd)  # (5.13)
        JA = np.vstack([JA, J])  # (5.11)
        N = np.eye(n) - damped_pinv(JA, damping) @ JA  # (5.10)
    if qd_lo is not None and qd_hi is not None:
        qd = np.clip(qd, qd_lo, qd_hi)
    return qd


class WeightedQP:
    """Single QP with weighted equality tasks and hard inequality tasks (cvxpy formulation, Clarabel).

    Args:
        n: joints; hard: inequality tasks (limits, collisions); soft: [(task, weight)].
    """

    def __init__(self, n: int, hard: Sequence[Task], soft: Sequence[tuple[Task, float]], eps: float = 1e-4) -> None:
        self.n, self.hard, self.soft = n, list(hard), list(soft)
        m_eq = sum(t.n_eq for t, _w in self.soft)
        m_prev = sum(t.n_ineq for t in self.hard)
        self.eps = eps
        self.qp = LevelQP.cached(n, m_eq, 0, m_prev)

    def solve(self, state: WbcState) -> np.ndarray:
        """qdot (n,)."""
        H, r = [], []
        for task, w in self.soft:
            rows = task.rows(state)
            H.append(np.sqrt(w) * rows.eq_J)
            r.append(np.sqrt(w) * rows.eq_xd)
        hard = stack_rows(self.hard, state, self.n)
        sol = self.qp.solve(H=np.vstack(H), r=np.concatenate(r), Gp=hard.ineq_A, hp=hard.ineq_b,
                            d=np.full(self.n, np.sqrt(self.eps)))  # 1/2 eps ||qdot||^2
        return sol.u
