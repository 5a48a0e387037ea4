"""Periodic kernel (3.46): what the code computes is what its docstrings state."""

import numpy as np

import lfdkit.gp.kernels.periodic as periodic
from lfdkit.gp.kernels import Periodic


def _one_dim(x1, x2, lengthscale, period, variance):
    """Thesis (3.46) on one column: variance exp(-2 sin^2(pi |x - x'| / p) / l^2)."""
    s = np.sin(np.pi * np.abs(x1[:, None] - x2[None, :]) / period)
    return variance * np.exp(-2 * s**2 / lengthscale**2)


def test_one_column_is_3_46_and_several_are_the_product_of_one_dim_kernels():
    rng = np.random.default_rng(0)
    X1, X2 = rng.uniform(0, 3, (8, 2)), rng.uniform(0, 3, (6, 2))
    k = Periodic(0.7, 1.3, 1.9)
    np.testing.assert_allclose(Periodic(0.7, 1.3, 1.9)(X1[:, :1], X2[:, :1]), _one_dim(X1[:, 0], X2[:, 0], 0.7, 1.3, 1.9),
                               rtol=1e-12)
    prod = _one_dim(X1[:, 0], X2[:, 0], 0.7, 1.3, 1.9) * _one_dim(X1[:, 1], X2[:, 1], 0.7, 1.3, 1.0)
    np.testing.assert_allclose(k(X1, X2), prod, rtol=1e-12)
    # not the Euclidean-distance form sin^2(pi |x - x'| / p) for d > 1
    r = np.linalg.norm(X1[:, None] - X2[None], axis=-1)
    euclid = 1.9 * np.exp(-2 * np.sin(np.pi * r / 1.3) ** 2 / 0.7**2)
    assert np.abs(k(X1, X2) - euclid).max() > 1e-2


def test_docstrings_state_the_per_column_sum():
    formula = "sum_d sin^2(pi (x_d - x'_d) / period)"
    for doc in (periodic.__doc__, Periodic.__doc__):
        assert formula in doc and "(3.46)" in doc
    assert "product" in Periodic.__doc__ and "|x - x'|" not in Periodic.__doc__
