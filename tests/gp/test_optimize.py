import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as skk

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels import SE
from lfdkit.gp.optimize import maximize


def test_reaches_sklearn_optimum_and_reports_convergence():
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 6, (60, 1))
    y = np.sin(X[:, 0]) + 0.2 * rng.normal(size=60)
    gp = ExactGP(SE(1.0, 1.0), 0.1)
    gp.set_data(X, y)
    res = maximize(gp.objective, gp.parameters(), restarts=2, seed=0)
    ref = GaussianProcessRegressor(
        skk.ConstantKernel(1.0) * skk.RBF(1.0) + skk.WhiteKernel(0.1), alpha=0.0, n_restarts_optimizer=2, random_state=0
    ).fit(X, y)
    assert res.success and res.starts == 3 and len(res.lml_starts) == 3 and res.nit > 0
    assert res.lml == pytest.approx(ref.log_marginal_likelihood_value_, abs=1e-6)
    assert float(gp.log_marginal_likelihood().detach()) == pytest.approx(res.lml, abs=1e-12)


def test_fixed_parameters_are_not_optimised_and_seed_is_reproducible():
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 6, (30, 1))
    y = np.cos(X[:, 0])
    results = []
    for _ in range(2):
        gp = ExactGP(SE(1.0, 2.0, fixed=["variance"]), 0.1)
        gp.set_data(X, y)
        assert len(gp.parameters()) == 2
        res = maximize(gp.objective, gp.parameters(), restarts=2, seed=7)
        assert float(gp.kernel.variance.numpy()) == 2.0
        results.append(res.lml_starts)
    assert results[0] == results[1]


def test_bounds_are_respected():
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 6, (30, 1))
    y = np.sin(3 * X[:, 0])
    gp = ExactGP(SE(1.0, 1.0, bounds={"lengthscale": (0.8, 5.0)}), 0.1)
    gp.set_data(X, y)
    maximize(gp.objective, gp.parameters())
    assert 0.8 - 1e-12 <= float(gp.kernel.lengthscale.numpy()) <= 5.0


def test_bound_hits_names_free_parameters_at_their_bounds():
    from lfdkit.gp.optimize import bound_hits
    from lfdkit.gp.params import Parameter

    at_hi = Parameter(0.283, bounds=(1e-5, 0.283))
    at_lo = Parameter([1e-5, 0.5], bounds=(1e-5, 1e5))
    inside = Parameter(0.28, bounds=(1e-5, 0.283))
    fixed = Parameter(1e5, fixed=True)
    hits = bound_hits([("ls", at_hi), ("v", at_lo), ("in", inside), ("f", fixed)])
    assert hits == [{"parameter": "ls", "value": pytest.approx(0.283), "bound": "upper", "limit": 0.283},
                    {"parameter": "v[0]", "value": pytest.approx(1e-5), "bound": "lower", "limit": 1e-5}]
