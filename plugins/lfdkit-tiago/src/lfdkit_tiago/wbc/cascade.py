"""Hierarchical QP cascade at velocity level: thesis (5.16)-(5.19), Algorithm 2.

Levels are solved in priority order.  After level i:

* its equality rows are frozen, ``J_i qdot = J_i qdot_i*`` — realised exactly by
  optimising lower levels only in the null space Z of all frozen rows,
  ``qdot = qdot_i* + Z u`` (Z from an SVD, so redundant rows are harmless);
* its inequality rows are kept as ``A_i qdot <= b_i + w_i*`` with w_i* the optimal
  slack of level i.  This is the optimal set S_{i+1} of (5.16): rows that were
  satisfied stay inequalities (w* = 0), rows that could not be met stay at
  their least violation — Algorithm 2 lines 7-13 (an unmet row is active in
  every optimal point, so keeping it as ``<= b + w*`` equals freezing it).

Hence S_{i+1} is a subset of S_i (5.18): a lower level never degrades a higher one,
and an infeasible task is met as closely as possible through its slacks.  The
min-norm selection (5.17) is the small Tikhonov term eps ||u||^2 of each level.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .qp import LevelQP
from .tasks import Task, TaskRows, WbcState


@dataclass
class LevelReport:
    """Per-level outcome: task names, equality residual norm, slack norm, solver status, time [s]."""

    names: list[str]
    eq_residual: float
    slack: float
    status: str
    seconds: float


@dataclass
class CascadeResult:
    """qdot (n,) and one report per level."""

    qdot: np.ndarray
    levels: list[LevelReport] = field(default_factory=list)


def stack_rows(tasks: Sequence[Task], state: WbcState, n: int) -> TaskRows:
    """Stack the rows of the tasks of one level."""
    rows = []
    for t in tasks:
        try:
            rows.append(t.rows(state))
        except (IndexError, ValueError, TypeError) as exc:  # e.g. a Jacobian of the wrong shape
            raise ValueError(f"WBC task {t.name!r} cannot form its rows from the state "
                             f"(Jacobians must be (6, {n}) and (3, {n})): {exc}") from exc
    for t, r in zip(tasks, rows):
        want = {"eq_J": (t.n_eq, n), "eq_xd": (t.n_eq,), "ineq_A": (t.n_ineq, n), "ineq_b": (t.n_ineq,)}
        for name, shape in want.items():
            got = np.shape(getattr(r, name))
            if got != shape:
                raise ValueError(f"WBC task {t.name!r}: {name} has shape {got}, expected {shape} "
                                 f"(n_eq={t.n_eq}, n_ineq={t.n_ineq}, {n} joints); check the Jacobians in the state")
            if not np.all(np.isfinite(getattr(r, name))):
                raise ValueError(f"WBC task {t.name!r}: {name} is not finite (NaN/inf)")
    return TaskRows(
        np.vstack([r.eq_J for r in rows]) if rows else np.zeros((0, n)),
        np.concatenate([r.eq_xd for r in rows]) if rows else np.zeros(0),
        np.vstack([r.ineq_A for r in rows]) if rows else np.zeros((0, n)),
        np.concatenate([r.ineq_b for r in rows]) if rows else np.zeros(0),
    )


def null_space(J: np.ndarray, n: int, rtol: float = 1e-9) -> np.ndarray:
    """(n, n) orthonormal basis of null(J) in its first columns, zero-padded."""
    Z = np.zeros((n, n))
    if J.shape[0] == 0:
        return np.eye(n)
    _u, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > rtol * max(1.0, s[0] if s.size else 0.0)))
    basis = vt[rank:].T
    Z[:, : basis.shape[1]] = basis
    return Z


class HierarchicalQP:
    """Strict-priority cascade of task levels (list of lists of tasks, top first).

    Args:
        n: number of joints.
        levels: tasks per priority level.
        eps: min-norm / damping weight of every level QP.
        use_cvxpy_solve: solve each level through cvxpy's ``Problem.solve``
            instead of the canonicalised fast path (reference; ~10x slower).
        shortcut: skip Clarabel for a level whose unconstrained optimum already
            satisfies all its inequalities (exact; see :meth:`LevelQP.solve`).
    """

    def __init__(self, n: int, levels: Sequence[Sequence[Task]], eps: float = 1e-4, use_cvxpy_solve: bool = False,
                 shortcut: bool = True) -> None:
        self.n = n
        self.levels = [list(lv) for lv in levels]
        self.use_cvxpy_solve = use_cvxpy_solve
        self.shortcut = shortcut
        self.qps: list[LevelQP] = []
        m_prev = 0
        for lv in self.levels:
            m_eq = sum(t.n_eq for t in lv)
            m_in = sum(t.n_ineq for t in lv)
            self.qps.append(LevelQP.cached(n, m_eq, m_in, m_prev, eps))
            m_prev += m_in
        self.eps = eps

    def solve(self, state: WbcState) -> CascadeResult:
        """Joint velocities qdot (n,) for the current state (Algorithm 2)."""
        n = self.n
        qd = np.zeros(n)
        Z = np.eye(n)
        frozen_J = np.zeros((0, n))
        prev_A, prev_b = np.zeros((0, n)), np.zeros(0)
        reports: list[LevelReport] = []
        for tasks, qp in zip(self.levels, self.qps):
            t0 = time.perf_counter()
            rows = stack_rows(tasks, state, n)
            vals = {"c": self.eps * (Z.T @ qd)}
            if qp.m_eq:
                vals["H"], vals["r"] = rows.eq_J @ Z, rows.eq_xd - rows.eq_J @ qd
            if qp.m_in:
                vals["G"], vals["h"] = rows.ineq_A @ Z, rows.ineq_b - rows.ineq_A @ qd
            if qp.m_prev:
                vals["Gp"], vals["hp"] = prev_A @ Z, prev_b - prev_A @ qd
            sol = qp.solve_cvxpy(**vals) if self.use_cvxpy_solve else qp.solve(shortcut=self.shortcut, **vals)
            ok = sol.status.lower() in ("solved", "optimal", "almostsolved", "optimal_inaccurate")
            if ok and np.all(np.isfinite(sol.u)):
                qd = qd + Z @ sol.u
            slack = 0.0
            if qp.m_in:
                w_star = np.maximum(0.0, rows.ineq_A @ qd - rows.ineq_b)
                slack = float(np.linalg.norm(w_star))
                prev_A = np.vstack([prev_A, rows.ineq_A])
                prev_b = np.concatenate([prev_b, rows.ineq_b + w_star + 1e-9])
            res = 0.0
            if qp.m_eq:
                res = float(np.linalg.norm(rows.eq_J @ qd - rows.eq_xd))
                frozen_J = np.vstack([frozen_J, rows.eq_J])
                Z = null_space(frozen_J, n)
            reports.append(LevelReport([t.name for t in tasks], res, slack, sol.status, time.perf_counter() - t0))
        return CascadeResult(qd, reports)
