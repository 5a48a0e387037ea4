"""ANOVA composition (6.75) against brute-force sums over subsets."""

from itertools import combinations

import numpy as np
import pytest

import lfdkit
from lfdkit.gp.kernels import SE, Matern, Product, Sum
from lfdkit.gp.kernels.anova import Anova
from lfdkit.gp.kernels.categorical import CompoundSymmetry
from lfdkit.gp.kernels.integer import Cosine, IntegerKernel


def _kernels():
    return [SE(0.7, 1.3, active_dims=[0]), Matern(1.5, 0.4, 0.6, active_dims=[1]),
            SE(1.1, 0.9, active_dims=[2]), Matern(2.5, 2.0, 1.7, active_dims=[3])]


def _brute(ks, X, max_order):
    parts = [k(X) for k in ks]
    out = np.zeros_like(parts[0])
    for q in range(1, max_order + 1):
        for S in combinations(range(len(ks)), q):
            out += np.prod([parts[i] for i in S], axis=0)
    return out


@pytest.mark.parametrize("order", [1, 2, 3, 4, None])
def test_anova_is_sum_over_subsets(order):
    X = np.random.default_rng(0).standard_normal((9, 4))
    ks = _kernels()
    a = Anova(ks, max_order=order)
    np.testing.assert_allclose(a(X), _brute(ks, X, order or 4), rtol=1e-10)
    np.testing.assert_allclose(a.diag(X), np.diag(_brute(ks, X, order or 4)), rtol=1e-10)


def test_anova_of_two_is_sum_plus_product():
    X = np.random.default_rng(1).standard_normal((7, 4))
    k1, k2 = _kernels()[:2]
    np.testing.assert_allclose(Anova([k1, k2])(X), Sum([k1, k2])(X) + Product([k1, k2])(X), rtol=1e-12)
    np.testing.assert_allclose(Anova([k1, k2], max_order=1)(X), Sum([k1, k2])(X), rtol=1e-12)


def test_mixed_input_anova_as_in_letters():
    rng = np.random.default_rng(2)
    X = np.column_stack([rng.uniform(0, 1, 20), rng.integers(2, 7, 20), rng.integers(0, 4, 20)]).astype(float)
    kr = SE(0.2, active_dims=[0])
    kz = IntegerKernel(Cosine(2.0), "uniform", low=2, high=6, active_dims=[1])
    kk = CompoundSymmetry(4, active_dims=[2])
    a = Anova([kr, kz, kk])
    ref = (1 + kr(X)) * (1 + kz(X)) * (1 + kk(X)) - 1
    np.testing.assert_allclose(a(X), ref, rtol=1e-12)
    assert np.linalg.eigvalsh(a(X)).min() > -1e-10


def test_anova_spec_nesting():
    spec = {"type": "anova", "kernels": [
        {"type": "sum", "kernels": [{"type": "se", "active_dims": [0]}, {"type": "linear", "active_dims": [0]}]},
        {"type": "anova", "max_order": 1, "kernels": [{"type": "se", "active_dims": [1]}, {"type": "se", "active_dims": [2]}]},
    ]}
    k = lfdkit.build("kernel", spec)
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    X = np.random.default_rng(3).standard_normal((6, 3))
    s, inner = k.kernels
    np.testing.assert_allclose(k(X), (1 + s(X)) * (1 + inner(X)) - 1, rtol=1e-12)
    assert len(k.parameters()) == 2 + 1 + 2 + 2


# ---------------------------------------------------------------- weighted orders (additive GPs)
def _brute_weighted(ks, X, weights):
    parts = [k(X) for k in ks]
    out = np.zeros_like(parts[0])
    for q, w in enumerate(weights, start=1):
        for S in combinations(range(len(ks)), q):
            out += w * np.prod([parts[i] for i in S], axis=0)
    return out


@pytest.mark.parametrize("order", [2, None])
def test_weighted_anova_is_weighted_sum_over_subsets(order):
    X = np.random.default_rng(4).standard_normal((8, 4))
    ks = _kernels()
    w = [0.3, 1.7, 0.05, 2.5][: order or 4]
    a = Anova(ks, max_order=order, order_variances=w)
    np.testing.assert_allclose(a(X), _brute_weighted(ks, X, w), rtol=1e-10)
    np.testing.assert_allclose(a.diag(X), np.diag(_brute_weighted(ks, X, w)), rtol=1e-10)


def test_weighted_anova_limits_are_sum_and_product():
    X = np.random.default_rng(5).standard_normal((7, 4))
    ks = _kernels()[:3]
    tiny, free = 1e-300, {"bounds": {"order_variances": (0.0, 1e5)}}  # below the default lower bound 1e-5
    np.testing.assert_allclose(Anova(ks, order_variances=[1.0, tiny, tiny], **free)(X), Sum(ks)(X), rtol=1e-12)
    np.testing.assert_allclose(Anova(ks, order_variances=[tiny, tiny, 1.0], **free)(X), Product(ks)(X), rtol=1e-12)
    np.testing.assert_allclose(Anova(ks, order_variances=[1.0, 1.0, 1.0])(X), Anova(ks)(X), rtol=1e-12)


def test_elementary_symmetric_recursions_agree():
    from lfdkit.gp.kernels.anova import elementary_symmetric, elementary_symmetric_dp
    import torch

    parts = [torch.rand(5, 5, dtype=torch.float64) for _ in range(4)]
    for a, b in zip(elementary_symmetric(parts, 4), elementary_symmetric_dp(parts, 4)):
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)


def test_weighted_anova_gradient_and_contract():
    from lfdkit.testing.kernels import check_kernel

    k = Anova(_kernels()[:3], order_variances=[0.5, 1.0, 2.0])
    assert len(k.parameters()) == 1 + 2 + 2 + 2
    check_kernel(k)


def test_weighted_anova_spec_roundtrip_and_errors():
    spec = {"type": "anova", "order_variances": [0.5, 1.0], "max_order": 2,
            "bounds": {"order_variances": [1e-4, 10.0]},
            "kernels": [{"type": "se", "active_dims": [0]}, {"type": "se", "active_dims": [1]},
                        {"type": "se", "active_dims": [2]}]}
    k = lfdkit.build("kernel", spec)
    assert k.to_spec()["order_variances"] == [0.5, 1.0]
    assert lfdkit.build("kernel", k.to_spec()).to_spec() == k.to_spec()
    with pytest.raises(lfdkit.errors.SpecError, match="order_variances needs 2 values"):
        lfdkit.build("kernel", {**spec, "order_variances": [1.0, 1.0, 1.0]})
    with pytest.raises(lfdkit.errors.SpecError, match="only there when order_variances"):
        lfdkit.build("kernel", {k: v for k, v in spec.items() if k != "order_variances"})
