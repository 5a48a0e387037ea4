"""Sparse GP regression with inducing points for one output: Titsias' collapsed variational bound
(SGPR; Titsias 2009, "Variational learning of inducing variables in sparse Gaussian processes").

Model as :mod:`lfdkit.gp.exact`: y_i = f(x_i) + eps_i, eps_i ~ N(0, r_i), r_i = noise + noise_var_i,
f ~ GP(0, k) with any lfdkit :class:`~lfdkit.gp.kernels.base.Kernel`. The M inducing inputs Z (M, d)
summarise f through u = f(Z); with Qff = Kfu Kuu^-1 Kuf and R = diag(r) the bound is

    F = log N(y | 0, Qff + R) - 1/2 tr(R^-1 (Kff - Qff))  <=  log p(y | X)   (thesis 3.61)

(Titsias 2009, eq. 9, here with a diagonal R). F equals the exact log marginal likelihood when Z
holds every distinct training input, and the predictive (:class:`SparsePosterior`) is then the
exact one, thesis (6.98)-(6.99).

Everything is computed from N-sums over chunks of training rows, so no N x N (nor an N x M of all
rows at once) matrix is formed: with k_i = k(Z, x_i) (M,),

    Psi = sum_i k_i k_i^T / r_i (M, M),  b = sum_i k_i y_i / r_i (M,),
    t = sum_i k(x_i, x_i) / r_i,  yy = sum_i y_i^2 / r_i,  lr = sum_i log r_i,

and with Kuu + jitter = Lu Lu^T, P = Lu^-1 Psi Lu^-T, I + P = LB LB^T, c = LB^-1 Lu^-1 b:

    F = -1/2 (N log 2 pi + lr + 2 sum log diag LB + yy - c^T c + t - tr P).

The sums are accumulated in the whitened space (P = sum over chunks of A_c R_c^-1 A_c^T with
A_c = Lu^-1 Kuf_c), so that I + P is positive definite by construction however ill-conditioned
Kuu is. The gradient (with respect to the hyperparameters, the noise and Z) is formed in two
passes (:func:`bound_and_gradient`): the sums without a graph, the gradient of F with respect to
them, then once more per chunk with a graph, contracted with that gradient; the memory is that of
one chunk. Cost per evaluation about 5 N M^2 flops plus two kernel evaluations of N x M entries.

The jitter ``jitter * mean(diag Kuu)`` added to Kuu is the variance of an independent perturbation
of the inducing values, so F stays a lower bound of the exact log marginal likelihood.
Everything is float64; every factorisation goes through :func:`lfdkit.gp.linalg.safe_cholesky`.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.optimize
import torch

from lfdkit.errors import NumericalError
from lfdkit.gp.exact import LatentPrediction
from lfdkit.gp.kernels.base import Kernel, as_tensor, set_unconstrained
from lfdkit.gp.linalg import JitterWarning, safe_cholesky, tri_solve
from lfdkit.gp.optimize import OptimResult
from lfdkit.gp.params import DTYPE, Parameter

LOG_2PI = math.log(2.0 * math.pi)
#: relative jitter added to Kuu (times its mean diagonal), as GPflow / GPyTorch do for SGPR
DEFAULT_JITTER = 1e-8
#: rows x inducing points of one chunk (kernel entries held at once with their autograd buffers)
CHUNK_ENTRIES = 250_000
#: the greedy-variance selection looks at most at this many (seeded, random) training rows
MAX_CANDIDATES = 20_000
_PENALTY = 1e25


def chunk_rows(m: int, entries: int = CHUNK_ENTRIES) -> int:
    """Rows per chunk for ``m`` inducing points (at least 64)."""
    return max(64, int(entries) // max(1, int(m)))


# --------------------------------------------------------------------------- inducing points
def frozen_columns(kernel: Kernel, d: int) -> np.ndarray:
    """(d,) bool: input columns seen by an integer or categorical kernel anywhere in ``kernel``
    (inducing inputs must keep valid codes there, so they are not optimised in those columns)."""
    frozen = np.zeros(int(d), dtype=bool)

    def walk(k: Kernel, cols: list[int]) -> None:
        seen = cols if k.active_dims is None else [cols[i] for i in k.active_dims if i < len(cols)]
        children = k.children()
        for child in children:
            walk(child, seen)
        if not children and k.input_type in ("integer", "categorical"):
            frozen[seen] = True

    walk(kernel, list(range(int(d))))
    return frozen


def greedy_variance(
    kernel: Kernel,
    X: np.ndarray,
    m: int,
    rng: np.random.Generator,
    max_candidates: int = MAX_CANDIDATES,
    tol: float = 1e-10,
) -> np.ndarray:
    """Indices (<= m,) into X of inducing inputs chosen by greedy variance (Burt et al. 2020,
    a pivoted Cholesky of K(X, X)): each step takes the row whose variance given those already
    chosen is largest. Only the (M, n) rows of the partial factor are held, never K(X, X).

    Args:
        kernel: covariance function (current hyperparameters).
        X: (N, d) training inputs.
        m: number of inducing inputs wanted.
        rng: draws the candidate subset when N > ``max_candidates``.
        tol: stop early when the largest remaining variance is below ``tol * mean(diag K)``
            (every candidate explained, e.g. fewer distinct inputs than m).

    Returns:
        sorted distinct row indices of X, at most m of them.
    """
    N = X.shape[0]
    cand = np.arange(N) if N <= max_candidates else np.sort(rng.choice(N, size=int(max_candidates), replace=False))
    with torch.no_grad():
        Xc = as_tensor(X[cand])
        dvar = kernel.Kdiag(Xc).clone()
        scale = float(dvar.mean()) or 1.0
        m = min(int(m), Xc.shape[0])
        C = torch.zeros((m, Xc.shape[0]), dtype=DTYPE)
        chosen: list[int] = []
        for k in range(m):
            i = int(torch.argmax(dvar))
            if float(dvar[i]) <= tol * scale:
                break
            col = kernel.K(Xc[i:i + 1], Xc)[0]
            c = (col - C[:k, i] @ C[:k]) / math.sqrt(float(dvar[i]))
            C[k] = c
            dvar -= c * c
            dvar[i] = 0.0
            dvar.clamp_(min=0.0)
            chosen.append(i)
    return np.sort(cand[np.asarray(chosen, dtype=int)])


# --------------------------------------------------------------------------- the bound
@dataclass
class Statistics:
    """The N-sums of the bound in the whitened space of Lu (see the module docstring), float64
    tensors; with A = Lu^-1 Kuf (M, N):

    Attributes:
        P: (M, M) A R^-1 A^T = Lu^-1 Psi Lu^-T (positive semi-definite by construction).
        b: (M,) A R^-1 y = Lu^-1 sum_i k_i y_i / r_i.
        trace: () sum_i k(x_i, x_i) / r_i.
        yy: () sum_i y_i^2 / r_i.
        logdet_r: () sum_i log r_i.
        n: number of rows summed.
    """

    P: torch.Tensor
    b: torch.Tensor
    trace: torch.Tensor
    yy: torch.Tensor
    logdet_r: torch.Tensor
    n: int

    def tensors(self) -> list[torch.Tensor]:
        return [self.P, self.b, self.trace, self.yy, self.logdet_r]

    def __add__(self, other: "Statistics") -> "Statistics":
        a, o = self.tensors(), other.tensors()
        return Statistics(*[x + y for x, y in zip(a, o)], n=self.n + other.n)


NoiseFn = Callable[[slice], torch.Tensor]


def chunk_statistics(kernel: Kernel, Z: torch.Tensor, Lu: torch.Tensor, X: torch.Tensor, y: torch.Tensor,
                     r: torch.Tensor) -> Statistics:
    """:class:`Statistics` of the rows X (n, d), y (n,), noise variances r (n,) > 0, with Lu the
    Cholesky factor of Kuu + jitter; differentiable."""
    A = tri_solve(Lu, kernel.K(Z, X))  # (M, n)
    W = A / r
    return Statistics(P=W @ A.T, b=W @ y, trace=(kernel.Kdiag(X) / r).sum(), yy=(y * y / r).sum(),
                      logdet_r=torch.log(r).sum(), n=int(X.shape[0]))


def kuu(kernel: Kernel, Z: torch.Tensor, jitter: float) -> torch.Tensor:
    """K(Z, Z) + jitter * mean(diag) I, (M, M), differentiable."""
    K = kernel.K(Z)
    K = 0.5 * (K + K.T)
    scale = torch.diagonal(K).mean().detach().clamp_min(1e-300)
    return K + (jitter * scale) * torch.eye(K.shape[0], dtype=DTYPE)


def kuu_factor(kernel: Kernel, Z: torch.Tensor, jitter: float) -> torch.Tensor:
    """Lu, the lower Cholesky factor of :func:`kuu` (differentiable)."""
    return safe_cholesky(kuu(kernel, Z, jitter), what="K(Z, Z) of the inducing inputs")


def _inner(s: Statistics) -> tuple[torch.Tensor, torch.Tensor]:
    """LB (Cholesky factor of I + P) and c = LB^-1 b."""
    P = 0.5 * (s.P + s.P.T)
    LB = safe_cholesky(P + torch.eye(P.shape[0], dtype=DTYPE), what="I + Lu^-1 Psi Lu^-T")
    return LB, tri_solve(LB, s.b)


def bound_from_statistics(s: Statistics) -> torch.Tensor:
    """The collapsed bound F (scalar, differentiable in the statistics)."""
    LB, c = _inner(s)
    logdet_b = 2.0 * torch.log(torch.diagonal(LB)).sum()
    return -0.5 * (s.n * LOG_2PI + s.logdet_r + logdet_b + s.yy - c @ c + s.trace - torch.diagonal(s.P).sum())


def _check_noise(r: torch.Tensor) -> None:
    if not bool((r > 0).all()):
        raise NumericalError("the sparse GP needs every noise variance > 0 (an exactly observed value "
                             "cannot be summarised by inducing points); give a positive noise")


def statistics(kernel: Kernel, Z: torch.Tensor, Lu: torch.Tensor, X: torch.Tensor, y: torch.Tensor,
               noise: NoiseFn, chunk: int) -> Statistics:
    """:class:`Statistics` of all N rows, summed over chunks of ``chunk`` rows, without a graph."""
    total: Statistics | None = None
    with torch.no_grad():
        for start in range(0, X.shape[0], chunk):
            sl = slice(start, start + chunk)
            r = noise(sl)
            _check_noise(r)
            part = chunk_statistics(kernel, Z, Lu, X[sl], y[sl], r)
            total = part if total is None else total + part
    assert total is not None
    return total


def collapsed_bound(kernel: Kernel, Z: torch.Tensor, X: torch.Tensor | np.ndarray, y: torch.Tensor | np.ndarray,
                    noise: torch.Tensor, jitter: float = DEFAULT_JITTER) -> torch.Tensor:
    """F for X (N, d), y (N,), per-sample noise variances ``noise`` (N,) > 0, inducing inputs Z
    (M, d), in one differentiable graph (O(N M) memory: for tests and small problems; the fit uses
    :func:`bound_and_gradient`)."""
    X = as_tensor(X)
    y = torch.as_tensor(y, dtype=DTYPE).reshape(-1)
    _check_noise(noise)
    return bound_from_statistics(chunk_statistics(kernel, Z, kuu_factor(kernel, Z, jitter), X, y, noise))


def bound_and_gradient(
    kernel: Kernel,
    Z: torch.Tensor,
    X: torch.Tensor,
    y: torch.Tensor,
    noise: NoiseFn,
    leaves: Sequence[torch.Tensor],
    jitter: float = DEFAULT_JITTER,
    chunk: int | None = None,
) -> tuple[float, list[torch.Tensor]]:
    """F and its gradient with respect to ``leaves`` (raw hyperparameter tensors and/or Z) in
    O(chunk * M) memory, two passes over the rows.

    Pass 1 (no graph) sums the :class:`Statistics`; autograd gives G = dF/d(statistics). F depends
    on Kuu only through P = Lu^-1 Psi Lu^-T and b = Lu^-1 b_raw, so its gradient is the sum of

    - per chunk, with a graph through k(Z, x_i) and r_i (Lu held fixed):
      <Lu^-T G_P Lu^-1, Psi_c> + <Lu^-T g_b, b_raw_c> + the scalar terms;
    - through Lu: dF/dLu = -2 Lu^-T G_P P - Lu^-T g_b b^T (lower triangle), backpropagated
      through the Cholesky factorisation of Kuu.

    Args:
        Z: (M, d) inducing inputs (a leaf with ``requires_grad`` when its gradient is wanted).
        X, y: (N, d), (N,) training data.
        noise: rows -> their noise variances (n,), differentiable in the noise parameter.
        leaves: tensors to differentiate with respect to.
        chunk: rows per chunk (default :func:`chunk_rows`).

    Returns:
        (F, [dF/dleaf, zeros where F does not depend on the leaf]).
    """
    chunk = chunk or chunk_rows(Z.shape[0])
    leaves = list(leaves)
    with torch.no_grad():
        Lu = kuu_factor(kernel, Z, jitter)
    total = statistics(kernel, Z, Lu, X, y, noise, chunk)
    stat_leaves = [t.detach().requires_grad_(True) for t in total.tensors()]
    F = bound_from_statistics(Statistics(*stat_leaves, n=total.n))
    gP, gb, g_trace, g_yy, g_logdet = torch.autograd.grad(F, stat_leaves, allow_unused=True)
    gP = 0.5 * (gP + gP.T)
    grads = [torch.zeros_like(t) for t in leaves]

    def add(more: Sequence[torch.Tensor | None]) -> None:
        for i, d in enumerate(more):
            if d is not None:
                grads[i] = grads[i] + d

    with torch.no_grad():
        T = torch.linalg.solve_triangular(Lu.T, gP, upper=True)  # Lu^-T G_P
        G_psi = torch.linalg.solve_triangular(Lu.T, T.T.contiguous(), upper=True)  # Lu^-T G_P Lu^-1
        g_raw = torch.linalg.solve_triangular(Lu.T, gb[:, None], upper=True)[:, 0]  # Lu^-T g_b
        H = torch.tril(-2.0 * torch.linalg.solve_triangular(Lu.T, gP @ total.P, upper=True)
                       - torch.linalg.solve_triangular(Lu.T, gb[:, None], upper=True) @ total.b[None, :])
    Lu_g = kuu_factor(kernel, Z, jitter)
    if Lu_g.requires_grad:
        add(torch.autograd.grad(Lu_g, leaves, grad_outputs=H, allow_unused=True))
    for start in range(0, X.shape[0], chunk):
        sl = slice(start, start + chunk)
        Xc, yc, r = X[sl], y[sl], noise(sl)
        Kuf = kernel.K(Z, Xc)
        W = Kuf / r
        surrogate = (((G_psi @ Kuf) * W).sum() + g_raw @ (W @ yc) + g_trace * (kernel.Kdiag(Xc) / r).sum()
                     + g_yy * (yc * yc / r).sum() + g_logdet * torch.log(r).sum())
        if surrogate.requires_grad:
            add(torch.autograd.grad(surrogate, leaves, allow_unused=True))
    return float(F.detach()), grads


# --------------------------------------------------------------------------- prediction
@dataclass
class SparsePosterior:
    """The approximate posterior q(f) of the collapsed bound (Titsias 2009, eq. 10).

    Attributes:
        kernel: covariance function.
        Z: (M, d) inducing inputs.
        Lu: (M, M) Cholesky factor of Kuu + jitter.
        LB: (M, M) Cholesky factor of I + Lu^-1 Psi Lu^-T.
        w: (M,) Lu^-T LB^-T c, so that the mean at x* is k(x*, Z) w.
    """

    kernel: Kernel
    Z: torch.Tensor
    Lu: torch.Tensor
    LB: torch.Tensor
    w: torch.Tensor

    def predict(self, Xs: np.ndarray | torch.Tensor, full_cov: bool = False, chunk: int | None = None) -> LatentPrediction:
        """Latent mean and (co)variance of f at Xs (n*, d) under q (thesis (6.98)-(6.99) when Z = X):
        mean k*u w, var k** - |Lu^-1 ku*|^2 + |LB^-1 Lu^-1 ku*|^2, clipped at 0; in chunks of rows."""
        with torch.no_grad():
            Xs_t = as_tensor(Xs)
            if full_cov:
                Kus = self.kernel.K(self.Z, Xs_t)
                V1 = tri_solve(self.Lu, Kus)
                V2 = tri_solve(self.LB, V1)
                cov = self.kernel.K(Xs_t) - V1.T @ V1 + V2.T @ V2
                var = torch.diagonal(cov).clamp_min(0.0)
                return LatentPrediction((Kus.T @ self.w).numpy(), var.numpy().copy(), cov.numpy())
            chunk = chunk or chunk_rows(self.Z.shape[0])
            mean = torch.empty(Xs_t.shape[0], dtype=DTYPE)
            var = torch.empty(Xs_t.shape[0], dtype=DTYPE)
            for start in range(0, Xs_t.shape[0], chunk):
                sl = slice(start, start + chunk)
                Kus = self.kernel.K(self.Z, Xs_t[sl])
                V1 = tri_solve(self.Lu, Kus)
                V2 = tri_solve(self.LB, V1)
                mean[sl] = Kus.T @ self.w
                var[sl] = (self.kernel.Kdiag(Xs_t[sl]) - (V1 * V1).sum(0) + (V2 * V2).sum(0)).clamp_min(0.0)
            return LatentPrediction(mean.numpy(), var.numpy())


def sparse_posterior(kernel: Kernel, Z: torch.Tensor, X: torch.Tensor, y: torch.Tensor, noise: NoiseFn,
                     jitter: float = DEFAULT_JITTER, chunk: int | None = None) -> SparsePosterior:
    """Factorise q(f) (no gradients); arguments as :func:`bound_and_gradient`."""
    with torch.no_grad():
        Lu = kuu_factor(kernel, Z, jitter)
        LB, c = _inner(statistics(kernel, Z, Lu, X, y, noise, chunk or chunk_rows(Z.shape[0])))
        w = _back(Lu, _back(LB, c))  # Lu^-T LB^-T c
        return SparsePosterior(kernel=kernel, Z=Z.detach().clone(), Lu=Lu, LB=LB, w=w)


def _back(L: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Solve L^T x = v for lower-triangular L."""
    return torch.linalg.solve_triangular(L.T, v[:, None], upper=True)[:, 0]


# --------------------------------------------------------------------------- the model
class SparseGP:
    """Sparse GP for one output: kernel + homoscedastic noise (+ optional per-sample noise),
    inducing inputs Z, fitted by maximising the collapsed bound (+ the log priors).

    Args:
        kernel: covariance function (its free parameters are optimised); not index dependent.
        noise: homoscedastic noise variance (float or :class:`Parameter`, > 0).
        Z: (M, d) initial inducing inputs.
        learn_inducing: optimise Z too (except in the columns of ``frozen`` (d,)).
        jitter: relative jitter of Kuu (:data:`DEFAULT_JITTER`).
        chunk: rows per chunk (default :func:`chunk_rows`).
    """

    def __init__(self, kernel: Kernel, noise: float | Parameter, Z: np.ndarray, learn_inducing: bool = True,
                 frozen: np.ndarray | None = None, jitter: float = DEFAULT_JITTER, chunk: int | None = None):
        if kernel.depends_on_index:
            raise ValueError("the sparse GP cannot use a kernel with a White term (it depends on the sample "
                             "index, which inducing points do not see): use the policy's noise instead")
        self.kernel = kernel
        self.noise = noise if isinstance(noise, Parameter) else Parameter(noise)
        self.Z = as_tensor(np.asarray(Z, dtype=np.float64)).clone()
        d = self.Z.shape[1]
        self.frozen = np.zeros(d, dtype=bool) if frozen is None else np.asarray(frozen, dtype=bool)
        self.learn_inducing = bool(learn_inducing) and not bool(self.frozen.all())
        self.jitter = float(jitter)
        self.chunk = chunk or chunk_rows(self.Z.shape[0])
        self.X: torch.Tensor | None = None
        self.y: torch.Tensor | None = None
        self.noise_var: torch.Tensor | None = None
        self._post: SparsePosterior | None = None

    def set_data(self, X: np.ndarray, y: np.ndarray, noise_var: np.ndarray | None = None) -> None:
        """Training data X (N, d), y (N,), optional per-sample noise variances (N,) >= 0."""
        self.X = as_tensor(np.asarray(X, dtype=np.float64))
        self.y = torch.as_tensor(np.asarray(y, dtype=np.float64)).reshape(-1)
        if self.y.shape[0] != self.X.shape[0]:
            raise ValueError(f"X has {self.X.shape[0]} rows but y has {self.y.shape[0]}")
        if self.X.shape[1] != self.Z.shape[1]:
            raise ValueError(f"X has {self.X.shape[1]} columns but the inducing inputs have {self.Z.shape[1]}")
        self.noise_var = None if noise_var is None else torch.as_tensor(np.asarray(noise_var, dtype=np.float64)).reshape(-1)
        self._post = None

    def parameters(self) -> list[Parameter]:
        """Free parameters: kernel's, then the noise (if free)."""
        return self.kernel.parameters() + ([] if self.noise.fixed else [self.noise])

    def _noise_fn(self) -> NoiseFn:
        def rows(sl: slice) -> torch.Tensor:
            assert self.X is not None
            n = self.X[sl].shape[0]
            r = self.noise.value.expand(n)
            return r if self.noise_var is None else r + self.noise_var[sl]
        return rows

    def log_prior(self) -> torch.Tensor:
        out = self.kernel.log_prior()
        return out if self.noise.fixed else out + self.noise.log_prior()

    def bound(self) -> float:
        """The collapsed bound F at the current values (no gradient)."""
        assert self.X is not None and self.y is not None
        with torch.no_grad():
            Lu = kuu_factor(self.kernel, self.Z, self.jitter)
            return float(bound_from_statistics(statistics(self.kernel, self.Z, Lu, self.X, self.y, self._noise_fn(),
                                                          self.chunk)))

    def _z_mask(self) -> torch.Tensor:
        return torch.as_tensor(~self.frozen).expand(self.Z.shape[0], -1)

    def value_and_grad(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """Objective F + log prior at the unconstrained vector ``theta`` (raw parameters, then the
        free entries of Z) and its gradient."""
        assert self.X is not None and self.y is not None
        params = self.parameters()
        n_raw = sum(p.size for p in params)
        set_unconstrained(params, theta[:n_raw])
        if self.learn_inducing:
            Z = self.Z.detach().clone()
            Z[self._z_mask()] = torch.as_tensor(theta[n_raw:], dtype=DTYPE)
            self.Z = Z.requires_grad_(True)
        raws = [p.raw for p in params]
        leaves = raws + ([self.Z] if self.learn_inducing else [])
        value, grads = bound_and_gradient(self.kernel, self.Z, self.X, self.y, self._noise_fn(), leaves,
                                          self.jitter, self.chunk)
        lp = self.log_prior()
        if lp.requires_grad:
            gp = torch.autograd.grad(lp, raws, allow_unused=True)
            grads[:len(raws)] = [g if d is None else g + d for g, d in zip(grads[:len(raws)], gp)]
        value += float(lp.detach())
        flat = [g.reshape(-1) for g in grads[:len(raws)]]
        if self.learn_inducing:
            flat.append(grads[-1][self._z_mask()])
            self.Z = self.Z.detach()
        return value, torch.cat(flat).detach().numpy() if flat else np.zeros(0)

    def theta(self) -> np.ndarray:
        """The current unconstrained vector (raw parameters, free entries of Z)."""
        parts = [p.get_raw() for p in self.parameters()]
        if self.learn_inducing:
            parts.append(self.Z.detach()[self._z_mask()].numpy().copy())
        return np.concatenate(parts) if parts else np.zeros(0)

    def set_theta(self, theta: np.ndarray) -> None:
        params = self.parameters()
        n_raw = sum(p.size for p in params)
        set_unconstrained(params, theta[:n_raw])
        if self.learn_inducing:
            Z = self.Z.detach().clone()
            Z[self._z_mask()] = torch.as_tensor(theta[n_raw:], dtype=DTYPE)
            self.Z = Z
        self._post = None

    def optimize(self, maxiter: int = 100, callback: Callable[[int, float], None] | None = None) -> OptimResult:
        """Maximise F + log prior with L-BFGS-B over the raw hyperparameters and Z, from the
        current values (one start). ``callback(iteration, objective)`` after each iteration."""
        theta0 = self.theta()
        bounds = [b for p in self.parameters() for b in p.raw_bounds()]
        bounds += [(None, None)] * (theta0.size - len(bounds))
        counters = {"nfev": 0, "failed": 0, "nit": 0}
        last = {"value": -np.inf}

        def fun(theta: np.ndarray) -> tuple[float, np.ndarray]:
            counters["nfev"] += 1
            try:
                v, g = self.value_and_grad(theta)
            except NumericalError:
                counters["failed"] += 1
                self.Z = self.Z.detach()
                return _PENALTY, np.zeros_like(theta)
            if not np.isfinite(v) or not np.all(np.isfinite(g)):
                counters["failed"] += 1
                return _PENALTY, np.zeros_like(theta)
            last["value"] = v
            return -v, -g

        def step(_: np.ndarray) -> None:
            counters["nit"] += 1
            if callback is not None:
                callback(counters["nit"], last["value"])

        if theta0.size == 0:
            v = self.bound() + float(self.log_prior())
            return OptimResult(True, 0, 1, v, "no free parameters", 0, [v])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", JitterWarning)
            res = scipy.optimize.minimize(fun, theta0, jac=True, method="L-BFGS-B", bounds=bounds,
                                          callback=step, options={"maxiter": int(maxiter)})
        if res.fun >= _PENALTY:
            self.set_theta(theta0)
            raise NumericalError("sparse GP optimisation failed: K(Z, Z) or I + Lu^-1 Psi Lu^-T was not positive "
                                 "definite at every point tried; increase the noise or change the starting values")
        self.set_theta(res.x)
        return OptimResult(success=bool(res.success), nit=int(res.nit), nfev=counters["nfev"], lml=float(-res.fun),
                           message=str(res.message), starts=1, lml_starts=[float(-res.fun)],
                           n_failed=counters["failed"])

    def fit_posterior(self) -> SparsePosterior:
        assert self.X is not None and self.y is not None
        self._post = sparse_posterior(self.kernel, self.Z.detach(), self.X, self.y, self._noise_fn(),
                                      self.jitter, self.chunk)
        return self._post

    def predict(self, Xs: np.ndarray, full_cov: bool = False) -> LatentPrediction:
        """Latent prediction of f at Xs (n*, d); add the noise yourself for y."""
        post = self._post or self.fit_posterior()
        return post.predict(Xs, full_cov=full_cov)


def timed(callback: Callable[[int, float, float], None]) -> Callable[[int, float], None]:
    """A :meth:`SparseGP.optimize` callback that also passes the seconds since it was made."""
    t0 = time.perf_counter()
    return lambda it, value: callback(it, value, time.perf_counter() - t0)
