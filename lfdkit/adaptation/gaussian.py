"""Gaussian algebra of policy adaptation: products (6.87-6.89, 6.94-6.96) and conditioning.

All functions take and return numpy float64 arrays and never form an explicit inverse of a
covariance: products and conditionals go through Cholesky solves (with a small escalating
jitter when a matrix is numerically singular).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import scipy.linalg as sla

from lfdkit.errors import NotPositiveDefiniteError


def cholesky(A: np.ndarray, what: str = "covariance") -> np.ndarray:
    """Lower Cholesky factor of a symmetric PSD matrix, adding jitter (1e-12 .. 1e-4 x mean diag)."""
    A = 0.5 * (A + A.T)
    try:
        return np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        pass
    scale = float(np.mean(np.abs(np.diag(A)))) or 1.0
    j = 1e-12
    while j <= 1e-4:
        try:
            return np.linalg.cholesky(A + j * scale * np.eye(A.shape[0]))
        except np.linalg.LinAlgError:
            j *= 10
    raise NotPositiveDefiniteError(f"{what} of size {A.shape[0]} is not positive definite")


def _solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    return sla.cho_solve((L, True), B)


def gaussian_product(means: Sequence[np.ndarray], covs: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Normalised product of M Gaussians N(mu_i, Sigma_i) over the same variables (6.94-6.96).

    ``Sigma = (sum_i Sigma_i^-1)^-1``, ``mu = Sigma sum_i Sigma_i^-1 mu_i``.

    Args:
        means: M arrays (n,).
        covs: M arrays (n, n) (full covariances) or (n,) (variances: independent points).

    Returns:
        ``(mu (n,), Sigma)`` with Sigma (n, n) or (n,) like the inputs. Computed pairwise with
        the stable form ``mu = mu_a + Sigma_a (Sigma_a + Sigma_b)^-1 (mu_b - mu_a)``,
        ``Sigma = Sigma_a - Sigma_a (Sigma_a + Sigma_b)^-1 Sigma_a`` (no inverse of a single Sigma_i).
    """
    if len(means) != len(covs) or not means:
        raise ValueError("gaussian_product needs as many means as covariances, at least one")
    mu = np.asarray(means[0], dtype=np.float64).copy()
    S = np.asarray(covs[0], dtype=np.float64).copy()
    for m_b, S_b in zip(means[1:], covs[1:]):
        m_b = np.asarray(m_b, dtype=np.float64)
        S_b = np.asarray(S_b, dtype=np.float64)
        if S.ndim == 1:
            w = S / (S + S_b)
            mu = mu + w * (m_b - mu)
            S = S * S_b / (S + S_b)
        else:
            L = cholesky(S + S_b, "sum of covariances")
            G = _solve(L, S).T  # S (S + S_b)^-1
            mu = mu + G @ (m_b - mu)
            S = S - G @ S
            S = 0.5 * (S + S.T)
    return mu, S


def condition(mean: np.ndarray, cov: np.ndarray, obs: np.ndarray, y_obs: np.ndarray,
              obs_cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Condition a joint Gaussian N(mean, cov) on noisy observations of some of its entries.

    Observation model: ``y_obs = x[obs] + e``, ``e ~ N(0, obs_cov)``. Equivalently (6.79, 6.87-6.89)
    the normalised product of N(mean, cov) with the via-point constraint N(y_obs, obs_cov) on
    ``x[obs]`` (infinitely wide elsewhere).

    Args:
        mean: (n,); cov: (n, n) joint covariance.
        obs: (k,) int indices of the observed entries.
        y_obs: (k,) observed values; obs_cov: (k, k) or (k,) observation (co)variance.

    Returns:
        ``(mean', cov')`` of all n entries given the observations.
    """
    obs = np.asarray(obs, dtype=np.int64)
    if obs.size == 0:
        return np.asarray(mean, float).copy(), np.asarray(cov, float).copy()
    R = np.asarray(obs_cov, dtype=np.float64)
    R = np.diag(R) if R.ndim == 1 else R
    S_oo = cov[np.ix_(obs, obs)] + R
    S_ao = cov[:, obs]
    L = cholesky(S_oo, "observed covariance + via-point covariance")
    G = _solve(L, S_ao.T).T  # (n, k) gain
    m = mean + G @ (np.asarray(y_obs, dtype=np.float64) - mean[obs])
    C = cov - G @ S_ao.T
    return m, 0.5 * (C + C.T)
