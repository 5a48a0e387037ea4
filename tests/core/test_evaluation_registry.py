"""Protocols and metrics are registered kinds (lfdkit.builtins.protocols, lfdkit.builtins.metrics,
lfdkit.evaluation): the built-ins come through the hooks and score exactly what the metric
functions of lfdkit.metrics give (so task files keep their figures bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from lfdkit import metrics as M
from lfdkit.contracts import EvaluationProtocol, Metric
from lfdkit.evaluation import metric, protocols, score, score_per_output
from lfdkit.plugins import collect, make_plugin_manager


def test_builtin_protocols_and_metrics_come_through_the_hooks() -> None:
    reg = collect(make_plugin_manager(autoload=False))
    assert reg.names("protocol") == ["leave_one_out", "online_adaptation", "train_test"]
    assert set(reg.names("metric")) == set(M.METRICS)
    assert reg.get("protocol", "train_test").plugin == "lfdkit.builtins.protocols"
    assert reg.get("metric", "rmse").plugin == "lfdkit.builtins.metrics"
    assert all(isinstance(p, EvaluationProtocol) for p in protocols().values())
    assert protocols()["train_test"].uses >= {"test", "test_fraction", "stratify", "metrics"}
    assert "test" not in protocols()["leave_one_out"].uses
    assert protocols()["online_adaptation"].options.model_fields.keys() == {"step", "via_variance", "max_obs"}


class _Gauss:
    def __init__(self, mean, var):
        self.mean, self.var = mean, var


class _StudentT(_Gauss):
    dof = 4.0

    def logpdf(self, y):
        return stats.t.logpdf(y, self.dof, loc=self.mean, scale=np.sqrt(self.var))

    def interval(self, level):
        h = stats.t.ppf(0.5 + level / 2, self.dof) * np.sqrt(self.var)
        return self.mean - h, self.mean + h


@pytest.mark.parametrize("name", sorted(M.METRICS))
def test_registered_builtin_metrics_equal_the_metric_functions_bit_for_bit(name: str) -> None:
    rng = np.random.default_rng(3)
    Y = rng.normal(size=(50, 3)) * [1.0, 10.0, 0.1]
    pred = _Gauss(Y + rng.normal(size=Y.shape) * 0.3, rng.uniform(0.05, 0.5, size=Y.shape))
    assert isinstance(metric(name), Metric)
    assert score(name, Y, pred) == float(M.METRICS[name](Y, pred.mean, pred.var))
    assert np.array_equal(score_per_output(name, Y, pred), M.PER_OUTPUT[name](Y, pred.mean, pred.var))


def test_a_prediction_with_its_own_distribution_is_scored_with_it() -> None:
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(40, 2))
    pred = _StudentT(Y + 0.5 * rng.normal(size=Y.shape), np.full(Y.shape, 0.2))
    assert score("nlpd", Y, pred) == float(-np.mean(pred.logpdf(Y)))
    lo, hi = pred.interval(0.95)
    assert score("coverage95", Y, pred) == float(np.mean((Y >= lo) & (Y <= hi)))
    assert score("nlpd", Y, pred) != score("nlpd", Y, _Gauss(pred.mean, pred.var))  # not the Gaussian one
    assert score("rmse", Y, pred) == M.rmse(Y, pred.mean, pred.var)


def test_an_unknown_metric_is_a_spec_error_listing_the_installed() -> None:
    from lfdkit.errors import SpecError

    with pytest.raises(SpecError, match="unknown metric type 'rmsee'.*did you mean 'rmse'"):
        metric("rmsee")


def test_a_metric_returning_one_value_too_few_per_output_is_refused() -> None:
    from lfdkit.errors import NumericalError
    from lfdkit.registry import get_registry

    class Short(Metric):
        name = "short"

        def score(self, y, p):
            return 0.0

        def per_output(self, y, p):
            return np.zeros(1)

    entries = get_registry().entries["metric"]
    from lfdkit.registry import Entry

    entries["short"] = Entry("metric", "short", Short, "test", "test-pkg", "1", component=Short())
    try:
        Y = np.zeros((3, 2))
        assert score("short", Y, _Gauss(Y, np.ones_like(Y))) == 0.0
        with pytest.raises(NumericalError, match="not one value per output"):
            score_per_output("short", Y, _Gauss(Y, np.ones_like(Y)))
    finally:
        del entries["short"]
