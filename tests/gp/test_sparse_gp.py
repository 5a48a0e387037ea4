"""Sparse GP numerics (lfdkit.gp.sparse) against the exact GP (lfdkit.gp.exact)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lfdkit.gp import sparse as S
from lfdkit.gp.exact import log_marginal_likelihood, posterior
from lfdkit.gp.kernels.categorical import CompoundSymmetry
from lfdkit.gp.kernels.basic import White
from lfdkit.gp.kernels.combination import Product, Sum
from lfdkit.gp.kernels.se3 import SE3Stationary, example_poses
from lfdkit.gp.kernels.stationary import SE, Matern

pytestmark = pytest.mark.filterwarnings("ignore:Converting a tensor with requires_grad")


def _data(n: int = 40, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(-3, 3, (n, 2))
    y = np.sin(X[:, 0]) * np.cos(0.5 * X[:, 1]) + 0.1 * rng.standard_normal(n)
    return X, y


def _noise(n: int, hetero: bool) -> torch.Tensor:
    r = torch.full((n,), 0.05, dtype=torch.float64)
    if hetero:
        r = r + torch.linspace(0.0, 0.2, n, dtype=torch.float64)
    return r


@pytest.mark.parametrize("hetero", [False, True])
def test_bound_equals_exact_lml_when_inducing_inputs_are_the_training_inputs(hetero: bool) -> None:
    X, y = _data()
    k = Matern(nu=2.5, lengthscale=[1.2, 0.8], variance=1.5)
    r = _noise(X.shape[0], hetero)
    exact = float(log_marginal_likelihood(k, X, y, r).detach())
    F0 = float(S.collapsed_bound(k, torch.as_tensor(X), X, y, r, jitter=0.0))
    F = float(S.collapsed_bound(k, torch.as_tensor(X), X, y, r))  # default jitter: still a bound
    assert F0 == pytest.approx(exact, rel=1e-9, abs=1e-9)
    assert F == pytest.approx(exact, rel=1e-6)
    assert F <= exact + 1e-9


def test_bound_is_below_the_exact_lml_and_grows_with_nested_inducing_sets() -> None:
    X, y = _data(80, seed=1)
    k = SE(lengthscale=[0.7, 1.5], variance=2.0)
    r = _noise(X.shape[0], False)
    exact = float(log_marginal_likelihood(k, X, y, r).detach())
    order = np.random.default_rng(2).permutation(X.shape[0])
    values = [float(S.collapsed_bound(k, torch.as_tensor(X[order[:m]]), X, y, r, jitter=0.0)) for m in (3, 10, 30, 60)]
    assert all(v <= exact + 1e-9 for v in values)
    assert all(a <= b + 1e-8 for a, b in zip(values, values[1:]))  # more inducing points never lower it
    assert values[0] < exact - 1.0  # and a few are clearly worse: the check can fail


def test_predictive_equals_exact_when_inducing_inputs_are_the_training_inputs() -> None:
    X, y = _data()
    k = SE(lengthscale=[1.0, 1.3], variance=1.2)
    r = _noise(X.shape[0], True)
    post = S.sparse_posterior(k, torch.as_tensor(X), torch.as_tensor(X), torch.as_tensor(y),
                              lambda sl: r[sl], jitter=0.0, chunk=7)
    ref = posterior(k, X, y, r)
    Xs = np.random.default_rng(3).uniform(-3, 3, (9, 2))
    a, b = post.predict(Xs, full_cov=True), ref.predict(Xs, full_cov=True)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-9)
    np.testing.assert_allclose(a.var, b.var, atol=1e-9)
    np.testing.assert_allclose(a.cov, b.cov, atol=1e-9)
    c = post.predict(Xs, chunk=4)  # chunked diagonal path
    np.testing.assert_allclose(c.mean, b.mean, atol=1e-9)
    np.testing.assert_allclose(c.var, b.var, atol=1e-9)


@pytest.mark.parametrize("kernel", ["se", "se3"])
def test_two_pass_gradient_matches_autograd_of_the_whole_graph(kernel: str) -> None:
    rng = np.random.default_rng(4)
    if kernel == "se3":
        X = example_poses(50, rng)
        k: object = SE3Stationary(lengthscale=1.1, variance=1.3)
    else:
        X = rng.uniform(-2, 2, (50, 2))
        k = SE(lengthscale=[0.9, 1.4], variance=1.3)
    y = np.sin(X[:, 0]) + 0.1 * rng.standard_normal(50)
    noise = torch.tensor(np.log(0.05), dtype=torch.float64, requires_grad=True)
    nv = torch.linspace(0.0, 0.1, 50, dtype=torch.float64)
    Z = torch.as_tensor(X[:12]).clone().requires_grad_(True)
    raws = [p.raw for p in k.parameters()]  # type: ignore[attr-defined]
    leaves = raws + [noise, Z]
    F = S.collapsed_bound(k, Z, X, y, torch.exp(noise) + nv)  # type: ignore[arg-type]
    want = torch.autograd.grad(F, leaves)
    value, got = S.bound_and_gradient(k, Z, torch.as_tensor(X), torch.as_tensor(y),  # type: ignore[arg-type]
                                      lambda sl: torch.exp(noise) + nv[sl], leaves, chunk=11)
    assert value == pytest.approx(float(F), rel=1e-12)
    for w, g in zip(want, got):
        np.testing.assert_allclose(g.numpy(), w.numpy(), rtol=1e-7, atol=1e-9)


def test_no_n_by_n_matrix_is_formed() -> None:
    X, y = _data(300, seed=5)
    k = SE(lengthscale=[1.0, 1.0])
    shapes: list[tuple[int, int]] = []
    forward = k.forward

    def spy(A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
        shapes.append((A.shape[0], B.shape[0]))
        return forward(A, B)

    k.forward = spy  # type: ignore[method-assign]
    gp = S.SparseGP(k, 0.1, X[:20], chunk=50)
    gp.set_data(X, y)
    gp.value_and_grad(gp.theta())
    gp.fit_posterior()
    gp.predict(X)
    S.greedy_variance(k, X, 20, np.random.default_rng(0))
    assert shapes and max(a * b for a, b in shapes) <= 20 * 300  # k(Z, X_chunk), k(z, X): never 300 x 300
    assert all(not (a == 300 and b == 300) for a, b in shapes)


def test_greedy_variance_picks_distinct_rows_and_stops_at_the_distinct_inputs() -> None:
    rng = np.random.default_rng(6)
    base = rng.uniform(-2, 2, (7, 2))
    X = np.repeat(base, 5, axis=0)  # 7 distinct inputs, each 5 times
    k = SE(lengthscale=[0.5, 0.5])
    idx = S.greedy_variance(k, X, 20, rng)
    assert len(idx) == 7
    assert len({tuple(r) for r in X[idx]}) == 7
    far = np.vstack([np.zeros((30, 2)), [[10.0, 10.0]]])
    assert 30 in S.greedy_variance(k, far, 2, rng)  # the far point explains most variance


def test_frozen_columns_follow_nested_active_dims() -> None:
    k = Product([SE(lengthscale=1.0, active_dims=[0]), CompoundSymmetry(levels=3, active_dims=[2])])
    assert S.frozen_columns(k, 3).tolist() == [False, False, True]
    nested = Sum([SE(lengthscale=1.0, active_dims=[0]),
                  Product([SE(lengthscale=1.0, active_dims=[0]), CompoundSymmetry(levels=3, active_dims=[1])],
                          active_dims=[1, 3])])
    assert S.frozen_columns(nested, 4).tolist() == [False, False, False, True]


def test_optimize_raises_the_bound_and_stays_below_the_exact_lml() -> None:
    X, y = _data(120, seed=7)
    k = SE(lengthscale=[3.0, 3.0], variance=0.5)
    gp = S.SparseGP(k, 0.5, X[S.greedy_variance(k, X, 15, np.random.default_rng(0))])
    gp.set_data(X, y)
    before = gp.bound()
    res = gp.optimize(maxiter=60)
    after = gp.bound()
    assert after > before + 1.0
    assert res.lml == pytest.approx(after, rel=1e-9)  # no priors: the objective is the bound
    r = torch.full((120,), float(gp.noise.numpy()), dtype=torch.float64)
    assert after <= float(log_marginal_likelihood(gp.kernel, X, y, r)) + 1e-8


def test_white_kernel_and_zero_noise_are_refused() -> None:
    with pytest.raises(ValueError, match="White"):
        S.SparseGP(SE(lengthscale=1.0) + White(0.1), 0.1, np.zeros((2, 1)))
    X, y = _data(10)
    with pytest.raises(Exception, match="noise variance > 0"):
        S.collapsed_bound(SE(lengthscale=1.0), torch.as_tensor(X[:3]), X, y, torch.zeros(10, dtype=torch.float64))
