"""Linear model of coregionalisation (LMC) for m correlated outputs, thesis 6.1.1 (6.14)-(6.15).

Model. Q latent covariance functions k_q on the inputs x (d,), and Q coregionalisation
matrices B_q (m, m), symmetric PSD, give the multi-output covariance (thesis (6.14))

    cov(f_i(x), f_j(x')) = sum_q B_q[i, j] k_q(x, x'),    B_q = L_q L_q^T + diag(kappa_q),

with L_q (m, rank) real and kappa_q (m,) > 0, so every parameter value gives a PSD B_q. On the
outputs stacked output-major, f = [f_1(X); ...; f_m(X)] (mN,), the prior covariance is
``sum_q kron(B_q, k_q(X, X))`` (for Q = 1 the Kronecker form (6.15)). Observations
y_i(x) = f_i(x) + eps_i with eps_i ~ N(0, noise_i (+ an optional per-sample variance)).

Implementation. The LMC covariance is written as an ordinary :class:`Kernel` on *augmented*
inputs (x, i): the last column holds the output index i (a float equal to 0, 1, ..., m-1).
Exact inference is then the single-output machinery of :mod:`lfdkit.gp.exact` on the stacked
rows (safe Cholesky, log marginal likelihood (3.61), posterior (6.11)-(6.12)); missing outputs
(heterotopic data, NaN in Y) simply have no row; replicated inputs are exploited exactly by
:mod:`lfdkit.gp.replication` (a replicate is the same x *and* the same output). The cost is that
of a dense GP on the M <= mN observed rows, O(M^3).

Identifiability: the scale of B_q and a variance of k_q multiply; fix the latent kernels'
``variance`` (e.g. ``fixed: [variance]`` in the task file) so that B_q carries the output scale.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels.base import Kernel, as_tensor
from lfdkit.gp.linalg import tri_solve
from lfdkit.gp.params import DTYPE, Parameter


class RealParameter(Parameter):
    """An unconstrained real hyperparameter (value = raw, no transform), scalar or vector.

    Used for the entries of L_q, which may be of either sign. It behaves like a
    :class:`Parameter` for the optimiser (``raw``, ``get_raw``/``set_raw``, ``raw_bounds``,
    ``fixed``, ``log_prior``); its bounds default to (-inf, inf).
    """

    def __init__(
        self,
        value: float | Sequence[float] | np.ndarray,
        *,
        bounds: tuple[float, float] | None = None,
        fixed: bool = False,
        prior: Any = None,
    ):
        v = np.asarray(value, dtype=np.float64)
        if v.ndim > 1:
            raise ValueError("a RealParameter is a scalar or a vector")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"a real hyperparameter needs finite values, got {value!r}")
        lo, hi = bounds if bounds is not None else (-np.inf, np.inf)
        if not lo < hi:
            raise ValueError(f"bounds must satisfy lower < upper, got {bounds!r}")
        self.transform = "identity"
        self.bounds = (float(lo), float(hi))
        self.fixed = bool(fixed)
        self.prior = prior
        self.raw = torch.tensor(v, dtype=DTYPE, requires_grad=not self.fixed)

    @property
    def value(self) -> torch.Tensor:
        """The value (= raw) as a differentiable tensor."""
        return self.raw

    def set_value(self, value: float | Sequence[float] | np.ndarray) -> None:
        v = np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), tuple(self.raw.shape)))
        with torch.no_grad():
            self.raw.copy_(torch.as_tensor(v, dtype=DTYPE))

    def raw_bounds(self) -> list[tuple[float | None, float | None]]:
        lo, hi = self.bounds
        return [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)] * self.size

    def clone(self) -> "RealParameter":
        p = RealParameter.__new__(RealParameter)
        p.transform, p.bounds, p.fixed, p.prior = self.transform, self.bounds, self.fixed, self.prior
        p.raw = self.raw.detach().clone().requires_grad_(not self.fixed)
        return p

    def __repr__(self) -> str:
        flag = ", fixed" if self.fixed else ""
        return f"RealParameter({self.tolist()!r}{flag})"


def augment_outputs(X: np.ndarray, m: int) -> np.ndarray:
    """Stack X (n, d) once per output, output-major: (m n, d + 1), last column the output index."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None]
    n = X.shape[0]
    return np.concatenate([np.tile(X, (m, 1)), np.repeat(np.arange(m, dtype=np.float64), n)[:, None]], axis=1)


class LMCKernel(Kernel):
    """The LMC covariance (6.14) as a kernel on augmented inputs (x, i), last column i.

    Args:
        kernels: the Q latent kernels k_q on x (each may restrict its ``active_dims``).
        num_outputs: m.
        rank: number of columns of each L_q (0 <= rank; B_q = diag(kappa_q) when 0).
        L: Q initial (m, rank) matrices, or ``None`` for ones / sqrt(Q) times a fixed pattern
            (see :func:`default_L`); usually set from the data by the policy.
        kappa: Q initial (m,) positive vectors, or ``None`` for 0.1 / Q.
        kappa_bounds: bounds of every kappa entry.
        fixed: subset of {"L", "kappa"} never optimised (the latent kernels' own ``fixed`` apply
            to their parameters).
    """

    type_name = "lmc_kernel"  # internal: not a registered task-file kernel

    def __init__(
        self,
        kernels: Sequence[Kernel],
        num_outputs: int,
        rank: int = 1,
        L: Sequence[np.ndarray] | None = None,
        kappa: Sequence[np.ndarray] | None = None,
        kappa_bounds: tuple[float, float] = (1e-6, 1e5),
        fixed: Sequence[str] = (),
    ):
        super().__init__(active_dims=None)
        self.kernels: list[Kernel] = list(kernels)
        if not self.kernels:
            raise ValueError("the LMC needs at least one latent kernel")
        self.m = int(num_outputs)
        self.rank = int(rank)
        if self.m < 1 or self.rank < 0:
            raise ValueError(f"need num_outputs >= 1 and rank >= 0, got {num_outputs}, {rank}")
        Q = len(self.kernels)
        fixed = set(fixed)
        unknown = fixed - {"L", "kappa"}
        if unknown:
            raise ValueError(f"LMCKernel fixed takes 'L' and/or 'kappa', got {sorted(unknown)}")
        for q in range(Q):
            Lq = default_L(self.m, self.rank, Q) if L is None else np.asarray(L[q], dtype=np.float64)
            if Lq.shape != (self.m, self.rank):
                raise ValueError(f"L[{q}] must have shape ({self.m}, {self.rank}), got {Lq.shape}")
            kq = np.full(self.m, 0.1 / Q) if kappa is None else np.asarray(kappa[q], dtype=np.float64)
            if kq.shape != (self.m,):
                raise ValueError(f"kappa[{q}] must have shape ({self.m},), got {kq.shape}")
            self._add_parameter(f"L{q}", RealParameter(Lq.reshape(-1), fixed="L" in fixed))
            self._add_parameter(
                f"kappa{q}", Parameter(np.clip(kq, *kappa_bounds), bounds=kappa_bounds, fixed="kappa" in fixed)
            )

    @property
    def Q(self) -> int:
        return len(self.kernels)

    def children(self) -> list[Kernel]:
        return list(self.kernels)

    def L(self, q: int) -> torch.Tensor:
        """L_q as a differentiable (m, rank) tensor."""
        return self._params[f"L{q}"].value.reshape(self.m, self.rank)

    def B(self, q: int) -> torch.Tensor:
        """B_q = L_q L_q^T + diag(kappa_q), differentiable (m, m) (thesis (6.14))."""
        Lq = self.L(q)
        return Lq @ Lq.T + torch.diag(self._params[f"kappa{q}"].value)

    def B_numpy(self) -> np.ndarray:
        """All B_q as a (Q, m, m) numpy array."""
        with torch.no_grad():
            return np.stack([self.B(q).numpy() for q in range(self.Q)])

    def _split(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        idx = X[:, -1]
        i = idx.long()
        if bool((i.to(DTYPE) != idx).any()) or bool(((i < 0) | (i >= self.m)).any()):
            raise ValueError(f"the last input column must hold output indices 0..{self.m - 1}")
        return X[:, :-1], i

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        same = X2 is X1
        x1, i1 = self._split(X1)
        x2, i2 = (x1, i1) if same else self._split(X2)
        out = None
        for q, k in enumerate(self.kernels):
            Kq = k.K(x1, None if same else x2)
            Bq = self.B(q)
            term = Bq[i1][:, i2] * Kq
            out = term if out is None else out + term
        assert out is not None
        return out

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        x, i = self._split(X)
        out = None
        for q, k in enumerate(self.kernels):
            term = torch.diagonal(self.B(q))[i] * k.Kdiag(x)
            out = term if out is None else out + term
        assert out is not None
        return out

    def cross_output_diag(self, Xs: torch.Tensor) -> torch.Tensor:
        """Prior covariance between the outputs at each input: (n*, m, m) = sum_q B_q k_q(x, x)."""
        out = None
        for q, k in enumerate(self.kernels):
            term = k.Kdiag(Xs)[:, None, None] * self.B(q)[None]
            out = term if out is None else out + term
        assert out is not None
        return out

    def to_spec(self) -> dict[str, Any]:
        with torch.no_grad():
            coreg = [
                {"L": self.L(q).numpy().tolist(), "kappa": self._params[f"kappa{q}"].tolist()} for q in range(self.Q)
            ]
        return {"kernels": [k.to_spec() for k in self.kernels], "rank": self.rank, "coregionalization": coreg}


def default_L(m: int, rank: int, Q: int) -> np.ndarray:
    """A deterministic non-zero starting L (m, rank): L = 0 is a saddle point of the likelihood
    (its gradient vanishes there), so the optimiser must not start from it."""
    if rank == 0:
        return np.zeros((m, 0))
    base = np.ones((m, rank)) + 0.1 * np.arange(m * rank, dtype=np.float64).reshape(m, rank) / max(m * rank, 1)
    return base / np.sqrt(rank * Q)


def init_from_data(Y: np.ndarray, rank: int, Q: int, rng: np.random.Generator,
                   kappa_bounds: tuple[float, float] = (1e-6, 1e5)) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Starting L_q, kappa_q from the empirical covariance S of Y (N, m) (NaN = missing).

    Each L_q starts at the rank-``rank`` part of 0.9 S / Q (eigenvalues floored at 5% of the
    largest so that no column of L starts at the saddle 0) plus a small seeded perturbation that
    breaks the symmetry between equal latent kernels; kappa_q at the rest of diag(S) / Q (all of
    it for rank 0), at least 10% of it.
    """
    Y = np.asarray(Y, dtype=np.float64)
    m = Y.shape[1]
    rows = np.all(np.isfinite(Y), axis=1)
    if rows.sum() >= 2:
        S = np.cov(Y[rows], rowvar=False).reshape(m, m)
    else:
        S = np.diag(np.where(np.isfinite(np.nanvar(Y, axis=0)), np.nanvar(Y, axis=0), 1.0))
    S = 0.5 * (S + S.T)
    diag = np.clip(np.diag(S), 1e-6, None)
    Ls, kappas = [], []
    lam, V = np.linalg.eigh(S)
    lam, V = lam[::-1], V[:, ::-1]
    r = min(rank, m)
    lam_r = np.maximum(lam[:r], 0.05 * max(lam[0], 1e-6)) if r else lam[:0]
    for _ in range(Q):
        L = np.zeros((m, rank))
        L[:, :r] = V[:, :r] * np.sqrt(0.9 * lam_r / Q)
        if rank > r:
            L[:, r:] = 0.1 * np.sqrt(diag.mean() / Q)
        L = L + 0.01 * np.sqrt(diag.mean()) * rng.standard_normal(L.shape)
        Ls.append(L)
        # kappa: the part of the variance the rank-r part leaves (all of it for rank 0), >= 10%
        rest = diag / Q - (L * L).sum(1)
        kappas.append(np.clip(np.maximum(rest, 0.1 * diag / Q), kappa_bounds[0], kappa_bounds[1]))
    return Ls, kappas


class LMCGP(ExactGP):
    """Exact LMC GP on stacked outputs; an :class:`ExactGP` whose inputs are (x, output index).

    Args:
        kernel: the :class:`LMCKernel`.
        noise: per-output noise variances, shape (m,) (a float is repeated), or a
            :class:`Parameter` of shape (m,).
        replication: ``"auto"`` or ``"off"`` (see :class:`ExactGP`).
    """

    def __init__(self, kernel: LMCKernel, noise: float | Sequence[float] | Parameter = 0.01, replication: str = "auto"):
        m = kernel.m
        if not isinstance(noise, Parameter):
            noise = Parameter(np.broadcast_to(np.asarray(noise, dtype=np.float64), (m,)).copy())
        if noise.shape != (m,):
            raise ValueError(f"LMC noise must have one variance per output ({m}), got shape {noise.shape}")
        super().__init__(kernel, noise, replication=replication)
        self.lmc: LMCKernel = kernel
        self.out_index: torch.Tensor | None = None

    def set_outputs(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None = None) -> None:
        """Training data X (N, d) and Y (N, m), NaN marking a missing output value; optional
        per-sample noise variances (N, m) added to the per-output noise."""
        X = np.asarray(X, dtype=np.float64)
        X = X[:, None] if X.ndim == 1 else X
        Y = np.asarray(Y, dtype=np.float64)
        Y = Y[:, None] if Y.ndim == 1 else Y
        if Y.shape != (X.shape[0], self.lmc.m):
            raise ValueError(f"Y must have shape ({X.shape[0]}, {self.lmc.m}), got {Y.shape}")
        Xa = augment_outputs(X, self.lmc.m)
        ya = Y.T.reshape(-1)
        keep = np.isfinite(ya)
        if not keep.any():
            raise ValueError("Y has no finite value")
        nv = None
        if noise_var is not None:
            nv = np.broadcast_to(np.asarray(noise_var, dtype=np.float64), Y.shape).T.reshape(-1)[keep]
        self.out_index = torch.as_tensor(Xa[keep, -1].astype(np.int64))
        if nv is None:
            # ExactGP adds noise_var to its noise; ours is the per-output vector of noise_vector()
            super().set_data(Xa[keep], ya[keep])
        else:
            super().set_data(Xa[keep], ya[keep], noise_var=nv)

    def noise_vector(self) -> torch.Tensor:
        """Per-row noise variances: noise[output of row] (+ per-sample noise_var), differentiable."""
        assert self.out_index is not None and self.noise is not None
        r = self.noise.value[self.out_index]
        if self.noise_var is not None:
            r = r + self.noise_var
        return r

    def predict_outputs(
        self, Xs: np.ndarray, full_cov: bool = False, output_cov: bool = False
    ) -> dict[str, np.ndarray]:
        """Latent posterior of all m outputs at Xs (n*, d), thesis (6.11)-(6.12).

        Returns a dict with ``mean`` (n*, m), ``var`` (n*, m); with ``output_cov`` also
        ``output_cov`` (n*, m, m), the covariance between the outputs at each input; with
        ``full_cov`` also ``joint_cov`` (m n*, m n*), output-major, the full covariance.
        """
        post = self._post or self.fit_posterior()
        m = self.lmc.m
        with torch.no_grad():
            Xs_t = as_tensor(Xs)
            ns = Xs_t.shape[0]
            Xa = torch.as_tensor(augment_outputs(Xs_t.numpy(), m), dtype=DTYPE)
            Ks = self.lmc.K(post.Xu, Xa)  # (n, m n*)
            mean = (Ks.T @ post.alpha).reshape(m, ns).T
            V = tri_solve(post.L, Ks)  # (n, m n*)
            var = (self.lmc.Kdiag(Xa) - (V * V).sum(0)).clamp_min(0.0).reshape(m, ns).T
            out: dict[str, np.ndarray] = {"mean": mean.numpy().copy(), "var": var.numpy().copy()}
            if output_cov:
                Vr = V.reshape(V.shape[0], m, ns)  # (n, m, n*)
                C = self.lmc.cross_output_diag(Xs_t) - torch.einsum("kin,kjn->nij", Vr, Vr)
                idx = torch.arange(m)
                C[:, idx, idx] = var
                out["output_cov"] = C.numpy().copy()
            if full_cov:
                out["joint_cov"] = (self.lmc.K(Xa) - V.T @ V).numpy().copy()
            return out


def dense_lmc_covariance(kernels: Sequence[Kernel], B: np.ndarray, X1: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
    """sum_q kron(B_q, k_q(X1, X2)): the (m n1, m n2) output-major prior covariance (6.14)/(6.15),
    from B (Q, m, m). A dense reference (numpy), used by tests and for plots."""
    B = np.asarray(B, dtype=np.float64)
    return sum(np.kron(B[q], k(X1, X2)) for q, k in enumerate(kernels))  # type: ignore[return-value]


__all__ = [
    "LMCGP", "LMCKernel", "RealParameter", "augment_outputs", "default_L", "dense_lmc_covariance", "init_from_data",
]
