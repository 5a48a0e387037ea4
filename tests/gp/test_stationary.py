import numpy as np
import pytest
from sklearn.gaussian_process import kernels as skk

from lfdkit.gp.kernels import SE, Matern, RationalQuadratic

rng = np.random.default_rng(1)
X1 = rng.normal(size=(7, 3))
X2 = rng.normal(size=(5, 3))

CASES = [
    (SE(0.7, 2.0), skk.ConstantKernel(2.0) * skk.RBF(0.7)),
    (SE([0.5, 1.0, 2.0], 1.5), skk.ConstantKernel(1.5) * skk.RBF([0.5, 1.0, 2.0])),
    (Matern(0.5, 0.8, 1.2), skk.ConstantKernel(1.2) * skk.Matern(0.8, nu=0.5)),
    (Matern(1.5, [0.8, 1.1, 0.4], 1.0), skk.ConstantKernel(1.0) * skk.Matern([0.8, 1.1, 0.4], nu=1.5)),
    (Matern(2.5, 1.3, 0.7), skk.ConstantKernel(0.7) * skk.Matern(1.3, nu=2.5)),
    (RationalQuadratic(0.9, 2.0, 1.1), skk.ConstantKernel(1.1) * skk.RationalQuadratic(0.9, 2.0)),
]


@pytest.mark.parametrize("ours,theirs", CASES, ids=lambda k: repr(k)[:30])
def test_matches_sklearn(ours, theirs):
    np.testing.assert_allclose(ours(X1, X2), theirs(X1, X2), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(ours.diag(X1), theirs.diag(X1), rtol=1e-13)


def test_ard_dimension_mismatch():
    with pytest.raises(ValueError, match="lengthscales"):
        SE([1.0, 2.0])(X1)


def test_active_dims_and_algebra():
    k1, k2 = SE(0.5, active_dims=[0]), Matern(2.5, 1.0, active_dims=[1, 2])
    s = k1 + k2 + SE(2.0)
    assert len(s.kernels) == 3  # flattened
    np.testing.assert_allclose(s(X1), SE(0.5)(X1[:, :1]) + Matern(2.5, 1.0)(X1[:, 1:]) + SE(2.0)(X1), rtol=1e-14)
    p = k1 * k2 * SE(2.0)
    assert len(p.kernels) == 3
    np.testing.assert_allclose(p.diag(X1), np.ones(7))
    assert s.to_spec()["type"] == "sum" and len(s.to_spec()["kernels"]) == 3
    assert len(s.parameters()) == 6


def test_matern_rejects_other_nu():
    with pytest.raises(ValueError):
        Matern(nu=2.0)
