"""Products of kernels: only one factor's scale is identifiable (issue 10.6)."""

from __future__ import annotations

import numpy as np

import lfdkit
from lfdkit.gp.kernels.combination import Product, fix_redundant_scales
from lfdkit.gp.kernels.stationary import SE


def test_a_product_depends_on_the_product_of_the_scales_only():
    X = np.random.default_rng(0).normal(size=(5, 2))
    a = Product([SE(0.5, variance=2.0, active_dims=[0]), SE(0.7, variance=3.0, active_dims=[1])])
    b = Product([SE(0.5, variance=6.0, active_dims=[0]), SE(0.7, variance=1.0, active_dims=[1])])
    np.testing.assert_allclose(a(X), b(X), rtol=1e-12)


def test_fix_redundant_scales_keeps_one_scale_free():
    k = lfdkit.build("kernel", {"type": "product", "kernels": [
        {"type": "se", "active_dims": [0]}, {"type": "matern", "nu": 1.5, "active_dims": [1]},
        {"type": "compound_symmetry", "levels": 3, "active_dims": [2]}]})
    assert k.fixed_scales == [0, 1]  # the compound symmetry (two scale parameters) stays free
    free = {name for name, p in k.named_parameters() if not p.fixed}
    assert free == {"0.lengthscale", "1.lengthscale", "2.shared_variance", "2.category_variance"}
    # the spec says so and rebuilds to the same kernel
    again = lfdkit.build("kernel", k.to_spec())
    assert {n for n, p in again.named_parameters() if p.fixed} == {"0.variance", "1.variance"}
    # without a multi-parameter scale the first factor keeps its variance
    two = Product([SE(0.5, active_dims=[0]), SE(0.5, active_dims=[1])], scales="one")
    assert two.fixed_scales == [1] and not two.kernels[0].variance.fixed
    # scales: all, a scale fixed by the user, or one with a prior: nothing more is fixed
    assert lfdkit.build("kernel", {"type": "product", "scales": "all", "kernels": [
        {"type": "se", "active_dims": [0]}, {"type": "se", "active_dims": [1]}]}).fixed_scales == []
    assert lfdkit.build("kernel", {"type": "product", "kernels": [
        {"type": "se", "active_dims": [0]}, {"type": "se", "fixed": ["variance"], "active_dims": [1]}]}).fixed_scales == []
    prior = {"variance": {"type": "lognormal", "loc": 0.0, "scale": 1.0}}
    assert fix_redundant_scales([SE(0.5), lfdkit.build("kernel", {"type": "se", "priors": prior})]) == []
    # k1 * k2 in Python leaves every scale as it is
    assert not any(p.fixed for _, p in (SE(0.5) * SE(0.2)).named_parameters())
