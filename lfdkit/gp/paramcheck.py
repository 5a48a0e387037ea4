"""The checks of a hyperparameter's value, transform and bounds, without torch.

:class:`lfdkit.gp.params.Parameter` runs them when it is made, and the torch-free kernel check
of ``lfdkit validate`` (:mod:`lfdkit.spec.drykernel`) runs the same ones, so that both report
the same messages.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Positivity transforms a parameter is optimised through.
TRANSFORMS = ("exp", "softplus")

#: Default box on positive values, as scikit-learn's ``(1e-5, 1e5)``.
DEFAULT_BOUNDS: tuple[float, float] = (1e-5, 1e5)

#: Relative slack of the initial-value check against the bounds: a value saved at a bound goes
#: through ``transform(inverse(bound))`` and may come back a few ulps outside it.
BOUNDS_RTOL = 1e-9


def check_parameter(value: Any, transform: str, bounds: tuple[float, float] | None,
                    name: str | None = None) -> tuple[np.ndarray, float, float]:
    """``value`` as a float64 scalar or vector and the bounds ``(lo, hi)`` it lies in; a
    ``ValueError`` naming the hyperparameter for an unknown transform, a value that is not finite
    and > 0, bad bounds, or a value outside them."""
    what = "hyperparameter" if name is None else f"hyperparameter {name!r}"
    if transform not in TRANSFORMS:
        raise ValueError(f"unknown transform {transform!r}; use one of {TRANSFORMS}")
    v = np.asarray(value, dtype=np.float64)
    if v.ndim > 1:
        raise ValueError("a Parameter is a scalar or a vector")
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError(f"{what} needs finite values > 0, got {value!r}")
    lo, hi = bounds if bounds is not None else DEFAULT_BOUNDS
    if not (0 <= lo < hi):
        raise ValueError(f"bounds of {what} must satisfy 0 <= lower < upper, got {bounds!r}")
    outside = (v < lo * (1 - BOUNDS_RTOL)) | (v > hi * (1 + BOUNDS_RTOL))
    if np.any(outside):
        bad = v.tolist() if v.ndim == 0 else [float(x) for x in v[outside]]
        raise ValueError(f"{what}: initial value {bad} lies outside its bounds [{lo:g}, {hi:g}]; "
                         f"give a value inside them or widen the bounds")
    return v, float(lo), float(hi)
