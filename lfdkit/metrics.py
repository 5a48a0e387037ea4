"""Metrics of a Gaussian predictive distribution against true values (numerics only).

Every metric takes ``y_true``, ``mean`` and ``var``, each of shape ``(n, m)`` (``n`` test
points, ``m`` outputs; a 1-D ``(n,)`` array is read as ``(n, 1)``), in the units of the data
(``var`` in units squared), and returns one float. The predictive at point ``i`` and output
``j`` is ``N(mean[i, j], var[i, j])`` (marginals; correlations between outputs are ignored).

=============  =====================================================================
``rmse``       ``sqrt(mean_ij (y - mu)^2)`` over all points and outputs (data units)
``mse``        ``mean_ij (y - mu)^2``
``r2``         mean over outputs of ``R2_j = 1 - SSE_j / SST_j`` (SST about the mean
               of ``y_true[:, j]``); scikit-learn's ``r2_score`` default
               (``multioutput="uniform_average"``), including its convention for a
               constant output (1 if predicted exactly, else 0)
``nlpd``       mean_ij of ``0.5 log(2 pi var) + (y - mu)^2 / (2 var)``, nats per point
               and coordinate
``coverage95`` fraction of ``(i, j)`` with ``|y - mu| <= 1.96 sqrt(var)``
``mspe``       thesis (6.114): ``E[eps^2] = (E[pi(x*)] - pi_true(x*))^2 + V[pi(x*)]``,
               i.e. mean_ij of ``(mu - y)^2 + var`` (data units squared)
=============  =====================================================================

The aggregates above average over outputs: where the outputs have different units (x, y in m,
theta in rad) the aggregate mixes them, which :func:`aggregate_unit` says; :func:`metric_unit`
gives the unit of a metric of one output (``rmse``: the output's unit, ``mse``/``mspe``: its
square, ``r2``/``coverage95``: ``1``, ``nlpd``: nats of a density per output unit).

:data:`METRICS` maps these names to the functions (registered as the built-in ``metric``
components by :mod:`lfdkit.builtins.metrics`, which a task's ``evaluate.metrics`` names);
:data:`PER_OUTPUT` gives the ``(m,)`` versions, and :func:`mspe_pointwise` the ``(n,)`` MSPE
along a trajectory. For a Student-t predictive (variance ``var``, degrees of freedom ``dof``)
:func:`nlpd_student_t` and :func:`coverage95_student_t` take ``dof`` as a fourth argument.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np

from lfdkit.errors import NumericalError

#: Signature of a metric: ``(y_true (n, m), mean (n, m), var (n, m)) -> float``.
Metric = Callable[[np.ndarray, np.ndarray, np.ndarray], float]

#: The z value of a central 95% normal interval, as used by ``coverage95``.
Z95 = 1.96


def _prepare(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None,
             need_var: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Arrays as float64 ``(n, m)``; shapes must agree; values finite; ``var >= 0``."""
    y = np.asarray(y_true, dtype=np.float64)
    mu = np.asarray(mean, dtype=np.float64)
    y = y[:, None] if y.ndim == 1 else y
    mu = mu[:, None] if mu.ndim == 1 else mu
    if y.ndim != 2 or y.shape != mu.shape:
        raise ValueError(f"y_true {np.shape(y_true)} and mean {np.shape(mean)} must both be (n, m)")
    if y.shape[0] == 0:
        raise ValueError("metrics need at least one test point")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(mu))):
        raise NumericalError("metrics: y_true or the predictive mean holds NaN or inf")
    v = None
    if var is not None:
        v = np.asarray(var, dtype=np.float64)
        v = v[:, None] if v.ndim == 1 else v
        if v.shape != y.shape:
            raise ValueError(f"var {np.shape(var)} must have the shape of y_true {y.shape}")
        if not np.all(np.isfinite(v)) or np.any(v < 0):
            raise NumericalError("metrics: the predictive variance is negative, NaN or inf")
    elif need_var:
        raise ValueError("this metric needs the predictive variance")
    return y, mu, v


def _pow2_above(a: np.ndarray, axis: int | None) -> np.ndarray:
    """A power of two >= max |a| (along ``axis``; 1 where that is 0): dividing by it is exact, so
    squares of the quotient neither underflow nor overflow whatever the units of ``a``."""
    from lfdkit.gp.scaling import pow2_at_least

    return pow2_at_least(np.max(np.abs(a), axis=axis))


def rmse_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None) -> np.ndarray:
    """``(m,)`` root mean squared error of each output (scale-safe: the errors are divided by a
    power of two near their magnitude before squaring, so errors of 1e-300 give 1e-300, not 0)."""
    y, mu, _ = _prepare(y_true, mean, var)
    d = y - mu
    p = _pow2_above(d, 0)
    return np.sqrt(np.mean((d / p) ** 2, axis=0)) * p


def rmse(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None) -> float:
    """Root mean squared error over all points and outputs (data units, scale-safe as
    :func:`rmse_per_output`); ``var`` is unused."""
    y, mu, _ = _prepare(y_true, mean, var)
    d = y - mu
    p = float(_pow2_above(d, None))
    return float(np.sqrt(np.mean((d / p) ** 2)) * p)


def mse(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None) -> float:
    """Mean squared error over all points and outputs (data units squared)."""
    y, mu, _ = _prepare(y_true, mean, var)
    return float(np.mean((y - mu) ** 2))


def r2_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None) -> np.ndarray:
    """``(m,)`` coefficient of determination ``1 - SSE_j / SST_j`` of each output.

    A constant output (``SST_j = 0``) scores 1 if predicted exactly and 0 otherwise
    (scikit-learn's ``force_finite`` convention). Scale-invariant: ``y_true`` and ``mean`` of
    each output are divided by the same power of two near their magnitude first, so data of
    1e-300 are scored like data of 1 (their squares would underflow to 0 and score 1).
    """
    y, mu, _ = _prepare(y_true, mean, var)
    p = _pow2_above(np.concatenate([y, mu]), 0)
    y, mu = y / p, mu / p
    sse = np.sum((y - mu) ** 2, axis=0)
    sst = np.sum((y - y.mean(axis=0)) ** 2, axis=0)
    out = np.ones_like(sse)
    ok = sst > 0
    out[ok] = 1.0 - sse[ok] / sst[ok]
    out[~ok & (sse > 0)] = 0.0
    return out


def r2(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray | None = None) -> float:
    """Mean over outputs of the per-output R² (scikit-learn ``r2_score`` default)."""
    return float(np.mean(r2_per_output(y_true, mean, var)))


def nlpd_pointwise(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(n, m)`` negative log predictive density of each coordinate, in nats."""
    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    if np.any(v <= 0):
        raise NumericalError("nlpd: the predictive variance must be > 0 everywhere")
    return 0.5 * np.log(2.0 * math.pi * v) + (y - mu) ** 2 / (2.0 * v)


def nlpd_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(m,)`` mean NLPD of each output (nats per point)."""
    return nlpd_pointwise(y_true, mean, var).mean(axis=0)


def nlpd(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Mean NLPD over points and outputs, in nats per point and coordinate."""
    return float(nlpd_pointwise(y_true, mean, var).mean())


def coverage_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray,
                        z: float = Z95) -> np.ndarray:
    """``(m,)`` fraction of points with ``|y - mu| <= z sd`` in each output."""
    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    return np.mean(np.abs(y - mu) <= z * np.sqrt(v), axis=0)


def coverage(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray, z: float = Z95) -> float:
    """Fraction of coordinates with ``|y - mu| <= z sd`` (``z = 1.96``: 95% intervals)."""
    return float(np.mean(coverage_per_output(y_true, mean, var, z)))


def coverage95(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Fraction of true values inside ``mean ± 1.96 sd``, over points and coordinates."""
    return coverage(y_true, mean, var, Z95)


def coverage95_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(m,)`` :func:`coverage95` of each output."""
    return coverage_per_output(y_true, mean, var, Z95)


def mspe_pointwise(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(n,)`` thesis (6.114) ``(mu - y)^2 + var`` at each point, averaged over outputs."""
    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    return np.mean((mu - y) ** 2 + v, axis=1)


def mspe_per_output(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``(m,)`` mean over points of ``(mu - y)^2 + var`` for each output."""
    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    return np.mean((mu - y) ** 2 + v, axis=0)


def mspe(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    """Mean squared prediction error, thesis (6.114), over points and outputs."""
    return float(np.mean(mspe_pointwise(y_true, mean, var)))


def _student_scale2(var: np.ndarray, dof: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Squared scale ``var (nu - 2) / nu`` and ``nu`` broadcast to ``var``'s shape."""
    nu = np.broadcast_to(np.asarray(dof, dtype=np.float64), var.shape)
    if np.any(~(nu > 2)) or not np.all(np.isfinite(nu)):
        raise NumericalError("Student-t metrics need finite degrees of freedom > 2")
    return var * (nu - 2.0) / nu, nu


def nlpd_student_t_pointwise(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray,
                             dof: np.ndarray | float) -> np.ndarray:
    """``(n, m)`` NLPD (nats) of a Student-t predictive with variance ``var`` and ``dof > 2``.

    The scale is ``sqrt(var (dof - 2) / dof)``, so ``var`` is the predictive variance, as for the
    Gaussian metrics; ``dof`` is a number or an array broadcastable to ``(n, m)``. Tends to
    :func:`nlpd_pointwise` as ``dof -> inf``.
    """
    from scipy.special import gammaln

    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    if np.any(v <= 0):
        raise NumericalError("nlpd: the predictive variance must be > 0 everywhere")
    s2, nu = _student_scale2(v, dof)
    z2 = (y - mu) ** 2 / s2
    return (gammaln(nu / 2) - gammaln((nu + 1) / 2) + 0.5 * np.log(nu * math.pi * s2)
            + (nu + 1) / 2 * np.log1p(z2 / nu))


def nlpd_student_t(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray,
                   dof: np.ndarray | float) -> float:
    """Mean of :func:`nlpd_student_t_pointwise` over points and outputs (nats)."""
    return float(nlpd_student_t_pointwise(y_true, mean, var, dof).mean())


def coverage95_student_t(y_true: np.ndarray, mean: np.ndarray, var: np.ndarray,
                         dof: np.ndarray | float) -> float:
    """Fraction of coordinates inside the central 95% interval of the Student-t predictive."""
    from scipy.stats import t as student_t

    y, mu, v = _prepare(y_true, mean, var, need_var=True)
    assert v is not None
    s2, nu = _student_scale2(v, dof)
    q = student_t.ppf(0.975, nu)
    return float(np.mean(np.abs(y - mu) <= q * np.sqrt(s2)))


#: Metric name -> ``f(y_true (n, m), mean (n, m), var (n, m)) -> float``.
METRICS: dict[str, Metric] = {
    "rmse": rmse,
    "mse": mse,
    "r2": r2,
    "nlpd": nlpd,
    "coverage95": coverage95,
    "mspe": mspe,
}

#: Metric name -> ``f(y_true, mean, var) -> (m,)`` array, one value per output.
PER_OUTPUT: dict[str, Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]] = {
    "rmse": rmse_per_output,
    "mse": lambda y, mu, v: rmse_per_output(y, mu, v) ** 2,
    "r2": r2_per_output,
    "nlpd": nlpd_per_output,
    "coverage95": coverage95_per_output,
    "mspe": mspe_per_output,
}


#: How the unit of each metric follows from the unit ``u`` of the output it scores.
_UNIT_OF: dict[str, str] = {"rmse": "{u}", "mse": "{u}^2", "mspe": "{u}^2", "r2": "1",
                            "coverage95": "1", "nlpd": "nats (density per {u})"}


def unit_of(pattern: str | None, unit: str | None) -> str | None:
    """Unit of a metric whose unit pattern is ``pattern`` (``"{u}^2"``: ``{u}`` the output's unit;
    :attr:`lfdkit.contracts.Metric.unit`) for one output whose unit is ``unit`` (None: unknown)."""
    if pattern is None:
        return None
    if "{u}" in pattern and not unit:
        return None
    return pattern.replace("{u}", str(unit))


def metric_unit(name: str, unit: str | None) -> str | None:
    """Unit of the built-in metric ``name`` of one output whose unit is ``unit`` (None: unknown);
    None for a metric whose unit is not known here."""
    return unit_of(_UNIT_OF.get(name), unit)


def aggregate_unit_of(pattern: str | None, units: dict[str, str | None]) -> str | None:
    """Unit of the aggregate over outputs with ``units`` (output -> unit) of a metric whose unit
    pattern is ``pattern`` (:func:`unit_of`).

    The unit itself when every output shares it (or the metric is dimensionless); otherwise
    ``"mixed: ..."`` listing each output's unit: such an aggregate averages quantities in
    different units and is not a physical quantity (read the per-output values).
    """
    per = {out: unit_of(pattern, u) for out, u in units.items()}
    distinct = set(per.values())
    if len(distinct) == 1:
        only = distinct.pop()
        return only if only is not None else "unknown (the outputs have no units)"
    listed = ", ".join(f"{out}: {u or 'unknown'}" for out, u in per.items())
    return f"mixed: {listed} (mean over outputs of different units)"


def aggregate_unit(name: str, units: dict[str, str | None]) -> str | None:
    """:func:`aggregate_unit_of` for the built-in metric ``name``."""
    return aggregate_unit_of(_UNIT_OF.get(name), units)


def evaluate(names: Iterable[str], y_true: np.ndarray, mean: np.ndarray,
             var: np.ndarray) -> dict[str, float]:
    """``{name: METRICS[name](y_true, mean, var)}`` for each name (KeyError lists the known)."""
    out = {}
    for name in names:
        if name not in METRICS:
            raise KeyError(f"unknown metric {name!r}; known: {', '.join(sorted(METRICS))}")
        out[name] = METRICS[name](y_true, mean, var)
    return out


__all__ = ["METRICS", "PER_OUTPUT", "Metric", "Z95", "aggregate_unit", "aggregate_unit_of", "unit_of", "coverage", "coverage95",
           "coverage95_per_output", "coverage_per_output", "evaluate", "mse", "mspe",
           "metric_unit", "mspe_per_output", "mspe_pointwise", "nlpd", "nlpd_per_output", "nlpd_pointwise",
           "coverage95_student_t", "nlpd_student_t", "nlpd_student_t_pointwise",
           "r2", "r2_per_output", "rmse", "rmse_per_output"]
