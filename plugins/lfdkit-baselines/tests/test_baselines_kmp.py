"""KMP against closed forms: with isotropic reference covariances sigma^2 I the mean (4.69) is
the GP posterior mean with noise lambda sigma^2 and the covariance (4.71) N / lambda times the
GP posterior covariance (checked against scikit-learn); via-points and superposition (4.79)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF

from lfdkit_baselines.kmp import KMP, Reference, calibrated_lambda_cov, se_kernel, superpose


def _reference(N=30, D=2, sigma2=0.04, seed=0):
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(0, 1, N))[:, None]
    mu = np.column_stack([np.sin(2 * np.pi * x[:, 0]), np.cos(3 * x[:, 0])][:D])
    return Reference(x, mu, np.repeat(sigma2 * np.eye(D)[None], N, axis=0))


@pytest.mark.parametrize("lam_mu, lam_cov", [(1.0, 1.0), (0.3, 5.0)])
def test_mean_and_covariance_are_scaled_gp_posteriors(lam_mu, lam_cov):
    ref = _reference()
    ell, sigma2, N = 0.15, 0.04, 30
    kmp = KMP(ref, se_kernel(ell), lam_mu, lam_cov)
    xs = np.linspace(-0.1, 1.1, 17)[:, None]
    mean, cov = kmp.predict(xs)
    _, joint = kmp.predict(xs, full_cov=True)
    for d in range(2):
        gp_mu = GaussianProcessRegressor(RBF(ell), alpha=lam_mu * sigma2, optimizer=None).fit(ref.x, ref.mu[:, d])
        np.testing.assert_allclose(mean[:, d], gp_mu.predict(xs), rtol=1e-8, atol=1e-10)
        gp_cov = GaussianProcessRegressor(RBF(ell), alpha=lam_cov * sigma2, optimizer=None).fit(ref.x, ref.mu[:, d])
        _, C = gp_cov.predict(xs, return_cov=True)
        np.testing.assert_allclose(cov[:, d, d], N / lam_cov * np.diag(C), rtol=1e-7, atol=1e-10)
        np.testing.assert_allclose(joint[d::2, d::2], N / lam_cov * C, rtol=1e-7, atol=1e-10)
    # isotropic reference covariances: the outputs are uncorrelated
    np.testing.assert_allclose(cov[:, 0, 1], 0.0, atol=1e-12)


def test_correlated_reference_couples_the_outputs():
    ref = _reference()
    S = np.array([[0.04, 0.03], [0.03, 0.05]])
    ref = Reference(ref.x, ref.mu, np.repeat(S[None], len(ref.x), axis=0))
    _, cov = KMP(ref, se_kernel(0.15)).predict(ref.x)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    assert np.all(cov[:, 0, 1] > 0)


def test_via_point_is_passed_and_leaves_far_points_alone():
    ref = _reference()
    kmp = KMP(ref, se_kernel(0.1))
    xv, yv = np.array([[0.5]]), np.array([[2.0, -1.0]])
    adapted = kmp.with_via_points(Reference(xv, yv, 1e-6 * np.eye(2)[None]))
    m_v, c_v = adapted.predict(xv)
    np.testing.assert_allclose(m_v, yv, atol=2e-3)
    m0, c0 = kmp.predict(xv)
    assert np.all(np.diag(c_v[0]) < np.diag(c0[0]))
    far = np.array([[0.0]])  # 5 lengthscales away: moved by less than 1% of the move at the via-point
    moved_far = np.abs(adapted.predict(far)[0] - kmp.predict(far)[0]).max()
    assert moved_far < 0.01 * np.abs(m_v - m0).max()


def test_superposition_is_the_product_of_weighted_gaussians():
    x = np.linspace(0, 1, 5)[:, None]
    a = Reference(x, np.zeros((5, 1)), np.full((5, 1, 1), 1.0))
    b = Reference(x, np.ones((5, 1)), np.full((5, 1, 1), 4.0))
    gam = np.column_stack([np.linspace(0, 1, 5), 1 - np.linspace(0, 1, 5)])
    s = superpose([a, b], gam)
    for i, (g1, g2) in enumerate(gam):
        prec = g1 / 1.0 + g2 / 4.0  # (Sigma_l / gamma_l)^-1 summed (4.79)
        np.testing.assert_allclose(s.Sigma[i, 0, 0], 1 / prec)
        np.testing.assert_allclose(s.mu[i, 0], (g2 / 4.0 * 1.0) / prec)
    with pytest.raises(ValueError):
        superpose([a, b], np.full((5, 2), 0.7))


def test_calibrated_lambda_reproduces_the_reference_spread():
    ref = _reference(N=60, sigma2=0.02)
    k = se_kernel(0.05)
    lam = calibrated_lambda_cov(ref, k)
    _, cov = KMP(ref, k, 1.0, lam).predict(ref.x)
    ratio = np.mean(np.trace(cov, axis1=1, axis2=2)) / np.mean(np.trace(ref.Sigma, axis1=1, axis2=2))
    assert ratio == pytest.approx(1.0, rel=1e-3)
