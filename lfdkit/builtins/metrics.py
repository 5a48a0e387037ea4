"""Built-in metrics (kind ``metric``), registered through ``lfdkit_register_metrics`` exactly as a
plugin's would be: thin :class:`~lfdkit.contracts.Metric` objects over the numerics of
:mod:`lfdkit.metrics` (``rmse``, ``mse``, ``r2``, ``nlpd``, ``coverage95``, ``mspe``; see its
table for the definitions)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lfdkit import hookimpl
from lfdkit.contracts import Metric, PredictiveDistribution


class GaussianMetric(Metric):
    """A metric of the Gaussian marginals ``N(mean, var)`` of a prediction: ``fn(y_true, mean,
    var) -> float`` and ``per_output_fn(...) -> (m,)`` from :mod:`lfdkit.metrics`."""

    def __init__(self, name: str, unit: str, fn: Callable[..., float],
                 per_output_fn: Callable[..., np.ndarray], doc: str):
        self.name = name
        self.unit = unit
        self._fn = fn
        self._per_output = per_output_fn
        self.__doc__ = doc

    def score(self, y_true: np.ndarray, prediction: Any) -> float:
        return float(self._fn(y_true, prediction.mean, prediction.var))

    def per_output(self, y_true: np.ndarray, prediction: Any) -> np.ndarray:
        return np.asarray(self._per_output(y_true, prediction.mean, prediction.var), dtype=np.float64)


class NLPD(GaussianMetric):
    """Negative log predictive density, nats per point and output; with the prediction's own
    distribution where it has one (:class:`~lfdkit.contracts.PredictiveDistribution`, e.g. a
    Student-t predictive), else of ``N(mean, var)``."""

    def score(self, y_true: np.ndarray, prediction: Any) -> float:
        if isinstance(prediction, PredictiveDistribution):
            return float(-np.mean(prediction.logpdf(y_true)))
        return super().score(y_true, prediction)

    def per_output(self, y_true: np.ndarray, prediction: Any) -> np.ndarray:
        if isinstance(prediction, PredictiveDistribution):
            logpdf = np.asarray(prediction.logpdf(y_true), dtype=np.float64).reshape(np.shape(y_true))
            return -np.mean(logpdf, axis=0)
        return super().per_output(y_true, prediction)


class Coverage95(GaussianMetric):
    """Fraction of true values inside the central 95% predictive interval: the prediction's own
    interval where it has one (:class:`~lfdkit.contracts.PredictiveDistribution`), else
    ``mean +- 1.96 sqrt(var)``."""

    def score(self, y_true: np.ndarray, prediction: Any) -> float:
        if isinstance(prediction, PredictiveDistribution):
            lo, hi = self._interval(prediction)
            return float(np.mean((y_true >= lo) & (y_true <= hi)))
        return super().score(y_true, prediction)

    def per_output(self, y_true: np.ndarray, prediction: Any) -> np.ndarray:
        if isinstance(prediction, PredictiveDistribution):
            lo, hi = self._interval(prediction)
            return np.mean((y_true >= lo) & (y_true <= hi), axis=0).astype(np.float64)
        return super().per_output(y_true, prediction)

    @staticmethod
    def _interval(prediction: Any) -> tuple[np.ndarray, np.ndarray]:
        from lfdkit.errors import NumericalError

        lo, hi = prediction.interval(0.95)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise NumericalError("metric coverage95: the predictive interval holds NaN or inf")
        return lo, hi


def builtin_metrics() -> list[Metric]:
    """The built-in metric objects."""
    from lfdkit import metrics as m

    def doc(fn: Callable[..., Any]) -> str:
        return (fn.__doc__ or "").strip()

    found = [
        GaussianMetric("rmse", "{u}", m.rmse, m.PER_OUTPUT["rmse"], doc(m.rmse)),
        GaussianMetric("mse", "{u}^2", m.mse, m.PER_OUTPUT["mse"], doc(m.mse)),
        GaussianMetric("r2", "1", m.r2, m.PER_OUTPUT["r2"], doc(m.r2)),
        NLPD("nlpd", "nats (density per {u})", m.nlpd, m.PER_OUTPUT["nlpd"], NLPD.__doc__ or ""),
        Coverage95("coverage95", "1", m.coverage95, m.PER_OUTPUT["coverage95"], Coverage95.__doc__ or ""),
        GaussianMetric("mspe", "{u}^2", m.mspe, m.PER_OUTPUT["mspe"], doc(m.mspe)),
    ]
    for metric in found:  # lfdkit.contracts.Metric: which value is best, and what is scored
        metric.goal = {"r2": "max", "coverage95": 0.95}.get(metric.name, "min")
        metric.needs_variance = metric.name in ("nlpd", "coverage95")
    return found


@hookimpl
def lfdkit_register_metrics() -> list[Metric]:
    return builtin_metrics()
