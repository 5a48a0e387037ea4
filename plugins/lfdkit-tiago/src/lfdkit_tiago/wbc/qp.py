"""One priority level of the cascade as a parametrised QP: cvxpy formulates, Clarabel solves.

The level problem, thesis (5.16) written in the null space of the levels above
(qdot = qdot_prev + Z u, see :mod:`lfdkit_tiago.wbc.cascade`)::

    min_{u, w}  1/2 ||H u - r||^2 + 1/2 ||w||^2 + eps/2 ||u||^2 + c^T u
    s.t.        G u - w <= h          (this level's inequalities, slack w)
                Gp u    <= hp         (inequalities of the higher levels, relaxed by their optimal slacks)

is written once in cvxpy with Parameters (DPP).  cvxpy canonicalises it once;
because the canonical data (P, q, A, b of Clarabel's ``A x + s = b, s in K``)
is affine in the parameter values, the map parameters -> data is recovered
once, exactly, by probing cvxpy's parametrised program, and each solve then
costs one mat-vec plus an in-place data update of one persistent
Clarabel solver and its solve (cvxpy's ``Problem.solve`` re-runs
its Python chain and costs ~1-2 ms per level; this path ~0.13 ms).  The
reference path :meth:`LevelQP.solve_cvxpy` goes through ``Problem.solve`` and
is used by the tests to check the fast path.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp


_CACHE: dict[tuple, "LevelQP"] = {}


@dataclass
class LevelSolution:
    """u (n,), slack w (m_in,), Clarabel status string."""

    u: np.ndarray
    w: np.ndarray
    status: str


class LevelQP:
    """Parametrised QP of one level with fixed sizes.

    Args:
        n: number of joint velocities (columns of H, G, Gp).
        m_eq: rows of the least-squares task (H, r); 0 for none.
        m_in: rows of this level's inequalities (G, h); 0 for none.
        m_prev: rows of higher-level inequalities (Gp, hp); 0 for none.
        eps: Tikhonov weight of ||u||^2 (min-norm, thesis (5.17), and damping).
    """

    def __init__(self, n: int, m_eq: int, m_in: int, m_prev: int, eps: float = 1e-4) -> None:
        self.n, self.m_eq, self.m_in, self.m_prev = n, m_eq, m_in, m_prev
        self.eps = eps
        u = cp.Variable(n, name="u")
        self._u = u
        self._w = cp.Variable(m_in, name="w") if m_in else None
        self.params: dict[str, cp.Parameter] = {}
        obj = 0.5 * eps * cp.sum_squares(u)
        cons = []
        c = self._param("c", (n,))
        obj = obj + c @ u
        if m_eq:
            H, r = self._param("H", (m_eq, n)), self._param("r", (m_eq,))
            obj = obj + 0.5 * cp.sum_squares(H @ u - r)
        if m_in:
            G, h = self._param("G", (m_in, n)), self._param("h", (m_in,))
            obj = obj + 0.5 * cp.sum_squares(self._w)
            cons.append(G @ u - self._w <= h)
        if m_prev:
            Gp, hp = self._param("Gp", (m_prev, n)), self._param("hp", (m_prev,))
            cons.append(Gp @ u <= hp)
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        if not self.problem.is_dpp():  # pragma: no cover - formulation bug
            raise RuntimeError("level QP is not DPP")
        self._canonicalise()
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.presolve_enable = False
        self.settings.tol_gap_abs = 1e-8
        self.settings.tol_gap_rel = 1e-8
        self.settings.tol_feas = 1e-8
        self.settings.equilibrate_enable = False  # rows are already well scaled (m/s, rad/s)
        self._solver = None  # created on the first solve, then updated in place

    @classmethod
    def cached(cls, n: int, m_eq: int, m_in: int, m_prev: int, eps: float = 1e-4) -> "LevelQP":
        """A shared instance per size (canonicalisation costs ~1 s; solving is stateless)."""
        key = (n, m_eq, m_in, m_prev, float(eps))
        if key not in _CACHE:
            _CACHE[key] = cls(n, m_eq, m_in, m_prev, eps)
        return _CACHE[key]

    def _param(self, name: str, shape: tuple[int, ...]) -> cp.Parameter:
        par = cp.Parameter(shape, name=name)
        par.value = np.zeros(shape)
        self.params[name] = par
        return par

    # ---------------------------------------------------------- canonical data
    def _values(self, theta: np.ndarray) -> dict[int, np.ndarray]:
        out, k = {}, 0
        for par in self.params.values():
            size = int(np.prod(par.shape))
            out[par.id] = theta[k : k + size].reshape(par.shape)
            k += size
        return out

    def _data(self, theta: np.ndarray):
        P, q, _d, A, b = self._pp.apply_parameters(self._values(theta), quad_obj=True, keep_zeros=True)
        P = sp.csc_matrix(sp.triu(P, format="csc"))
        A = sp.csc_matrix(-A)  # cvxpy: A x + b in K ; Clarabel: A x + s = b
        return P, np.asarray(q, float), A, np.asarray(b, float)

    def _canonicalise(self) -> None:
        data, _chain, _inv = self.problem.get_problem_data(cp.CLARABEL)
        self._pp = data["param_prob"]
        dims = data["dims"]
        if dims.soc or dims.exp or dims.psd or dims.p3d:
            raise RuntimeError("level QP canonicalised to non-polyhedral cones")
        self.cones = []
        if dims.zero:
            self.cones.append(clarabel.ZeroConeT(dims.zero))
        if dims.nonneg:
            self.cones.append(clarabel.NonnegativeConeT(dims.nonneg))
        self.n_theta = sum(int(np.prod(p.shape)) for p in self.params.values())
        P0, q0, A0, b0 = self._data(np.zeros(self.n_theta))
        self._P_pat, self._A_pat = (P0.indices, P0.indptr, P0.shape), (A0.indices, A0.indptr, A0.shape)
        d0 = np.concatenate([P0.data, q0, A0.data, b0])
        M = np.zeros((d0.size, self.n_theta))
        e = np.zeros(self.n_theta)
        for j in range(self.n_theta):  # exact: the data are affine in the parameters
            e[j] = 1.0
            P, q, A, b = self._data(e)
            if not (np.array_equal(P.indices, P0.indices) and np.array_equal(A.indices, A0.indices)):
                raise RuntimeError("sparsity pattern of the canonical data changed while probing")
            M[:, j] = np.concatenate([P.data, q, A.data, b]) - d0
            e[j] = 0.0
        self._d0, self._M = d0, sp.csr_matrix(M)
        self._split = np.cumsum([P0.data.size, q0.size, A0.data.size])
        cols = self._pp.var_id_to_col
        self._u_col = cols[self._u.id]
        self._w_col = cols[self._w.id] if self._w is not None else None

    def _theta(self, **values: np.ndarray) -> np.ndarray:
        parts = []
        for name, par in self.params.items():
            v = values.get(name)
            parts.append(np.zeros(par.size) if v is None else np.asarray(v, float).reshape(-1))
        return np.concatenate(parts)

    # ------------------------------------------------------------------- solve
    def unconstrained(self, **values: np.ndarray) -> np.ndarray:
        """Minimiser u (n,) of the objective with w = 0 and no constraints: (eps I + H^T H) u = H^T r - c."""
        A = self.eps * np.eye(self.n)
        b = -np.asarray(values.get("c", np.zeros(self.n)), float)
        if self.m_eq:
            H, r = np.asarray(values["H"], float), np.asarray(values["r"], float)
            A = A + H.T @ H
            b = b + H.T @ r
        return np.linalg.solve(A, b)

    def solve(self, shortcut: bool = True, **values: np.ndarray) -> LevelSolution:
        """Fast path. Keyword arrays: H (m_eq, n), r, G (m_in, n), h, Gp (m_prev, n), hp, c (n,).

        With ``shortcut`` the unconstrained minimiser (w = 0) is tried first: if it
        satisfies every inequality it *is* the optimum of this convex QP (exact, the
        first step of an active-set method) and Clarabel is not called.
        """
        if shortcut:
            u = self.unconstrained(**values)
            ok = True
            if self.m_in:
                ok = bool(np.all(np.asarray(values["G"]) @ u <= np.asarray(values["h"]) + 1e-10))
            if ok and self.m_prev:
                ok = bool(np.all(np.asarray(values["Gp"]) @ u <= np.asarray(values["hp"]) + 1e-10))
            if ok:
                return LevelSolution(u, np.zeros(self.m_in), "Solved")
        d = self._d0 + self._M @ self._theta(**values)
        i1, i2, i3 = self._split
        if self._solver is None:
            P = sp.csc_matrix((d[:i1], self._P_pat[0], self._P_pat[1]), shape=self._P_pat[2])
            A = sp.csc_matrix((d[i2:i3], self._A_pat[0], self._A_pat[1]), shape=self._A_pat[2])
            self._solver = clarabel.DefaultSolver(P, d[i1:i2], A, d[i3:], self.cones, self.settings)
        else:  # same sparsity: hand Clarabel the new nonzeros (no re-factorisation of the pattern)
            self._solver.update(P=d[:i1], q=d[i1:i2], A=d[i2:i3], b=d[i3:])
        sol = self._solver.solve()
        x = np.asarray(sol.x)
        u = x[self._u_col : self._u_col + self.n]
        w = x[self._w_col : self._w_col + self.m_in] if self._w_col is not None else np.zeros(0)
        return LevelSolution(u.copy(), w.copy(), str(sol.status))

    def solve_cvxpy(self, **values: np.ndarray) -> LevelSolution:
        """Reference path through cvxpy's ``Problem.solve`` (slow; for tests and benchmarks)."""
        for name, par in self.params.items():
            v = values.get(name)
            par.value = np.zeros(par.shape) if v is None else np.asarray(v, float).reshape(par.shape)
        self.problem.solve(solver=cp.CLARABEL)
        w = self._w.value if self._w is not None else np.zeros(0)
        return LevelSolution(np.asarray(self._u.value), np.asarray(w), str(self.problem.status))
