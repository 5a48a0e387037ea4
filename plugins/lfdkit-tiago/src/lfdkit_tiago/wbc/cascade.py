"""Hierarchical QP cascade at velocity level: thesis (5.16)-(5.19), Algorithm 2.

Levels are solved in priority order, each *exactly* (no regularisation that could
trade its task error for anything else).  After level i the optimal set S_{i+1} of
(5.16) is described as in (5.19):

* its equality rows are frozen, ``J_i qdot = J_i qdot_i*`` (the optimal J_i qdot of a
  least-squares task is unique) — realised exactly by optimising lower levels only in
  the null space Z of all frozen rows, ``qdot = qdot_i* + Z u`` (Z from an SVD, so
  redundant rows are harmless);
* its inequality rows that could not be met (optimal slack w_k* > 0) are active in
  every optimal point — the optimal slack is unique — and are frozen as equalities
  ``A_k qdot = A_k qdot_i*`` in the same null space (Algorithm 2 lines 7-13);
* all its inequality rows are carried down as ``A_i qdot <= b_i + w_i*`` (satisfied by
  qdot_i*, so every lower level is feasible), relaxed by CARRY_RELAX (1e-9) only where
  the level's optimum was not certified (Clarabel's interior point without polish).

Hence S_{i+1} is a subset of S_i (5.18): a lower level never degrades a higher one,
and an infeasible task is met as closely as possible through its slacks.  Each level
is solved by :class:`~lfdkit_tiago.wbc.qp.LevelQP`: in closed form where no inequality
is active, else by Clarabel followed by an exact, KKT-checked polish of its active set.
The minimum-norm selection (5.17), ``qdot* = argmin_{qdot in S_{r+1}} ||qdot||^2``, is a
last stage of its own over the final set, so it cannot degrade any task.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .qp import LevelQP, null_basis
from .tasks import Task, TaskRows, WbcState

#: an inequality row with optimal slack above this [m/s, rad/s] is frozen as an equality
SLACK_FREEZE_TOL = 1e-8
#: carried rows of a level whose optimum was not certified are relaxed by this much [m/s, rad/s]
CARRY_RELAX = 1e-9
OK_STATUS = ("solved", "optimal", "almostsolved", "optimal_inaccurate")


@dataclass
class LevelReport:
    """Per-level outcome at the returned qdot.

    names: its tasks; eq_residual: ||J qdot - xdot||; slack: ||max(0, A qdot - b)||;
    status: solver status; method: how the level QP was solved (``closed_form``,
    ``warm_start``, ``warm_active_set``, ``polished``, ``clarabel``, ``cvxpy``; see
    :class:`~lfdkit_tiago.wbc.qp.LevelSolution`); seconds: solve time [s].
    """

    names: list[str]
    eq_residual: float
    slack: float
    status: str
    seconds: float
    method: str = ""


@dataclass
class CascadeResult:
    """qdot (n,), one report per level, and the final min-norm stage's status and method."""

    qdot: np.ndarray
    levels: list[LevelReport] = field(default_factory=list)
    min_norm_status: str = "Solved"
    min_norm_method: str = "closed_form"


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


def null_space(J: np.ndarray, n: int) -> np.ndarray:
    """(n, n) orthonormal basis of null(J), J (m, n), in its first columns, zero-padded (fixed QP sizes)."""
    Z = np.zeros((n, n))
    basis = null_basis(J)
    Z[:, : basis.shape[1]] = basis
    return Z


class HierarchicalQP:
    """Strict-priority cascade of task levels (list of lists of tasks, top first).

    Args:
        n: number of joints.
        levels: tasks per priority level.
        use_cvxpy_solve: solve each level through cvxpy's ``Problem.solve``
            instead of the canonicalised fast path (reference; ~10x slower; not polished).
        shortcut: skip Clarabel for a level whose unconstrained optimum already
            satisfies all its inequalities, or whose last-tick point or active set is
            certified optimal by the KKT test (exact; see :meth:`LevelQP.solve`).

    The instance remembers, per level, the last tick's qdot and active set (warm starts
    only: every answer is certified, so results do not depend on the history).
    """

    def __init__(self, n: int, levels: Sequence[Sequence[Task]], use_cvxpy_solve: bool = False,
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
            self.qps.append(LevelQP.cached(n, m_eq, m_in, m_prev))
            m_prev += m_in
        # min-norm stage (5.17): min 1/2 ||qdot + Z u||^2 subject to every carried inequality
        self.min_norm_qp = LevelQP.cached(n, 0, 0, m_prev) if m_prev else None
        # per level (and the min-norm stage): last tick's qdot, active set and method (warm starts, certified)
        self._warm: list[tuple[np.ndarray, tuple | None, str] | None] = [None] * (len(self.levels) + 1)

    def _solve(self, k: int, qp: LevelQP, qd: np.ndarray, Z: np.ndarray, anchor: np.ndarray, vals: dict):
        if self.use_cvxpy_solve:
            return qp.solve_cvxpy(**vals)
        warm_u = warm_active = None
        warm_first = False
        if self._warm[k] is not None:
            q_last, warm_active, last_method = self._warm[k]
            warm_u = Z.T @ (q_last - qd)  # last tick's point, projected onto this tick's affine set
            warm_first = last_method != "closed_form"
        return qp.solve(shortcut=self.shortcut, anchor=anchor, warm_u=warm_u, warm_active=warm_active,
                        warm_first=warm_first, **vals)

    def _keep_active(self, k: int) -> tuple | None:
        """The active set remembered for level k (kept when this tick needed none)."""
        return None if self._warm[k] is None else self._warm[k][1]

    def solve(self, state: WbcState) -> CascadeResult:
        """Joint velocities qdot (n,) for the current state (Algorithm 2, then (5.17))."""
        n = self.n
        qd = np.zeros(n)
        Z = np.eye(n)
        frozen = np.zeros((0, n))  # rows held at their value: equality tasks, unmet inequality rows
        keep_A, keep_b = np.zeros((0, n)), np.zeros(0)  # carried inequalities keep_A qdot <= keep_b
        level_rows: list[TaskRows] = []
        meta: list[tuple[str, float, str]] = []
        for k, (tasks, qp) in enumerate(zip(self.levels, self.qps)):
            t0 = time.perf_counter()
            rows = stack_rows(tasks, state, n)
            pad = (~np.any(Z != 0.0, axis=0)).astype(float)  # zero columns of Z do not move qdot
            vals = {"d": pad}
            if qp.m_eq:
                vals["H"], vals["r"] = rows.eq_J @ Z, rows.eq_xd - rows.eq_J @ qd
            if qp.m_in:
                vals["G"], vals["h"] = rows.ineq_A @ Z, rows.ineq_b - rows.ineq_A @ qd
            if qp.m_prev:
                vals["Gp"], vals["hp"] = keep_A @ Z, keep_b - keep_A @ qd
            sol = self._solve(k, qp, qd, Z, Z.T @ qd, vals)
            if sol.status.lower() in OK_STATUS and np.all(np.isfinite(sol.u)):
                qd = qd + Z @ sol.u
                self._warm[k] = (qd.copy(), sol.active if sol.active is not None else self._keep_active(k), sol.method)
            new_frozen = [frozen]
            if qp.m_in:
                viol = rows.ineq_A @ qd - rows.ineq_b
                new_frozen.append(rows.ineq_A[viol > SLACK_FREEZE_TOL])
                keep_A = np.vstack([keep_A, rows.ineq_A])
                relax = CARRY_RELAX if sol.method in ("clarabel", "cvxpy") else 0.0  # uncertified: rounding
                keep_b = np.concatenate([keep_b, rows.ineq_b + np.maximum(viol, 0.0) + relax])
            if qp.m_eq:
                new_frozen.append(rows.eq_J)
            if sum(f.shape[0] for f in new_frozen[1:]):
                frozen = np.vstack(new_frozen)
                Z = null_space(frozen, n)
            level_rows.append(rows)
            meta.append((sol.status, time.perf_counter() - t0, sol.method))
        status, method = "Solved", "closed_form"
        if self.min_norm_qp is None:
            qd = qd - Z @ (Z.T @ qd)  # (5.17) over the affine set qd + range(Z)
        else:
            vals = {"d": np.ones(n), "c": Z.T @ qd, "Gp": keep_A @ Z, "hp": keep_b - keep_A @ qd}
            k = len(self.levels)
            sol = self._solve(k, self.min_norm_qp, qd, Z, np.zeros(n), vals)
            status, method = sol.status, sol.method
            if status.lower() in OK_STATUS and np.all(np.isfinite(sol.u)):
                qd = qd + Z @ sol.u
                self._warm[k] = (qd.copy(), sol.active if sol.active is not None else self._keep_active(k), sol.method)
        reports = []
        for tasks, rows, (st, sec, how) in zip(self.levels, level_rows, meta):
            res = float(np.linalg.norm(rows.eq_J @ qd - rows.eq_xd)) if rows.eq_J.shape[0] else 0.0
            slack = float(np.linalg.norm(np.maximum(0.0, rows.ineq_A @ qd - rows.ineq_b))) if rows.ineq_A.shape[0] else 0.0
            reports.append(LevelReport([t.name for t in tasks], res, slack, st, sec, how))
        return CascadeResult(qd, reports, status, method)
