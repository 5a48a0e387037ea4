"""LMC numerics (thesis 6.14-6.15) against independent GPs, a dense numpy reference and finite differences."""

import numpy as np
import pytest
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels import SE, Matern
from lfdkit.gp.multioutput import (
    LMCGP, LMCKernel, RealParameter, augment_outputs, default_L, dense_lmc_covariance, init_from_data,
)

rng = np.random.default_rng(3)
X = rng.uniform(0, 4, (15, 2))
Y = np.c_[np.sin(X[:, 0]) + 0.1 * rng.normal(size=15), np.cos(X[:, 1]) - X[:, 0] / 3, X[:, 0] * X[:, 1] / 8]
Xs = rng.uniform(0, 4, (7, 2))


def _lmc(Q=2, m=3, rank=2, seed=0):
    r = np.random.default_rng(seed)
    kernels = [SE([0.8, 1.4], 1.0), Matern(2.5, 1.1, 0.7)][:Q]
    L = [r.normal(size=(m, rank)) for _ in range(Q)]
    kappa = [r.uniform(0.1, 0.5, m) for _ in range(Q)]
    return LMCKernel(kernels, m, rank=rank, L=L, kappa=kappa)


def _dense_lml(K, y):
    C = np.linalg.cholesky(K)
    a = np.linalg.solve(C, y)
    return -0.5 * a @ a - np.log(np.diag(C)).sum() - 0.5 * len(y) * np.log(2 * np.pi)


def test_identity_coregionalisation_equals_independent_gps():
    kernel = LMCKernel([SE(0.9, 1.0)], 3, rank=1, L=[np.zeros((3, 1))], kappa=[np.array([1.0, 2.0, 0.5])])
    noise = np.array([0.01, 0.05, 0.02])
    gp = LMCGP(kernel, noise)
    gp.set_outputs(X, Y)
    out = gp.predict_outputs(Xs, output_cov=True)
    lml = 0.0
    for j in range(3):
        ref = ExactGP(SE(0.9, [1.0, 2.0, 0.5][j]), float(noise[j]))
        ref.set_data(X, Y[:, j])
        lml += float(ref.log_marginal_likelihood().detach())
        p = ref.predict(Xs)
        np.testing.assert_allclose(out["mean"][:, j], p.mean, atol=1e-12)
        np.testing.assert_allclose(out["var"][:, j], p.var, atol=1e-12)
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(lml, rel=1e-12)
    off = out["output_cov"][:, ~np.eye(3, dtype=bool)]
    np.testing.assert_allclose(off, 0.0, atol=1e-12)


def test_kernel_equals_sum_of_kronecker_products():
    k = _lmc()
    B = k.B_numpy()
    assert B.shape == (2, 3, 3)
    for q in range(2):
        np.testing.assert_allclose(B[q], B[q].T)
        assert np.linalg.eigvalsh(B[q]).min() > 0
    Xa, Xb = augment_outputs(X, 3), augment_outputs(Xs, 3)
    np.testing.assert_allclose(k(Xa, Xb), dense_lmc_covariance(k.kernels, B, X, Xs), atol=1e-13)
    np.testing.assert_allclose(k.diag(Xa), np.diag(k(Xa)), atol=1e-13)


def test_lml_and_posterior_match_dense_numpy_reference_with_missing_values():
    k = _lmc()
    noise = np.array([0.02, 0.1, 0.05])
    Ym = Y.copy()
    Ym[2, 0] = Ym[5, 1] = Ym[5, 2] = Ym[11, 0] = np.nan
    gp = LMCGP(k, noise)
    gp.set_outputs(X, Ym)
    B = k.B_numpy()
    keep = np.isfinite(Ym.T.reshape(-1))
    y = Ym.T.reshape(-1)[keep]
    K = dense_lmc_covariance(k.kernels, B, X)[np.ix_(keep, keep)] + np.diag(np.repeat(noise, 15)[keep])
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(_dense_lml(K, y), rel=1e-11)
    Ks = dense_lmc_covariance(k.kernels, B, X, Xs)[keep]  # (M, 3 n*)
    Kss = dense_lmc_covariance(k.kernels, B, Xs)
    mean = Ks.T @ np.linalg.solve(K, y)
    cov = Kss - Ks.T @ np.linalg.solve(K, Ks)
    out = gp.predict_outputs(Xs, full_cov=True, output_cov=True)
    np.testing.assert_allclose(out["mean"], mean.reshape(3, 7).T, atol=1e-10)
    np.testing.assert_allclose(out["joint_cov"], cov, atol=1e-10)
    np.testing.assert_allclose(out["var"], np.diag(cov).reshape(3, 7).T, atol=1e-10)
    for n in range(7):
        idx = np.arange(3) * 7 + n
        np.testing.assert_allclose(out["output_cov"][n], cov[np.ix_(idx, idx)], atol=1e-10)


def test_gradient_matches_finite_differences():
    k = _lmc()
    gp = LMCGP(k, np.array([0.02, 0.1, 0.05]))
    gp.set_outputs(X, Y)
    params = gp.parameters()
    assert any(isinstance(p, RealParameter) for p in params)
    theta = np.concatenate([p.get_raw() for p in params])
    val = gp.log_marginal_likelihood()
    grad = np.concatenate([g.numpy().reshape(-1) for g in torch.autograd.grad(val, [p.raw for p in params])])

    def f(t):
        i = 0
        for p in params:
            p.set_raw(t[i:i + p.size])
            i += p.size
        with torch.no_grad():
            return float(gp.log_marginal_likelihood().detach())

    h = 1e-6
    fd = np.array([(f(theta + h * e) - f(theta - h * e)) / (2 * h) for e in np.eye(theta.size)])
    f(theta)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)


def test_replicated_inputs_give_identical_likelihood_and_prediction():
    Xr = np.tile(X[:6], (4, 1))
    Yr = np.tile(Y[:6], (4, 1)) + 0.05 * rng.normal(size=(24, 3))
    Yr[3, 1] = np.nan
    res = {}
    for rep in ("auto", "off"):
        gp = LMCGP(_lmc(), np.array([0.02, 0.1, 0.05]), replication=rep)
        gp.set_outputs(Xr, Yr)
        assert (gp.replicates is not None) == (rep == "auto")
        res[rep] = (float(gp.log_marginal_likelihood().detach()), gp.predict_outputs(Xs, output_cov=True))
    assert res["auto"][0] == pytest.approx(res["off"][0], rel=1e-10)
    for key in ("mean", "var", "output_cov"):
        np.testing.assert_allclose(res["auto"][1][key], res["off"][1][key], rtol=1e-8, atol=1e-10)


def test_real_parameter():
    p = RealParameter([-1.5, 0.0, 2.0])
    assert p.tolist() == [-1.5, 0.0, 2.0] and p.raw_bounds() == [(None, None)] * 3
    p.set_value([1.0, -2.0, 3.0])
    np.testing.assert_array_equal(p.get_raw(), [1.0, -2.0, 3.0])
    c = p.clone()
    c.set_raw(np.zeros(3))
    assert p.tolist() == [1.0, -2.0, 3.0] and isinstance(c, RealParameter)
    assert RealParameter(1.0, bounds=(-2.0, 2.0)).raw_bounds() == [(-2.0, 2.0)]
    with pytest.raises(ValueError):
        RealParameter([np.nan])


def test_starting_values_are_not_the_saddle_point():
    assert np.all(default_L(3, 2, 2) != 0)
    Ls, kappas = init_from_data(Y, rank=2, Q=2, rng=np.random.default_rng(0))
    assert [L.shape for L in Ls] == [(3, 2)] * 2 and all(np.all(np.abs(L).sum(0) > 0) for L in Ls)
    assert all(np.all(k > 0) for k in kappas)
    with pytest.raises(ValueError, match="shape"):
        LMCKernel([SE()], 3, rank=1, L=[np.zeros((2, 1))])
    with pytest.raises(ValueError, match="output indices"):
        _lmc()(np.c_[X, np.full(15, 3.0)])
