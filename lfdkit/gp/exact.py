"""Exact GP regression for one output, with optional replication (thesis 3.2, 3.4, 6.5).

Model: y_i = f(x_i) + eps_i, f ~ GP(0, k), eps_i ~ N(0, r_i) independent, where the noise
variance of sample i is r_i = noise + noise_var_i: a homoscedastic variance ``noise`` (a
:class:`Parameter`, learnable, or ``None``) plus an optional fixed per-sample vector
``noise_var`` (N,) given by a heteroscedastic noise model (thesis 6.2.1). All variances are in
the units of y squared.

- :func:`log_marginal_likelihood`: thesis (3.61) / (6.103); on the unique inputs (6.112)
  when ``replicates`` is given. Differentiable by autograd (gradient (3.62)).
- :func:`posterior`: the Cholesky factor and weights alpha = (K + R)^-1 y on the
  (unique) training inputs; :meth:`Posterior.predict` gives the latent mean, variance and
  covariance (6.98)-(6.99) / (6.110)-(6.111).
- :class:`ExactGP`: a small stateful wrapper holding kernel, noise and data.

Everything is float64; matrices are factorised once by :func:`lfdkit.gp.linalg.safe_cholesky`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from lfdkit.errors import NotPositiveDefiniteError
from lfdkit.gp.fastlml import LMLCache, raw_derivative
from lfdkit.gp.fastlml import value_and_grad as fast_value_and_grad
from lfdkit.gp.kernels.base import Kernel, as_tensor, pd_hints
from lfdkit.gp.linalg import cho_solve, logdet_from_cholesky, safe_cholesky, tri_solve
from lfdkit.gp.params import DTYPE, Parameter
from lfdkit.gp.memory import check_dense_size
from lfdkit.gp.replication import (
    Reduced,
    Replicates,
    find_replicates,
    identity_reduced,
    reduce,
    split_zero_noise,
)

LOG_2PI = math.log(2.0 * math.pi)


def _factor(K: torch.Tensor, what: str, kernel: Kernel) -> torch.Tensor:
    """:func:`safe_cholesky` of ``K``; a failure names what the kernel says about its PD range."""
    try:
        return safe_cholesky(K, what=what)
    except NotPositiveDefiniteError as exc:
        hints = pd_hints(kernel)
        if not hints:
            raise
        raise NotPositiveDefiniteError(f"{exc} The kernel says: {' '.join(hints)}") from None


def _reduce(
    X: torch.Tensor, y: torch.Tensor, noise: torch.Tensor, replicates: Replicates | None
) -> tuple[torch.Tensor, Reduced]:
    if replicates is not None:
        replicates = split_zero_noise(replicates, noise)  # a replicated zero noise: exactly as the full path
    if replicates is None:
        return X, identity_reduced(y, noise)
    return torch.as_tensor(replicates.unique, dtype=DTYPE), reduce(y, noise, replicates)


def log_marginal_likelihood(
    kernel: Kernel,
    X: torch.Tensor | np.ndarray,
    y: torch.Tensor | np.ndarray,
    noise: torch.Tensor,
    replicates: Replicates | None = None,
    what: str = "K + noise",
    grad: str = "trace",
    noise_cov: torch.Tensor | None = None,
) -> torch.Tensor:
    """log p(y | X, theta), thesis (3.61); with ``replicates``, computed on the n unique inputs (6.112).

    Args:
        kernel: the covariance function.
        X: (N, d) training inputs.
        y: (N,) training targets (zero prior mean; centre them first).
        noise: (N,) per-sample noise variances r_i >= 0 (differentiable tensor); a zero (an exactly
            observed value) needs a positive definite K at those inputs.
        replicates: grouping of X from :func:`find_replicates`, or ``None`` for the O(N^3) path.
        grad: how the gradient is formed. ``"trace"`` (default): thesis (3.62),
            dL/dtheta = 1/2 tr((alpha alpha^T - Ky^-1) dKy/dtheta) (plus the terms of the
            replicate statistics), with dKy/dtheta contracted by autograd in one backward pass
            through the kernel; ``"autograd"``: backpropagate through the Cholesky factorisation.
            Both give the same gradient; "trace" is about twice as fast for large matrices.
        noise_cov: optional (N, N) fixed noise covariance added to ``K + diag(noise)`` (correlated
            noise, e.g. the task noise ``K_r`` of thesis 6.43); only without ``replicates``.

    Returns:
        scalar tensor whose value is the log marginal likelihood and whose gradient (by
        ``torch.autograd``) is its gradient with respect to the kernel hyperparameters and
        ``noise`` (first derivatives only).
    """
    X = as_tensor(X)
    y = torch.as_tensor(y, dtype=DTYPE).reshape(-1)
    N = y.shape[0]
    Xu, red = _reduce(X, y, noise, replicates)
    Ky = kernel.K(Xu) + torch.diag(red.noise)
    if noise_cov is not None:
        if replicates is not None:
            raise ValueError("noise_cov is only supported without replicates (the O(N^3) path)")
        Ky = Ky + noise_cov
    if grad == "autograd" or not torch.is_grad_enabled():
        L = _factor(Ky, what, kernel)
        alpha = cho_solve(L, red.y)
        return -0.5 * (red.scatter + red.y @ alpha + logdet_from_cholesky(L) + red.const + N * LOG_2PI)
    if grad != "trace":
        raise ValueError(f"grad must be 'trace' or 'autograd', got {grad!r}")
    with torch.no_grad():
        L = _factor(Ky.detach(), what, kernel)
        yb = red.y.detach()
        alpha = cho_solve(L, yb)
        value = -0.5 * (red.scatter.detach() + yb @ alpha + logdet_from_cholesky(L) + red.const.detach() + N * LOG_2PI)
        G = torch.cholesky_inverse(L)
        G.mul_(-0.5).add_(torch.outer(alpha, alpha), alpha=0.5)  # 1/2 (alpha alpha^T - Ky^-1), (3.62)
    surrogate = -0.5 * (red.scatter + red.const) - alpha @ red.y + (G * Ky).sum()
    return value + (surrogate - surrogate.detach())


@dataclass
class LatentPrediction:
    """Latent posterior of f at test inputs: mean (n*,), var (n*,), cov (n*, n*) or None."""

    mean: np.ndarray
    var: np.ndarray
    cov: np.ndarray | None = None


@dataclass
class Posterior:
    """Factorised posterior on the (unique) training inputs Xu (n, d).

    Attributes:
        kernel: the covariance function (current hyperparameters).
        Xu: (n, d) inputs the factorisation is over.
        L: (n, n) lower Cholesky factor of K(Xu, Xu) + diag(noise of the averages).
        alpha: (n,) (K + R)^-1 ŷ.
    """

    kernel: Kernel
    Xu: torch.Tensor
    L: torch.Tensor
    alpha: torch.Tensor

    def predict(self, Xs: np.ndarray | torch.Tensor, full_cov: bool = False) -> LatentPrediction:
        """Latent mean and (co)variance of f at Xs (n*, d), thesis (6.98)-(6.99)/(6.110)-(6.111).

        The variances ``k(x*, x*) - v^T v`` are clipped at 0: round-off makes them slightly
        negative where the training data pin f down (the variance is then 0 to working
        precision), so a returned variance is never negative. The off-diagonal of ``cov`` is
        left as computed."""
        with torch.no_grad():
            Xs_t = as_tensor(Xs)
            Ks = self.kernel.K(self.Xu, Xs_t)  # (n, n*)
            mean = Ks.T @ self.alpha
            V = tri_solve(self.L, Ks)  # (n, n*)
            if full_cov:
                cov = self.kernel.K(Xs_t) - V.T @ V
                var = torch.diagonal(cov).clamp_min(0.0)
                return LatentPrediction(mean.numpy(), var.numpy().copy(), cov.numpy())
            var = (self.kernel.Kdiag(Xs_t) - (V * V).sum(0)).clamp_min(0.0)
            return LatentPrediction(mean.numpy(), var.numpy())


def posterior(
    kernel: Kernel,
    X: torch.Tensor | np.ndarray,
    y: torch.Tensor | np.ndarray,
    noise: torch.Tensor,
    replicates: Replicates | None = None,
    what: str = "K + noise",
    noise_cov: torch.Tensor | None = None,
) -> Posterior:
    """Factorise the posterior (no gradients). Arguments as :func:`log_marginal_likelihood`."""
    with torch.no_grad():
        X = as_tensor(X)
        y = torch.as_tensor(y, dtype=DTYPE).reshape(-1)
        Xu, red = _reduce(X, y, noise.detach(), replicates)
        Ky = kernel.K(Xu) + torch.diag(red.noise)
        if noise_cov is not None:
            if replicates is not None:
                raise ValueError("noise_cov is only supported without replicates (the O(N^3) path)")
            Ky = Ky + noise_cov
        L = _factor(Ky, what, kernel)
        return Posterior(kernel=kernel, Xu=Xu, L=L, alpha=cho_solve(L, red.y))


class ExactGP:
    """Exact GP for one output: kernel + homoscedastic noise (+ optional per-sample noise).

    Args:
        kernel: covariance function (its free parameters are optimised).
        noise: homoscedastic noise variance (float or :class:`Parameter`), or ``None`` for
            no homoscedastic term (then ``noise_var`` must be given to :meth:`set_data`).
        replication: ``"auto"`` uses the unique-input computation when X has replicated
            rows; ``"off"`` always uses the full one.
    """

    def __init__(self, kernel: Kernel, noise: float | Parameter | None = 0.01, replication: str = "auto"):
        if replication not in ("auto", "off"):
            raise ValueError(f"replication must be 'auto' or 'off', got {replication!r}")
        self.kernel = kernel
        self.noise: Parameter | None = (
            None if noise is None else noise if isinstance(noise, Parameter) else Parameter(noise)
        )
        self.replication = replication
        self.X: torch.Tensor | None = None
        self.y: torch.Tensor | None = None
        self.noise_var: torch.Tensor | None = None
        self.replicates: Replicates | None = None
        self._post: Posterior | None = None
        self._lml_cache: LMLCache | bool | None = None

    def set_data(
        self,
        X: np.ndarray,
        y: np.ndarray,
        noise_var: np.ndarray | None = None,
        replicates: Replicates | None = None,
    ) -> None:
        """Training data: X (N, d), y (N,), optional per-sample noise variances (N,) >= 0."""
        self.X = as_tensor(X)
        self.y = torch.as_tensor(y, dtype=DTYPE).reshape(-1)
        if self.y.shape[0] != self.X.shape[0]:
            raise ValueError(f"X has {self.X.shape[0]} rows but y has {self.y.shape[0]}")
        if noise_var is not None:
            nv = torch.as_tensor(noise_var, dtype=DTYPE).reshape(-1)
            if nv.shape[0] != self.X.shape[0] or bool((nv < 0).any()) or not bool(torch.isfinite(nv).all()):
                raise ValueError("noise_var must be finite, >= 0 and have one entry per sample")
            self.noise_var = nv
        else:
            self.noise_var = None
        if self.noise is None and self.noise_var is None:
            raise ValueError("ExactGP without homoscedastic noise needs per-sample noise_var")
        if self.replication == "off" or self.kernel.depends_on_index:
            self.replicates = None
        else:
            rep = replicates if replicates is not None else find_replicates(self.X.numpy())
            self.replicates = rep if rep.n < rep.N else None
        check_dense_size(self.replicates.n if self.replicates is not None else int(self.X.shape[0]))
        self._post = None
        self._lml_cache: LMLCache | bool | None = None  # built by value_and_grad on first use

    def noise_vector(self) -> torch.Tensor:
        """Per-sample noise variances r (N,), differentiable in the homoscedastic noise."""
        assert self.X is not None
        N = self.X.shape[0]
        r = torch.zeros(N, dtype=DTYPE)
        if self.noise is not None:
            r = r + self.noise.value
        if self.noise_var is not None:
            r = r + self.noise_var
        return r

    def parameters(self) -> list[Parameter]:
        """Free parameters: kernel's, then the noise (if free)."""
        ps = self.kernel.parameters()
        if self.noise is not None and not self.noise.fixed:
            ps = ps + [self.noise]
        return ps

    def log_marginal_likelihood(self) -> torch.Tensor:
        """Thesis (3.61)/(6.112), differentiable."""
        if self.X is None or self.y is None:
            raise RuntimeError("set_data first")
        return log_marginal_likelihood(self.kernel, self.X, self.y, self.noise_vector(), self.replicates)

    def log_prior(self) -> torch.Tensor:
        out = self.kernel.log_prior()
        if self.noise is not None and not self.noise.fixed:
            out = out + self.noise.log_prior()
        return out

    def objective(self) -> torch.Tensor:
        """log marginal likelihood + log prior (what the optimiser maximises)."""
        return self.log_marginal_likelihood() + self.log_prior()

    def _fast_cache(self) -> LMLCache | None:
        """The fixed data of :func:`lfdkit.gp.fastlml.value_and_grad`, or ``None`` when that path
        does not compute this model's objective: a kernel without ``gram_raw_grads`` (or one that
        declines it), or a subclass with its own likelihood or objective."""
        if getattr(self, "_lml_kernel", None) is not self.kernel:  # a kernel set after set_data
            self._lml_cache, self._lml_kernel = None, self.kernel
        if self._lml_cache is None:
            cls = type(self)
            ok = (cls.log_marginal_likelihood is ExactGP.log_marginal_likelihood
                  and cls.objective is ExactGP.objective and cls.noise_vector is ExactGP.noise_vector
                  and getattr(self.kernel, "supports_gram_raw_grads", lambda: False)())
            if not ok:
                self._lml_cache = False
            else:
                assert self.X is not None and self.y is not None
                rep = self.replicates
                Xu = self.X if rep is None else torch.as_tensor(rep.unique, dtype=DTYPE)
                inverse = np.arange(int(self.X.shape[0])) if rep is None else rep.inverse
                Xk = self.kernel._select(Xu).detach().numpy()
                nv = None if self.noise_var is None else self.noise_var.numpy()
                self._lml_cache = LMLCache.build(Xk, inverse, self.y.numpy(), nv)
        return self._lml_cache or None

    def value_and_grad(self) -> tuple[float, np.ndarray] | None:
        """:meth:`objective` and its gradient in the raw values of :meth:`parameters`, computed in
        closed form without autograd (:mod:`lfdkit.gp.fastlml`: cached input differences, one
        LAPACK factorisation), for :func:`lfdkit.gp.optimize.maximize`. ``None`` where that path
        does not apply (see :meth:`_fast_cache`; a noise variance of 0; a matrix that needs
        jitter): the caller then uses :meth:`objective` with autograd."""
        if self.X is None or self.y is None:
            raise RuntimeError("set_data first")
        cache = self._fast_cache()
        if cache is None:
            return None
        noise, dnoise = 0.0, None
        if self.noise is not None:
            raw = self.noise.raw.detach().numpy().reshape(-1)
            noise = float(self.noise.numpy())
            if not self.noise.fixed:
                dnoise = float(raw_derivative(raw, self.noise.transform)[0])
        out = fast_value_and_grad(self.kernel, cache, noise, dnoise)
        if out is None:
            return None
        value, grad = out
        params = self.parameters()
        if any(p.prior is not None for p in params):
            lp = self.log_prior()
            gl = torch.autograd.grad(lp, [p.raw for p in params], allow_unused=True)
            grad = grad + np.concatenate([np.zeros(p.size) if g is None else g.detach().numpy().reshape(-1)
                                          for p, g in zip(params, gl)])
            value += float(lp.detach())
        return value, grad

    def fit_posterior(self) -> Posterior:
        """Factorise with the current hyperparameters (cached until data/parameters change)."""
        if self.X is None or self.y is None:
            raise RuntimeError("set_data first")
        self._post = posterior(self.kernel, self.X, self.y, self.noise_vector(), self.replicates)
        return self._post

    def predict(self, Xs: np.ndarray, full_cov: bool = False) -> LatentPrediction:
        """Latent prediction of f at Xs (n*, d); add the noise yourself for y."""
        post = self._post or self.fit_posterior()
        return post.predict(Xs, full_cov=full_cov)
