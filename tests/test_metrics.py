"""Tests of lfdkit.metrics against independent references (scipy, scikit-learn, closed forms)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from sklearn.metrics import mean_squared_error, r2_score

from lfdkit import metrics as M
from lfdkit.errors import NumericalError


@pytest.fixture
def data():
    rng = np.random.default_rng(3)
    n, m = 200, 3
    y = rng.normal(size=(n, m)) * [1.0, 10.0, 0.1]
    mu = y + rng.normal(size=(n, m)) * [0.3, 2.0, 0.05]
    var = rng.uniform(0.05, 2.0, size=(n, m)) * np.array([1.0, 10.0, 0.1]) ** 2
    return y, mu, var


def test_rmse_mse(data):
    y, mu, var = data
    assert M.mse(y, mu, var) == pytest.approx(mean_squared_error(y.ravel(), mu.ravel()), rel=1e-12)
    assert M.rmse(y, mu, var) == pytest.approx(np.sqrt(mean_squared_error(y, mu)), rel=1e-12)
    np.testing.assert_allclose(M.rmse_per_output(y, mu),
                               np.sqrt(mean_squared_error(y, mu, multioutput="raw_values")))


def test_r2_matches_sklearn(data):
    y, mu, var = data
    assert M.r2(y, mu, var) == pytest.approx(r2_score(y, mu), rel=1e-12)
    np.testing.assert_allclose(M.r2_per_output(y, mu), r2_score(y, mu, multioutput="raw_values"))
    const = np.ones((5, 2))
    pred = const.copy()
    pred[0, 1] = 2.0
    np.testing.assert_array_equal(M.r2_per_output(const, pred),
                                  r2_score(const, pred, multioutput="raw_values"))
    assert M.r2(y[:, 0], y[:, 0], var[:, 0]) == 1.0  # 1-D input works


def test_nlpd_is_mean_negative_normal_logpdf(data):
    y, mu, var = data
    ref = -stats.norm.logpdf(y, loc=mu, scale=np.sqrt(var))
    np.testing.assert_allclose(M.nlpd_pointwise(y, mu, var), ref, rtol=1e-12)
    assert M.nlpd(y, mu, var) == pytest.approx(ref.mean(), rel=1e-12)
    np.testing.assert_allclose(M.nlpd_per_output(y, mu, var), ref.mean(axis=0), rtol=1e-12)
    # closed form at the mean with unit variance: 0.5 log(2 pi)
    assert M.nlpd(np.zeros((3, 1)), np.zeros((3, 1)), np.ones((3, 1))) == pytest.approx(
        0.5 * np.log(2 * np.pi))


def test_coverage():
    y = np.zeros((4, 1))
    mu = np.array([[0.0], [1.9], [1.97], [-3.0]])
    assert M.coverage95(y, mu, np.ones((4, 1))) == 0.5
    # calibrated Gaussian predictive covers about 95% (binomial sd ~ 0.0022 at n = 10000)
    rng = np.random.default_rng(0)
    mu, sd = rng.normal(size=(10000, 2)), rng.uniform(0.5, 2, size=(10000, 2))
    y = mu + sd * rng.normal(size=mu.shape)
    assert abs(M.coverage95(y, mu, sd**2) - 0.95) < 0.01
    np.testing.assert_allclose(M.coverage95_per_output(y, mu, sd**2), 0.95, atol=0.015)


def test_mspe_is_bias_squared_plus_variance(data):
    y, mu, var = data
    assert M.mspe(y, mu, var) == pytest.approx(np.mean((mu - y) ** 2 + var), rel=1e-12)
    np.testing.assert_allclose(M.mspe_pointwise(y, mu, var), np.mean((mu - y) ** 2 + var, axis=1))
    np.testing.assert_allclose(M.mspe_per_output(y, mu, var), np.mean((mu - y) ** 2 + var, axis=0))
    # the MSPE of a Monte-Carlo predictive sample equals E[(f - y)^2] with f ~ N(mu, var)
    rng = np.random.default_rng(1)
    f = mu[:5, :1] + np.sqrt(var[:5, :1]) * rng.normal(size=(5, 200000))
    np.testing.assert_allclose(np.mean((f - y[:5, :1]) ** 2, axis=1),
                               M.mspe_pointwise(y[:5, :1], mu[:5, :1], var[:5, :1]), rtol=0.02)


def test_table_and_evaluate(data):
    y, mu, var = data
    assert {"rmse", "r2", "nlpd", "coverage95", "mspe"} <= set(M.METRICS)
    out = M.evaluate(["rmse", "r2", "nlpd", "coverage95"], y, mu, var)
    assert all(isinstance(v, float) for v in out.values())
    for name, f in M.PER_OUTPUT.items():
        assert f(y, mu, var).shape == (3,)
    with pytest.raises(KeyError, match="known"):
        M.evaluate(["nope"], y, mu, var)


def test_bad_inputs(data):
    y, mu, var = data
    with pytest.raises(ValueError, match="must both be"):
        M.rmse(y, mu[:, :2], var)
    with pytest.raises(ValueError, match="shape"):
        M.nlpd(y, mu, var[:10])
    with pytest.raises(NumericalError):
        M.nlpd(y, mu, np.zeros_like(var))
    bad = mu.copy()
    bad[0, 0] = np.nan
    with pytest.raises(NumericalError, match="NaN"):
        M.rmse(y, bad, var)
    with pytest.raises(NumericalError, match="negative"):
        M.coverage95(y, mu, -var)


def test_student_t_metrics_match_scipy(data):
    y, mu, var = data
    dof = np.linspace(3, 30, y.shape[0])[:, None]
    scale = np.sqrt(var * (dof - 2) / dof)
    ref = -stats.t.logpdf(y, df=dof, loc=mu, scale=scale)
    np.testing.assert_allclose(M.nlpd_student_t_pointwise(y, mu, var, dof), ref, rtol=1e-10)
    assert M.nlpd_student_t(y, mu, var, 1e7) == pytest.approx(M.nlpd(y, mu, var), rel=1e-5)
    lo, hi = stats.t.interval(0.95, dof, loc=mu, scale=scale)
    assert M.coverage95_student_t(y, mu, var, dof) == pytest.approx(np.mean((y >= lo) & (y <= hi)))
    with pytest.raises(NumericalError, match="> 2"):
        M.nlpd_student_t(y, mu, var, 2.0)


@pytest.mark.parametrize("k", [1e-300, 1e-160, 1e-16, 1e150])
def test_r2_and_rmse_do_not_depend_on_the_units(data, k):
    """Issue 12: at 1e-300 the squares underflowed, SSE = SST = 0 scored r2 = 1.0 and rmse 0 for
    predictions that were far off."""
    y, mu, _ = data
    assert M.r2(k * y, k * mu) == pytest.approx(M.r2(y, mu), abs=1e-12)
    np.testing.assert_allclose(M.r2_per_output(k * y, k * mu), M.r2_per_output(y, mu), atol=1e-12)
    assert M.rmse(k * y, k * mu) == pytest.approx(k * M.rmse(y, mu), rel=1e-12)
    np.testing.assert_allclose(M.rmse_per_output(k * y, k * mu), k * M.rmse_per_output(y, mu), rtol=1e-12)


def test_a_tiny_bad_prediction_is_not_a_perfect_fit():
    y = np.linspace(1.0, 2.0, 10) * 1e-300
    assert M.r2(y, np.zeros(10)) < 0 and M.rmse(y, np.zeros(10)) > 1e-300
    assert M.r2(np.full(4, 1e-300), np.zeros(4)) == 0.0  # a constant output, not predicted


def test_metric_units_per_output_and_of_aggregates() -> None:
    assert M.metric_unit("rmse", "m") == "m" and M.metric_unit("mse", "rad") == "rad^2"
    assert M.metric_unit("mspe", "mm") == "mm^2" and M.metric_unit("r2", "m") == "1"
    assert M.metric_unit("coverage95", None) == "1" and M.metric_unit("rmse", None) is None
    assert M.metric_unit("nlpd", "m") == "nats (density per m)"
    assert M.aggregate_unit("rmse", {"x": "m", "y": "m"}) == "m"
    assert M.aggregate_unit("r2", {"x": "m", "theta": "rad"}) == "1"  # dimensionless either way
    assert M.aggregate_unit("rmse", {"x": "m", "theta": "rad"}) == \
        "mixed: x: m, theta: rad (mean over outputs of different units)"
    assert M.aggregate_unit("mse", {"x": "m", "theta": None}).startswith("mixed: x: m^2, theta: unknown")
    assert M.aggregate_unit("rmse", {"x": None}) == "unknown (the outputs have no units)"
