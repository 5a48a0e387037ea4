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


def test_periodic_and_linear_match_sklearn_in_1d():
    from lfdkit.gp.kernels import Linear, Periodic

    A, B = X1[:, :1], X2[:, :1]
    ref = skk.ConstantKernel(1.3) * skk.ExpSineSquared(0.7, 2.5)
    np.testing.assert_allclose(Periodic(0.7, 2.5, 1.3)(A, B), ref(A, B), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Linear(1.0, 0.4)(X1, X2), skk.DotProduct(np.sqrt(0.4))(X1, X2), rtol=1e-12)
    np.testing.assert_allclose(Linear(1.0, 0.4).diag(X1), skk.DotProduct(np.sqrt(0.4)).diag(X1), rtol=1e-12)


def test_white_and_constant():
    from lfdkit.gp.kernels import Constant, White

    np.testing.assert_allclose(White(0.3)(X1), 0.3 * np.eye(7))
    np.testing.assert_allclose(White(0.3)(X1, X2), 0.0)
    np.testing.assert_allclose(White(0.3).diag(X1), 0.3)
    np.testing.assert_allclose(Constant(2.0)(X1, X2), 2.0)


def test_softplus_transform_survives_spec_and_policy_save(tmp_path):
    import lfdkit

    k = lfdkit.build("kernel", {"type": "se", "lengthscale": 0.3, "transform": "softplus"})
    assert k.to_spec()["transform"] == "softplus"
    assert "transform" not in lfdkit.build("kernel", {"type": "se"}).to_spec()
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (30, 1))
    Y = np.sin(6 * X) + 0.05 * rng.standard_normal((30, 1))
    policy = lfdkit.build("policy", {"type": "gp", "kernel": k.to_spec(), "restarts": 0})
    policy.fit(X, Y)
    policy.save(tmp_path / "p")
    loaded = lfdkit.load_policy(tmp_path / "p")
    Xs = np.linspace(0, 1, 7)[:, None]
    np.testing.assert_array_equal(policy.predict(Xs).mean, loaded.predict(Xs).mean)
    assert loaded.gps[0].kernel.to_spec() == policy.gps[0].kernel.to_spec()
