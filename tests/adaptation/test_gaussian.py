"""Gaussian products and conditioning against the closed forms with explicit inverses."""

from __future__ import annotations

import numpy as np

from lfdkit.adaptation.gaussian import condition, gaussian_product


def spd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T + 0.5 * np.eye(n)


def test_product_of_m_gaussians_is_6_94_to_6_96():
    rng = np.random.default_rng(0)
    n, M = 5, 3
    mus = [rng.normal(size=n) for _ in range(M)]
    Ss = [spd(rng, n) for _ in range(M)]
    mu, S = gaussian_product(mus, Ss)
    P = sum(np.linalg.inv(Si) for Si in Ss)
    S_ref = np.linalg.inv(P)
    mu_ref = S_ref @ sum(np.linalg.inv(Si) @ mi for Si, mi in zip(Ss, mus))
    np.testing.assert_allclose(S, S_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(mu, mu_ref, rtol=1e-9, atol=1e-12)


def test_product_of_variances_pointwise():
    mu, v = gaussian_product([np.array([0.0, 1.0]), np.array([2.0, 1.0])],
                             [np.array([1.0, 4.0]), np.array([1.0, 1.0])])
    np.testing.assert_allclose(mu, [1.0, 1.0])
    np.testing.assert_allclose(v, [0.5, 0.8])


def test_condition_is_the_product_with_the_constraint():
    """Conditioning on noisy observations of x[obs] = Bayes with likelihood N(y; x[obs], R)."""
    rng = np.random.default_rng(1)
    n = 6
    mean, cov = rng.normal(size=n), spd(rng, n)
    obs = np.array([1, 4])
    y = rng.normal(size=2)
    R = spd(rng, 2) * 0.1
    m, C = condition(mean, cov, obs, y, R)
    # information form: posterior precision = cov^-1 + H^T R^-1 H
    H = np.zeros((2, n))
    H[[0, 1], obs] = 1.0
    P = np.linalg.inv(cov) + H.T @ np.linalg.inv(R) @ H
    C_ref = np.linalg.inv(P)
    m_ref = C_ref @ (np.linalg.inv(cov) @ mean + H.T @ np.linalg.inv(R) @ y)
    np.testing.assert_allclose(C, C_ref, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(m, m_ref, rtol=1e-8, atol=1e-12)
    # nothing observed: unchanged
    m0, C0 = condition(mean, cov, np.array([], dtype=int), np.zeros(0), np.zeros(0))
    np.testing.assert_array_equal(m0, mean)
    np.testing.assert_array_equal(C0, cov)
