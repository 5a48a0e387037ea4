"""Log marginal likelihood and its analytic gradient in numpy/LAPACK, for small exact GPs.

The common case of learning from demonstration is a few demonstrations of about 100 samples:
an n ~ 100 problem whose O(n^3) work takes well under a millisecond. Through torch autograd
each evaluation then costs milliseconds of per-call and backward-graph overhead. This module
computes the same quantity directly:

- the kernel matrix from squared input differences computed *once* per data set
  (:class:`LMLCache`), and its derivatives with respect to the raw (unconstrained)
  hyperparameters in closed form (:meth:`lfdkit.gp.kernels.stationary.Stationary.gram_raw_grads`);
- the log marginal likelihood on the unique inputs, thesis (3.61) / (6.112), with the replicate
  statistics of :func:`lfdkit.gp.replication.reduce` for per-sample noise variances
  ``r_ij = noise + noise_var_ij > 0``;
- its gradient by the trace formula (3.62), dL/dtheta = 1/2 tr((alpha alpha^T - Ky^-1) dKy/dtheta),
  plus, for the noise, the derivatives of the replicate statistics (below).

Noise derivative (r_ij = sigma^2 + v_ij, p_ij = 1 / r_ij, d/d sigma^2 written d):
W_i = sum_j p_ij, dW_i = -sum_j p_ij^2; ŷ_i = sum_j p_ij y_ij / W_i, dŷ_i = -sum_j p_ij^2 (y_ij - ŷ_i) / W_i;
s = sum p (y - ŷ)^2, ds = -sum p^2 (y - ŷ)^2 (the term in dŷ vanishes: sum_j p_ij (y_ij - ŷ_i) = 0);
c = sum log W + sum log r, dc = sum dW / W + sum p; the noise of the averages nu_i = 1 / W_i,
dnu_i = -dW_i / W_i^2; d(ŷ^T Ky^-1 ŷ) = 2 alpha . dŷ - sum alpha_i^2 dnu_i; d log|Ky| = sum (Ky^-1)_ii dnu_i.

The numbers equal those of :func:`lfdkit.gp.exact.log_marginal_likelihood` up to rounding
(the distance is formed as ``sqrt(sum diff^2) / lengthscale`` rather than from scaled inputs).
When the plain Cholesky factorisation fails, :func:`value_and_grad` returns ``None`` and the
caller uses the torch path, which adds jitter and warns as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import lapack

LOG_2PI = math.log(2.0 * math.pi)


@dataclass
class LMLCache:
    """What stays fixed while the hyperparameters move: inputs, grouping, targets.

    Attributes:
        sq: (d, n, n) squared differences of the unique inputs per column the kernel sees.
        inverse: (N,) unique input of each sample; counts: (n,) samples per unique input.
        y: (N,) targets; noise_var: (N,) fixed per-sample noise variances (zeros without).
    """

    sq: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    y: np.ndarray
    noise_var: np.ndarray

    @classmethod
    def build(cls, Xu: np.ndarray, inverse: np.ndarray, y: np.ndarray, noise_var: np.ndarray | None) -> "LMLCache":
        """From the unique inputs Xu (n, d) (already restricted to the kernel's columns), the
        sample -> unique map (N,), targets y (N,) and optional noise variances (N,)."""
        Xu = np.asarray(Xu, dtype=np.float64)
        diff = Xu.T[:, :, None] - Xu.T[:, None, :]  # (d, n, n)
        inverse = np.asarray(inverse, dtype=np.int64)
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        nv = np.zeros_like(y) if noise_var is None else np.asarray(noise_var, dtype=np.float64).reshape(-1)
        counts = np.bincount(inverse, minlength=Xu.shape[0])
        return cls(sq=diff * diff, inverse=inverse, counts=counts, y=y, noise_var=nv)


def raw_derivative(raw: np.ndarray, transform: str) -> np.ndarray:
    """d value / d raw of a :class:`~lfdkit.gp.params.Parameter` transform at ``raw``."""
    if transform == "exp":
        return np.exp(raw)
    return 0.5 * (1.0 + np.tanh(0.5 * raw))  # sigmoid, the derivative of softplus, without overflow


def value_and_grad(
    kernel: Any, cache: LMLCache, noise: float, noise_raw_grad: float | None
) -> tuple[float, np.ndarray] | None:
    """The log marginal likelihood (3.61)/(6.112) and its gradient in the raw hyperparameters.

    Args:
        kernel: a kernel with ``gram_raw_grads(sq)`` (its free parameters' order).
        cache: the fixed data (:class:`LMLCache`).
        noise: the homoscedastic noise variance sigma^2 (0 without one).
        noise_raw_grad: d sigma^2 / d raw of the noise, or ``None`` when it is not free.

    Returns:
        ``(L, grad)`` with grad the kernel's free raw entries then (if free) the noise's; or
        ``None`` when a noise variance is not > 0 or the plain Cholesky factorisation fails
        (the torch path then handles it, with jitter).
    """
    K, dK = kernel.gram_raw_grads(cache.sq)
    r = noise + cache.noise_var
    if not np.all(r > 0.0):
        return None
    inv, n, N = cache.inverse, cache.counts.shape[0], r.shape[0]
    p = 1.0 / r
    W = np.bincount(inv, p, minlength=n)
    ybar = np.bincount(inv, p * cache.y, minlength=n) / W
    resid = cache.y - ybar[inv]
    scatter = float(np.dot(p * resid, resid))
    const = float(np.log(W).sum() + np.log(r).sum())
    nu = 1.0 / W
    Ky = K.copy()
    Ky.flat[:: n + 1] += nu
    if not np.all(np.isfinite(Ky)):
        return None
    L, info = lapack.dpotrf(Ky, lower=1, clean=1)
    if info != 0:
        return None
    alpha, info = lapack.dpotrs(L, ybar, lower=1)
    if info != 0:
        return None
    logdet = 2.0 * float(np.log(np.diagonal(L)).sum())
    value = -0.5 * (scatter + float(alpha @ ybar) + logdet + const + N * LOG_2PI)
    Kinv, info = lapack.dpotri(L, lower=1)
    if info != 0:
        return None
    Kinv = np.tril(Kinv) + np.tril(Kinv, -1).T
    grads = [0.5 * (float(alpha @ (D @ alpha)) - float(np.vdot(Kinv, D))) for D in dK]
    if noise_raw_grad is not None:
        p2 = p * p
        dW = -np.bincount(inv, p2, minlength=n)
        dybar = -np.bincount(inv, p2 * resid, minlength=n) / W
        ds = -float(np.dot(p2 * resid, resid))
        dc = float((dW / W).sum() + p.sum())
        dnu = -dW / (W * W)
        dq = 2.0 * float(alpha @ dybar) - float(np.dot(alpha * alpha, dnu))
        dlogdet = float(np.dot(np.diagonal(Kinv), dnu))
        grads.append(-0.5 * (ds + dq + dlogdet + dc) * noise_raw_grad)
    return value, np.asarray(grads, dtype=np.float64)
