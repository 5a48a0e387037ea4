"""One priority level of the cascade as a parametrised QP: cvxpy formulates, Clarabel solves.

The level problem, thesis (5.16) written in the null space of the levels above
(qdot = qdot_prev + Z u, see :mod:`lfdkit_tiago.wbc.cascade`)::

    min_{u, w}  1/2 ||H u - r||^2 + 1/2 ||w||^2 + 1/2 ||d o u||^2 + c^T u
    s.t.        G u - w <= h          (this level's inequalities, slack w)
                Gp u    <= hp         (inequalities of the higher levels, relaxed by their optimal slacks)

with ``d o u`` the elementwise product.  The cascade solves its task levels with
``c = 0`` and ``d`` = 1 only on the zero (padding) columns of Z, which do not move
qdot: no term can trade task error for anything else, so each level is solved
exactly, and the min-norm selection (5.17) is a last stage of its own
(``m_eq = m_in = 0``, ``d = 1``, ``c = Z^T qdot``, i.e. min 1/2 ||qdot + Z u||^2).

The problem is written once in cvxpy with Parameters (DPP).  cvxpy canonicalises it once;
because the canonical data (P, q, A, b of Clarabel's ``A x + s = b, s in K``)
is affine in the parameter values, the map parameters -> data is recovered
once, exactly, by probing cvxpy's parametrised program (and checked at a random
point), and each solve then
costs one mat-vec plus an in-place data update of one persistent
Clarabel solver and its solve (cvxpy's ``Problem.solve`` re-runs
its Python chain and costs ~1-2 ms per level; this path ~0.13 ms).  The
reference path :meth:`LevelQP.solve_cvxpy` goes through ``Problem.solve`` and
is used by the tests to check the fast path.

Clarabel's answer is an interior point accurate to its tolerances (1e-10 here);
:meth:`LevelQP.solve` then *polishes* it: the rows it finds active are solved as
equalities in closed form and the result is kept only if it satisfies the KKT
conditions of the level (primal feasibility, multiplier signs) to 1e-9, so an
identified active set gives the level's optimum to rounding error.
"""

from __future__ import annotations

from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from scipy.optimize import nnls


_CACHE: dict[tuple, "LevelQP"] = {}

#: singular values below RANK_RTOL * max(1, s_max) count as zero (rank decisions, pseudo-inverses)
RANK_RTOL = 1e-9
#: a row within ACTIVE_TOL of its bound in Clarabel's answer is tried as active when polishing
ACTIVE_TOL = 1e-6
#: KKT tolerance a polished point must meet (feasibility, slack and multiplier signs) [m/s, rad/s]
KKT_TOL = 1e-9
#: Clarabel's gap / feasibility tolerances (its defaults are 1e-8)
CLARABEL_TOL = 1e-10


@dataclass
class LevelSolution:
    """u (n,), slack w (m_in,), Clarabel status string, and how u was found.

    ``method`` is ``"closed_form"`` (no constraint active: least squares),
    ``"warm_start"`` / ``"warm_active_set"`` (last tick's point / active set, certified
    optimal, see :meth:`LevelQP.solve`), ``"polished"`` (Clarabel, then its active set
    solved exactly and KKT-checked), ``"clarabel"`` (Clarabel's interior point as
    returned; polishing failed) or ``"cvxpy"``.  ``active``: the (m_in,), (m_prev,)
    active-set masks behind a polished / warm-active-set answer.
    """

    u: np.ndarray
    w: np.ndarray
    status: str
    method: str = "clarabel"
    active: tuple[np.ndarray, np.ndarray] | None = None


def svd_rank(s: np.ndarray) -> int:
    """Numerical rank from singular values s (descending): s_k > RANK_RTOL * max(1, s_0)."""
    if s.size == 0:
        return 0
    return int(np.count_nonzero(s > RANK_RTOL * max(1.0, float(s[0]))))


def lstsq_min_norm(M: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solution x (n,) of M x ~ y, M (m, n): x = M^+ y (thesis (5.12)), by SVD."""
    n = M.shape[1]
    if M.shape[0] == 0:
        return np.zeros(n)
    if M.shape[0] == 1:  # one row m: x = m y / ||m||^2 (same rank rule as below)
        nrm = float(np.sqrt(M[0] @ M[0]))
        return M[0] * (float(y[0]) / nrm**2) if nrm > RANK_RTOL * max(1.0, nrm) else np.zeros(n)
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    k = svd_rank(s)
    return Vt[:k].T @ ((U[:, :k].T @ y) / s[:k])


def null_basis(M: np.ndarray) -> np.ndarray:
    """(n, n - rank) orthonormal basis of null(M), M (m, n), by SVD."""
    n = M.shape[1]
    if M.shape[0] == 0:
        return np.eye(n)
    _U, s, Vt = np.linalg.svd(M, full_matrices=True)
    return Vt[svd_rank(s):].T


class LevelQP:
    """Parametrised QP of one level with fixed sizes.

    Args:
        n: number of joint velocities (columns of H, G, Gp).
        m_eq: rows of the least-squares task (H, r); 0 for none.
        m_in: rows of this level's inequalities (G, h); 0 for none.
        m_prev: rows of higher-level inequalities (Gp, hp); 0 for none.

    Parameters of a solve (keyword arrays): H (m_eq, n), r (m_eq,), G (m_in, n), h (m_in,),
    Gp (m_prev, n), hp (m_prev,), c (n,), d (n,) >= 0; missing ones are zero.
    """

    def __init__(self, n: int, m_eq: int, m_in: int, m_prev: int) -> None:
        self.n, self.m_eq, self.m_in, self.m_prev = n, m_eq, m_in, m_prev
        u = cp.Variable(n, name="u")
        self._u = u
        self._w = cp.Variable(m_in, name="w") if m_in else None
        self.params: dict[str, cp.Parameter] = {}
        c, d = self._param("c", (n,)), self._param("d", (n,))
        obj = 0.5 * cp.sum_squares(cp.multiply(d, u)) + c @ u
        cons = []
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
        self.settings.tol_gap_abs = CLARABEL_TOL
        self.settings.tol_gap_rel = CLARABEL_TOL
        self.settings.tol_feas = CLARABEL_TOL
        self.settings.tol_ktratio = 1e-8
        self.settings.equilibrate_enable = False  # rows are already well scaled (m/s, rad/s)
        self._solver = None  # created on the first solve, then updated in place

    @classmethod
    def cached(cls, n: int, m_eq: int, m_in: int, m_prev: int) -> "LevelQP":
        """A shared instance per size (canonicalisation costs ~1 s; solving is stateless)."""
        key = (n, m_eq, m_in, m_prev)
        if key not in _CACHE:
            _CACHE[key] = cls(n, m_eq, m_in, m_prev)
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

    def _flat(self, theta: np.ndarray) -> np.ndarray:
        P, q, A, b = self._data(theta)
        if not (np.array_equal(P.indices, self._P_pat[0]) and np.array_equal(A.indices, self._A_pat[0])):
            raise RuntimeError("sparsity pattern of the canonical data changed while probing")
        return np.concatenate([P.data, q, A.data, b])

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
        for j in range(self.n_theta):  # the data are affine in the parameters (checked below)
            e[j] = 1.0
            M[:, j] = self._flat(e) - d0
            e[j] = 0.0
        theta = np.random.default_rng(0).normal(size=self.n_theta)
        if not np.allclose(self._flat(theta), d0 + M @ theta, rtol=1e-12, atol=1e-12):  # pragma: no cover
            raise RuntimeError("canonical data of the level QP are not affine in its parameters")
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

    # ------------------------------------------------------------ closed forms
    def _arrays(self, values: dict) -> dict[str, np.ndarray]:
        """All parameters as float arrays of their shapes (zeros where not given, empty where absent)."""
        shapes = {"c": (self.n,), "d": (self.n,), "H": (self.m_eq, self.n), "r": (self.m_eq,),
                             "G": (self.m_in, self.n), "h": (self.m_in,), "Gp": (self.m_prev, self.n), "hp": (self.m_prev,)}
        return {name: (np.zeros(shape) if values.get(name) is None or 0 in shape
                       else np.asarray(values[name], float).reshape(shape)) for name, shape in shapes.items()}

    def _stacked(self, v: dict[str, np.ndarray], rows_G: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
        """(M, y) with objective == 1/2 ||M u - y||^2 + const: M = [H; G_rows; diag(d)], or None.

        y = [r; h_rows; -c/d] where d > 0; a linear term c_j with d_j = 0 is absorbed
        as y += z with M^T z = -c (possible iff c lies in the row space of M; else the
        unconstrained objective is unbounded and None is returned).
        """
        d, c = v["d"], v["c"]
        on = d > 0
        if not on.any() and not c.any() and (rows_G is None or not rows_G.any()):
            return v["H"], v["r"]  # the common task level: 1/2 ||H u - r||^2
        blocks, rhs = [], []
        if self.m_eq:
            blocks.append(v["H"])
            rhs.append(v["r"])
        if rows_G is not None and rows_G.any():
            blocks.append(v["G"][rows_G])
            rhs.append(v["h"][rows_G])
        blocks.append(np.eye(self.n)[on] * d[on, None])
        rhs.append(-c[on] / d[on])
        M, y = np.vstack(blocks), np.concatenate(rhs)
        c_off = np.where(on, 0.0, c)
        if np.any(c_off != 0.0):
            z = lstsq_min_norm(M.T, -c_off)
            if np.linalg.norm(M.T @ z + c_off) > KKT_TOL * max(1.0, float(np.linalg.norm(c_off))):
                return None
            y = y + z
        return M, y

    def least_squares(self, anchor: np.ndarray | None = None, **values: np.ndarray) -> np.ndarray | None:
        """Unconstrained minimiser u (n,) of the objective with w = 0, closest to -anchor (None if unbounded).

        Minimisers of 1/2 ||M u - y||^2 form u_0 + null(M); the one minimising
        ||anchor + u|| is u = M^+ (y + M anchor) - anchor (with anchor = Z^T qdot: the
        minimiser of least total joint-velocity norm, thesis (5.17)).
        """
        return self._least_squares(self._arrays(values), anchor)

    def _least_squares(self, v: dict[str, np.ndarray], anchor: np.ndarray | None) -> np.ndarray | None:
        if not self.m_eq:  # M = diag(d) on d > 0: u = -c / d there, -anchor elsewhere (no factorisation)
            d, c = v["d"], v["c"]
            on = d > 0
            if np.any(c[~on]):
                return None
            u = np.zeros(self.n) if anchor is None else -np.asarray(anchor, float)
            u[on] = -c[on] / d[on]
            return u
        My = self._stacked(v)
        if My is None:
            return None
        M, y = My
        if anchor is None:
            return lstsq_min_norm(M, y)
        return lstsq_min_norm(M, y + M @ anchor) - anchor

    def _feasible(self, v: dict[str, np.ndarray], u: np.ndarray, tol: float) -> bool:
        """u satisfies G u <= h and Gp u <= hp to tol (w = 0)."""
        if self.m_in and not np.all(v["G"] @ u <= v["h"] + tol):
            return False
        return not self.m_prev or bool(np.all(v["Gp"] @ u <= v["hp"] + tol))

    def active_rows(self, u: np.ndarray, **values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Boolean masks (m_in,), (m_prev,) of the rows within ACTIVE_TOL of their bound at u."""
        return self._active_rows(self._arrays(values), u)

    def _active_rows(self, v: dict[str, np.ndarray], u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pen = v["G"] @ u - v["h"] > -ACTIVE_TOL * np.maximum(1.0, np.abs(v["h"]))
        act = v["Gp"] @ u - v["hp"] > -ACTIVE_TOL * np.maximum(1.0, np.abs(v["hp"]))
        return pen, act

    def kkt_point(self, u: np.ndarray, pen: np.ndarray, act: np.ndarray, **values: np.ndarray) -> np.ndarray | None:
        """Optimum (n,) of the level for a guessed active set, nearest to u, or None if it fails the KKT test.

        ``pen`` (m_in,) marks this level's rows taken as violated-or-tight (penalised
        least-squares rows, slack w = G u - h), ``act`` (m_prev,) the higher levels'
        rows taken as equalities ``Gp_C u = hp_C``.  The equality-constrained least
        squares is solved in the null space of Gp_C (one SVD), moving u as little as
        possible.  The point is returned only if it meets the KKT conditions of the level
        QP to KKT_TOL: primal feasibility of the other rows, w >= 0 on the penalised
        rows, and multipliers lam >= 0 with grad + Gp_C^T lam = 0 (non-negative least
        squares).  The QP is convex, so such a point is optimal.
        """
        return self._kkt_point(self._arrays(values), u, pen, act)

    def _kkt_point(self, v: dict[str, np.ndarray], u: np.ndarray, pen: np.ndarray, act: np.ndarray) -> np.ndarray | None:
        My = self._stacked(v, pen)
        if My is None:
            return None
        M, y = My
        C, e = v["Gp"][act], v["hp"][act]
        k = 0
        if C.shape[0]:  # u + du with C (u + du) = e, du smallest; Nc: null(C)
            U, s, Vt = np.linalg.svd(C, full_matrices=True)
            k = svd_rank(s)
            du = Vt[:k].T @ ((U[:, :k].T @ (e - C @ u)) / s[:k])
            Nc = Vt[k:].T
            if np.linalg.norm(C @ (u + du) - e) > KKT_TOL * max(1.0, float(np.linalg.norm(e))):
                return None  # inconsistent rows: not an active set
            u0 = u + du
        else:
            u0, Nc = u, None
        if Nc is None:
            up = u0 + lstsq_min_norm(M, y - M @ u0)
        elif Nc.shape[1]:
            up = u0 + Nc @ lstsq_min_norm(M @ Nc, y - M @ u0)
        else:
            up = u0
        if self.m_in:  # per-row tolerances, relative to the bound where it exceeds 1
            g, tol = v["G"] @ up - v["h"], KKT_TOL * np.maximum(1.0, np.abs(v["h"]))
            if np.any((g > tol)[~pen]) or np.any((g < -tol)[pen]):
                return None
        if self.m_prev:
            if np.any((v["Gp"] @ up - v["hp"] > KKT_TOL * np.maximum(1.0, np.abs(v["hp"])))[~act]):
                return None
            if C.shape[0]:  # grad + C^T lam = 0, lam >= 0
                grad = M.T @ (M @ up - y)
                scale = KKT_TOL * max(1.0, float(np.linalg.norm(grad)))
                if k == C.shape[0]:  # independent rows: lam is unique, C^T = V S U^T
                    lam = U[:, :k] @ ((Vt[:k] @ -grad) / s[:k])
                    if np.any(lam < -scale) or np.linalg.norm(C.T @ lam + grad) > scale:
                        return None
                elif nnls(C.T, -grad)[1] > scale:  # dependent rows: some lam >= 0 must exist
                    return None
        elif np.linalg.norm(M.T @ (M @ up - y)) > KKT_TOL * max(1.0, float(np.linalg.norm(M.T @ y))):
            return None
        return up

    def polish(self, u: np.ndarray, **values: np.ndarray) -> np.ndarray | None:
        """Exact optimum near an approximate one u (n,) (e.g. Clarabel's), or None if not certified.

        The rows within ACTIVE_TOL of their bound at u are taken as the active set of
        :meth:`kkt_point`.
        """
        v = self._arrays(values)
        return self._kkt_point(v, u, *self._active_rows(v, u))

    # ------------------------------------------------------------------- solve
    def solve(self, shortcut: bool = True, anchor: np.ndarray | None = None, polish: bool = True,
              warm_u: np.ndarray | None = None, warm_active: tuple[np.ndarray, np.ndarray] | None = None,
              warm_first: bool = False, **values: np.ndarray) -> LevelSolution:
        """Fast path; keyword arrays as in the class docstring, ``anchor`` (n,) as in :meth:`least_squares`.

        Without inequality rows the level is the least-squares problem and is solved in
        closed form.  With ``shortcut`` three exact candidates are tried before Clarabel,
        each kept only where optimality is certified:

        * the unconstrained minimiser (w = 0): if it satisfies every inequality it *is*
          the optimum of this convex QP (``closed_form``);
        * for a level with inequalities only (no H, c = 0), ``warm_u`` (e.g. the last
          tick's point): feasible with w = 0 and d o u = 0, the objective is at its lower
          bound 0 (``warm_start``);
        * ``warm_active`` (the last tick's active set): :meth:`kkt_point` from the
          unconstrained minimiser (``warm_active_set``).

        With ``warm_first`` (last tick needed more than the closed form) the warm active
        set is tried first, from ``warm_u``.  Otherwise Clarabel solves the QP and
        (``polish``) its answer is polished.
        """
        v = self._arrays(values)
        constrained = bool(self.m_in or self.m_prev)
        if shortcut and constrained and warm_first and warm_active is not None:
            up = self._kkt_point(v, np.zeros(self.n) if warm_u is None else np.asarray(warm_u, float), *warm_active)
            if up is not None:
                return self._result(v, up, "Solved", "warm_active_set", warm_active)
            warm_active = None  # tried
        if shortcut or not constrained:
            u_ls = self._least_squares(v, anchor)
            if not constrained:
                if u_ls is None:
                    raise ValueError("level QP without constraints is unbounded (linear term c outside the row space)")
                return LevelSolution(u_ls, np.zeros(0), "Solved", "closed_form")
            if u_ls is not None and self._feasible(v, u_ls, 1e-12):
                return self._result(v, u_ls, "Solved", "closed_form")
            if (warm_u is not None and not self.m_eq and not np.any(v["c"]) and not np.any(v["d"] * warm_u)
                    and self._feasible(v, warm_u, 1e-12)):
                return self._result(v, np.array(warm_u, float), "Solved", "warm_start")
            if warm_active is not None:
                start = u_ls if u_ls is not None else np.zeros(self.n)
                up = self._kkt_point(v, start, *warm_active)
                if up is not None:
                    return self._result(v, up, "Solved", "warm_active_set", warm_active)
        dat = self._d0 + self._M @ self._theta(**values)
        i1, i2, i3 = self._split
        if self._solver is None:
            P = sp.csc_matrix((dat[:i1], self._P_pat[0], self._P_pat[1]), shape=self._P_pat[2])
            A = sp.csc_matrix((dat[i2:i3], self._A_pat[0], self._A_pat[1]), shape=self._A_pat[2])
            self._solver = clarabel.DefaultSolver(P, dat[i1:i2], A, dat[i3:], self.cones, self.settings)
        else:  # same sparsity: hand Clarabel the new nonzeros (no re-factorisation of the pattern)
            self._solver.update(P=dat[:i1], q=dat[i1:i2], A=dat[i2:i3], b=dat[i3:])
        sol = self._solver.solve()
        u = np.asarray(sol.x)[self._u_col : self._u_col + self.n].copy()
        if polish and np.all(np.isfinite(u)):
            active = self._active_rows(v, u)
            up = self._kkt_point(v, u, *active)
            if up is not None:  # KKT-certified: optimal whatever Clarabel's stopping criterion said
                return self._result(v, up, "Solved", "polished", active)
        return self._result(v, u, str(sol.status), "clarabel")

    def _result(self, v: dict[str, np.ndarray], u: np.ndarray, status: str, method: str,
                active: tuple[np.ndarray, np.ndarray] | None = None) -> LevelSolution:
        return LevelSolution(u, np.maximum(0.0, v["G"] @ u - v["h"]), status, method, active)

    def solve_cvxpy(self, **values: np.ndarray) -> LevelSolution:
        """Reference path through cvxpy's ``Problem.solve`` (slow; for tests and benchmarks)."""
        for name, par in self.params.items():
            v = values.get(name)
            par.value = np.zeros(par.shape) if v is None else np.asarray(v, float).reshape(par.shape)
        self.problem.solve(solver=cp.CLARABEL)
        w = self._w.value if self._w is not None else np.zeros(0)
        return LevelSolution(np.asarray(self._u.value), np.asarray(w), str(self.problem.status), "cvxpy")
