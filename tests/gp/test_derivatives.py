"""Derivative observations/predictions (thesis 6.17-6.25) against finite differences and a dense reference."""

import numpy as np
import pytest
import torch

from lfdkit.gp.derivatives import VALUE, DerivativeGP, DerivativeKernel, augment, derivative_cov
from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels import SE, Constant, Linear, Matern, Periodic, Product, RationalQuadratic, Sum

rng = np.random.default_rng(7)
A = rng.normal(size=(6, 2))
B = rng.normal(size=(5, 2))
B[0] = A[0]  # include r = 0

KERNELS = {
    "se_ard": SE([0.7, 1.3], 2.0),
    "matern52": Matern(2.5, [0.8, 1.1], 1.5),
    "rq": RationalQuadratic(0.9, 1.7, 1.2),
    "linear": Linear(0.5, 0.3),
    "sum": Sum([SE(0.5), Constant(0.4)]),
    "product_dims": Product([SE(0.6, active_dims=[0]), Matern(2.5, 1.2, active_dims=[1])]),
    "product_three": Product([SE(0.6, active_dims=[0]), Linear(1.0, active_dims=[1]), RationalQuadratic(1.0, 2.0)]),
    "periodic_off_column": Product([SE(0.6, active_dims=[0]), Periodic(1.0, 2.0, active_dims=[1])]),
}
try:  # structured kernels (another module): ANOVA (6.75), full and truncated
    from lfdkit.gp.kernels.anova import Anova

    KERNELS["anova"] = Anova([SE(0.6, 1.3, active_dims=[0]), Matern(2.5, 0.9, 0.7, active_dims=[1])])
    KERNELS["anova_order1"] = Anova([SE(0.6, active_dims=[0]), Matern(2.5, 0.9, active_dims=[1]), SE(1.5)],
                                    max_order=1)
    KERNELS["anova_order2"] = Anova([SE(0.6, active_dims=[0]), RationalQuadratic(0.9, active_dims=[0, 1]), SE(1.5),
                                     Linear(0.4, active_dims=[1])], max_order=2)
except ImportError:  # pragma: no cover
    pass


def _e(c):
    z = np.zeros(2)
    z[c] = 1.0
    return z


def _fd(k, i, j, h=1e-5, H=1e-4):
    if i is None and j is None:
        return k(A, B)
    if i is None:
        return (k(A, B + h * _e(j)) - k(A, B - h * _e(j))) / (2 * h)
    if j is None:
        return (k(A + h * _e(i), B) - k(A - h * _e(i), B)) / (2 * h)
    ei, ej = H * _e(i), H * _e(j)
    return (k(A + ei, B + ej) - k(A + ei, B - ej) - k(A - ei, B + ej) + k(A - ei, B - ej)) / (4 * H * H)


@pytest.mark.parametrize("name", list(KERNELS))
def test_prior_cross_covariances_match_finite_differences(name):
    k = KERNELS[name]
    for i in (None, 0, 1):
        if name == "periodic_off_column" and i == 1:
            continue
        for j in (None, 0, 1):
            if name == "periodic_off_column" and j == 1:
                continue
            with torch.no_grad():
                an = derivative_cov(k, torch.as_tensor(A), torch.as_tensor(B), i, j).numpy()
            np.testing.assert_allclose(an, _fd(k, i, j), rtol=1e-5, atol=2e-6, err_msg=f"{name} i={i} j={j}")


def test_thesis_se_formulas_6_24_6_25():
    s2, ell = 1.7, 0.6
    xi, xj = rng.normal(size=(4, 1)), rng.normal(size=(3, 1))
    d = xi - xj.T
    e = np.exp(-0.5 * d**2 / ell**2)
    k = SE(ell, s2)
    with torch.no_grad():
        np.testing.assert_allclose(derivative_cov(k, xi, xj, None, 0).numpy(), s2 / ell**2 * d * e)  # (6.24)
        np.testing.assert_allclose(derivative_cov(k, xi, xj, 0, 0).numpy(), s2 / ell**4 * (ell**2 - d**2) * e)  # (6.25)


def test_unsupported_kernels_fail_clearly():
    x = torch.as_tensor(A)
    with pytest.raises(NotImplementedError, match="nu = 2.5"):
        derivative_cov(Matern(1.5), x, x, 0, None)
    with pytest.raises(NotImplementedError, match="periodic"):
        derivative_cov(Product([SE(), Periodic(active_dims=[1])]), x, x, None, 1)


def test_joint_kernel_is_symmetric_psd_and_diag_consistent():
    k = DerivativeKernel(Product([SE(0.6, active_dims=[0]), Matern(2.5, 1.2, active_dims=[1])]))
    Xa = np.concatenate([augment(A, VALUE), augment(A, 0), augment(B, 1), augment(B[:2], 0)])
    K = k(Xa)
    np.testing.assert_allclose(K, K.T, atol=1e-13)
    assert np.linalg.eigvalsh(K).min() > -1e-10
    np.testing.assert_allclose(k.diag(Xa), np.diag(K), atol=1e-13)
    k.DIAG_CHUNK = 2  # the chunked diagonal gives the same
    np.testing.assert_allclose(k.diag(Xa), np.diag(K), atol=1e-13)


# 1-D GP with values and velocities, thesis figure 6.3 setting
x = np.array([[0.1], [0.45], [0.9]])
y = np.sin(2 * np.pi * x[:, 0])
dx = np.array([[0.2], [0.6], [0.75]])
dy = 2 * np.pi * np.cos(2 * np.pi * dx[:, 0])
xs = np.linspace(0, 1, 11)[:, None]


def _gp(with_derivatives=True, replication="auto"):
    gp = DerivativeGP(SE(0.2, 1.0), noise=1e-3, derivative_noise=1e-2, replication=replication)
    gp.set_observations(x, y, dX=dx if with_derivatives else None, dy=dy if with_derivatives else None)
    return gp


def test_lml_matches_dense_reference_from_thesis_formulas():
    s2, ell = 1.0, 0.2

    def se(a, b, i, j):
        d = a[:, None] - b[None, :]
        e = s2 * np.exp(-0.5 * d**2 / ell**2)
        if i is None and j is None:
            return e
        if i is None:
            return d / ell**2 * e
        if j is None:
            return -d / ell**2 * e
        return (ell**2 - d**2) / ell**4 * e

    a, b = x[:, 0], dx[:, 0]
    K = np.block([[se(a, a, None, None), se(a, b, None, 0)], [se(b, a, 0, None), se(b, b, 0, 0)]])
    K += np.diag([1e-3] * 3 + [1e-2] * 3)
    t = np.r_[y, dy]
    C = np.linalg.cholesky(K)
    al = np.linalg.solve(C, t)
    ref = -0.5 * al @ al - np.log(np.diag(C)).sum() - 3 * np.log(2 * np.pi)
    gp = _gp()
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(ref, rel=1e-12)


def test_derivative_prediction_is_the_derivative_of_the_mean_and_of_the_covariance():
    for with_d in (False, True):
        gp = _gp(with_d)
        h = 1e-5
        d = gp.predict_at(xs, 0)
        fd_mean = (gp.predict_at(xs + h).mean - gp.predict_at(xs - h).mean) / (2 * h)
        np.testing.assert_allclose(d.mean, fd_mean, rtol=1e-6, atol=1e-5)
        H = 1e-4
        cov = lambda a, b: gp.predict(np.r_[augment(a, VALUE), augment(b, VALUE)], full_cov=True).cov[:11, 11:]  # noqa: E731
        fd_var = np.diag(cov(xs + H, xs + H) - cov(xs + H, xs - H) - cov(xs - H, xs + H) + cov(xs - H, xs - H)) / (4 * H * H)
        np.testing.assert_allclose(d.var, fd_var, rtol=1e-4, atol=1e-3)


def test_derivative_observations_reduce_derivative_variance_and_bend_the_mean():
    without, with_d = _gp(False), _gp(True)
    v0 = without.predict_at(xs, 0).var
    v1 = with_d.predict_at(xs, 0).var
    assert np.all(v1 <= v0 + 1e-12) and np.mean(v1) < 0.5 * np.mean(v0)
    at = with_d.predict_at(dx, 0)
    assert np.all(at.var < 0.02) and np.all(without.predict_at(dx, 0).var > 5 * at.var)
    np.testing.assert_allclose(at.mean, dy, atol=0.5)
    truth = np.sin(2 * np.pi * xs[:, 0])
    assert np.abs(with_d.predict_at(xs).mean - truth).max() < np.abs(without.predict_at(xs).mean - truth).max()


def test_values_only_equals_exact_gp():
    gp = _gp(False)
    ref = ExactGP(SE(0.2, 1.0), 1e-3)
    ref.set_data(x, y)
    np.testing.assert_allclose(gp.predict_at(xs).mean, ref.predict(xs).mean, atol=1e-13)
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(float(ref.log_marginal_likelihood().detach()))


def test_only_derivatives_and_per_row_dims():
    gp = DerivativeGP(SE([0.5, 0.7]), noise=1e-2, derivative_noise=1e-2)
    gp.set_observations(np.zeros((0, 2)), np.zeros(0), dX=A, dy=np.arange(6.0), dims=[0, 1, 0, 1, 0, 1])
    assert gp.X is not None and gp.X.shape == (6, 3)
    p = gp.predict_at(A[:2], [0, 1])
    assert p.mean.shape == (2,)


def test_gradient_matches_finite_differences():
    gp = _gp()
    params = gp.parameters()
    assert gp.derivative_noise in params
    theta = np.concatenate([p.get_raw() for p in params])
    grad = torch.autograd.grad(gp.log_marginal_likelihood(), [p.raw for p in params])
    grad = np.concatenate([g.numpy().reshape(-1) for g in grad])

    def f(t):
        i = 0
        for p in params:
            p.set_raw(t[i:i + p.size])
            i += p.size
        with torch.no_grad():
            return float(gp.log_marginal_likelihood())

    h = 1e-6
    fd = np.array([(f(theta + h * e) - f(theta - h * e)) / (2 * h) for e in np.eye(theta.size)])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5)


def test_replicated_value_and_derivative_observations_are_exact():
    xr, yr = np.tile(x, (3, 1)), np.tile(y, 3) + 0.01 * rng.normal(size=9)
    dxr, dyr = np.tile(dx, (4, 1)), np.tile(dy, 4) + 0.1 * rng.normal(size=12)
    out = {}
    for rep in ("auto", "off"):
        gp = DerivativeGP(Matern(2.5, 0.3, 1.0), noise=1e-3, derivative_noise=1e-2, replication=rep)
        gp.set_observations(xr, yr, dX=dxr, dy=dyr)
        assert (gp.replicates is not None) == (rep == "auto")
        out[rep] = (float(gp.log_marginal_likelihood().detach()), gp.predict_at(xs, 0))
    assert out["auto"][0] == pytest.approx(out["off"][0], rel=1e-10)
    np.testing.assert_allclose(out["auto"][1].mean, out["off"][1].mean, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(out["auto"][1].var, out["off"][1].var, rtol=1e-8, atol=1e-9)


def test_bad_inputs():
    gp = DerivativeGP(SE())
    with pytest.raises(ValueError, match="derivative dims"):
        gp.set_observations(x, y, dX=dx, dy=dy, dims=1)
    with pytest.raises(ValueError, match="shape"):
        gp.set_observations(x, y, dX=dx[:2], dy=dy)


def test_time_to_input_derivative():
    from lfdkit.gp.derivatives import time_to_input_derivative

    T = 2.5
    t = np.linspace(0.0, T, 201)
    s = t / T
    v = np.c_[np.cos(t), -np.sin(t)]  # d/dt of (sin t, cos t)
    np.testing.assert_allclose(time_to_input_derivative(v, t, s), T * v, rtol=1e-12)
    u = s + 0.2 * np.sin(np.pi * s) / np.pi  # a monotone warp of the phase
    y = np.sin(t)
    np.testing.assert_allclose(time_to_input_derivative(v[:, 0], t, u)[1:-1], np.gradient(y, u)[1:-1], rtol=1e-3, atol=2e-4)
    with pytest.raises(ValueError, match="increasing"):
        time_to_input_derivative(v, t, np.r_[s[:100], s[99:-1]])


def test_joint_value_derivative_prediction_matches_full_covariance():
    gp = _gp()
    j = gp.predict_value_and_derivative(xs, 0)
    full = gp.predict(np.r_[augment(xs, VALUE), augment(xs, 0)], full_cov=True)
    n = xs.shape[0]
    np.testing.assert_allclose(j["mean"], np.c_[full.mean[:n], full.mean[n:]], atol=1e-12)
    np.testing.assert_allclose(j["cov"][:, 0, 1], np.diag(full.cov[:n, n:]), atol=1e-12)
    np.testing.assert_allclose(j["cov"][:, 1, 1], np.diag(full.cov[n:, n:]), atol=1e-10)
    np.testing.assert_allclose(j["cov"][:, 0, 0], full.var[:n], atol=1e-12)


def test_gradient_with_replicates_matches_finite_differences():
    gp = DerivativeGP(Matern(2.5, 0.3, 1.0), noise=1e-2, derivative_noise=1e-1)
    gp.set_observations(np.tile(x, (3, 1)), np.tile(y, 3) + 0.01 * np.arange(9), dX=np.tile(dx, (2, 1)),
                        dy=np.tile(dy, 2) + 0.1 * np.arange(6))
    assert gp.replicates is not None
    params = gp.parameters()
    theta = np.concatenate([p.get_raw() for p in params])
    grad = np.concatenate([g.numpy().reshape(-1) for g in torch.autograd.grad(gp.log_marginal_likelihood(), [p.raw for p in params])])

    def f(t):
        i = 0
        for p in params:
            p.set_raw(t[i:i + p.size])
            i += p.size
        with torch.no_grad():
            return float(gp.log_marginal_likelihood())

    h = 1e-6
    fd = np.array([(f(theta + h * e) - f(theta - h * e)) / (2 * h) for e in np.eye(theta.size)])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5)
