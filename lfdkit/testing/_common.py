"""What the contract suites share: turning a spec (object, class or mapping) into a spec object,
small example data and a minimal point-mass policy."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lfdkit.data.demonstration import Demonstration


def as_spec(kind: str, spec: Any) -> Any:
    """``spec`` as a validated spec object of ``kind``: a spec object as it is, a spec class with
    its defaults, a mapping validated through the registry (``lfdkit.build``'s rules)."""
    from lfdkit.spec.base import ComponentSpec

    if isinstance(spec, ComponentSpec):
        assert spec.kind == kind, f"{type(spec).__name__} is a {spec.kind or '?'} spec, not a {kind} spec"
        return spec
    if isinstance(spec, type) and issubclass(spec, ComponentSpec):
        assert spec.kind == kind, f"{spec.__name__} is a {spec.kind or '?'} spec, not a {kind} spec"
        return spec()
    if isinstance(spec, Mapping):
        from lfdkit.spec.validate import validate_component

        return validate_component(kind, dict(spec))
    raise TypeError(f"expected a {kind} spec object, spec class or mapping, got {type(spec).__name__}")


def spec_label(spec: Any) -> str:
    """``kind 'type'`` of a spec object, for assertion messages."""
    return f"{spec.kind} {spec.type!r}"


def example_demonstrations(n_demos: int = 3, n: int = 25, seed: int = 0,
                           extra_channel: bool = True) -> list[Demonstration]:
    """``n_demos`` smooth 2-D demonstrations ``d0, d1, ...`` (channels ``x``, ``y`` in m, and ``z``
    when ``extra_channel``), each of a different duration and time warp of the same motion, with
    an attr ``demo`` (int). Sample counts differ (``n``, ``n + 3``, ...)."""
    rng = np.random.default_rng(seed)
    demos = []
    for k in range(n_demos):
        T = n + 3 * k
        duration = 2.0 * (1.0 + 0.2 * k)
        t = np.linspace(0.0, duration, T)
        u = t / duration
        s = u + 0.15 * (k % 2 * 2 - 1) * np.sin(np.pi * u) / np.pi  # a monotone warp of the phase
        channels = {"x": np.sin(2 * np.pi * s) + 0.01 * rng.standard_normal(T),
                    "y": np.cos(np.pi * s) + 0.01 * rng.standard_normal(T)}
        if extra_channel:
            channels["z"] = s ** 2
        demos.append(Demonstration(name=f"d{k}", t=t, channels=channels, attrs={"demo": k},
                                   units={"x": "m", "y": "m", "z": "m", "t": "s"}))
    return demos


def example_design(n_demos: int = 3, n: int = 15, m: int = 2, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``X (n_demos * n, 1)`` phases (the same grid in each demonstration: replicated inputs) and
    ``Y (n_demos * n, m)`` smooth outputs with small noise, float64."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, n)
    X = np.tile(s, n_demos)[:, None]
    cols = [np.sin(2 * np.pi * X[:, 0] + j) + 0.3 * j for j in range(m)]
    Y = np.column_stack(cols) + 0.02 * rng.standard_normal((X.shape[0], m))
    return X, Y


class PointMassPolicy:
    """A minimal fitted policy for contract tests: a point moving on a straight line from
    ``start`` to ``goal`` (one value per output, output units) as the phase input (first column,
    in [0, 1]) goes from 0 to 1; constant variance ``var``. Implements ``predict`` only (and
    ``output_names``, ``input_dim``, ``output_dim``)."""

    input_schema = None
    takes_groups = takes_derivatives = False
    predicts_variance = True
    native_via_points = False

    def __init__(self, start: Sequence[float], goal: Sequence[float], output_names: Sequence[str] | None = None,
                 var: float = 1e-4):
        self.start = np.asarray(start, dtype=np.float64)
        self.goal = np.asarray(goal, dtype=np.float64)
        if self.start.shape != self.goal.shape or self.start.ndim != 1:
            raise ValueError("start and goal need one value per output each")
        self.output_names = None if output_names is None else [str(n) for n in output_names]
        self.var = float(var)

    @property
    def input_dim(self) -> int:
        return 1

    @property
    def output_dim(self) -> int:
        return int(self.start.size)

    def predict(self, Xs: Any, full_cov: bool = False) -> Any:
        from lfdkit.policies.gp import Prediction

        X = np.asarray(Xs, dtype=np.float64)
        X = X[:, None] if X.ndim == 1 else X
        s = np.clip(X[:, :1], 0.0, 1.0)
        mean = self.start + s * (self.goal - self.start)
        var = np.full_like(mean, self.var)
        return Prediction(mean=mean, var=var, latent_var=var, noise_var=np.zeros_like(var))


def assert_finite_metrics(metrics: Any, where: str) -> None:
    """``metrics`` is a mapping str -> finite number (or a list of finite numbers); a bool (a
    pass/fail metric, e.g. "door reached") counts as a number."""
    import math

    assert isinstance(metrics, Mapping), f"{where} returned {type(metrics).__name__}, not a dict of metrics"
    for key, value in metrics.items():
        assert isinstance(key, str) and key, f"{where}: metric name {key!r} is not a non-empty string"
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            ok = isinstance(v, (bool, np.bool_)) or (
                isinstance(v, (int, float, np.integer, np.floating)) and math.isfinite(float(v)))
            assert ok, f"{where}: metric {key!r} = {value!r} is not a finite number"


def protocol_members(protocol: type) -> set[str]:
    """The public attributes and methods a runtime-checkable protocol of :mod:`lfdkit.contracts`
    requires."""
    names: set[str] = set()
    for cls in protocol.__mro__:
        if cls is object or cls.__name__ in ("Protocol", "Generic"):
            continue
        names |= {n for n in vars(cls) if not n.startswith("_")}
        names |= {n for n in getattr(cls, "__annotations__", {}) if not n.startswith("_")}
    return names


def assert_protocol(obj: Any, protocol: type, where: str) -> None:
    """``obj`` satisfies ``protocol``; otherwise an ``AssertionError`` naming what it lacks."""
    if not isinstance(obj, protocol):
        missing = sorted(m for m in protocol_members(protocol) if not hasattr(obj, m))
        raise AssertionError(f"{where} returned a {type(obj).__name__}, which lacks {', '.join(missing) or '?'} "
                             f"of lfdkit.plugin.{protocol.__name__}")
