"""Positive hyperparameters stored raw behind a transform (float64).

A :class:`Parameter` holds an *unconstrained* ("raw") torch tensor ``raw`` and maps it to
the positive value by a transform, ``value = exp(raw)`` or ``value = softplus(raw)``.
The optimiser (:mod:`lfdkit.gp.optimize`) works on the raw values; bounds given on the
positive value are mapped through the inverse transform, so that L-BFGS-B can enforce them
as box constraints on the raw vector. A ``fixed`` parameter is not returned by
``Kernel.parameters()`` and therefore never optimised.

Priors are optional objects with a ``log_prob(value: Tensor) -> Tensor`` method (a
``torch.distributions.Distribution`` works, e.g. ``torch.distributions.LogNormal``);
their log density at the *positive* value is added to the objective (MAP estimate).
"""

from __future__ import annotations

import math
from typing import Any, Protocol, Sequence

import numpy as np
import torch

from lfdkit.gp.paramcheck import BOUNDS_RTOL, DEFAULT_BOUNDS, TRANSFORMS, check_parameter  # noqa: F401

DTYPE = torch.float64


class Prior(Protocol):
    """Anything with a log density on the positive value."""

    def log_prob(self, value: torch.Tensor) -> torch.Tensor: ...


def _forward(raw: torch.Tensor, transform: str) -> torch.Tensor:
    if transform == "exp":
        return torch.exp(raw)
    return torch.nn.functional.softplus(raw)


def _inverse(value: np.ndarray | float, transform: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore"):
        if transform == "exp":
            return np.log(v)
        # softplus^-1(v) = log(expm1(v)), stable for large v as v + log(1 - exp(-v))
        return np.where(v > 20.0, v + np.log1p(-np.exp(-np.minimum(v, 700.0))), np.log(np.expm1(v)))


class Parameter:
    """A positive hyperparameter, scalar or vector (e.g. ARD lengthscales).

    Args:
        value: positive initial value, a float or a sequence (shape () or (d,)).
        transform: ``"exp"`` (default; optimisation in log space, as scikit-learn) or
            ``"softplus"``.
        bounds: ``(lower, upper)`` on the positive value; ``None`` for :data:`DEFAULT_BOUNDS`.
        fixed: if true, never optimised.
        prior: optional object with ``log_prob(value)`` (see module docstring).
        name: the hyperparameter's name, for error messages.

    Raises:
        ValueError: a value that is not finite and positive, bounds that are not
            ``0 <= lower < upper``, or an initial value outside the bounds (checked with a
            relative slack of :data:`BOUNDS_RTOL`); the message names the parameter, the value
            and the bounds. An optimiser starting outside its box would silently move the value,
            and a non-optimised one would keep a value its bounds rule out.
    """

    def __init__(
        self,
        value: float | Sequence[float] | np.ndarray,
        *,
        transform: str = "exp",
        bounds: tuple[float, float] | None = None,
        fixed: bool = False,
        prior: Prior | None = None,
        name: str | None = None,
    ):
        v, lo, hi = check_parameter(value, transform, bounds, name)
        self.transform = transform
        self.bounds = (float(lo), float(hi))
        self.fixed = bool(fixed)
        self.prior = prior
        self.raw = torch.tensor(_inverse(v, transform), dtype=DTYPE, requires_grad=not self.fixed)

    # ------------------------------------------------------------------ values
    @property
    def value(self) -> torch.Tensor:
        """The positive value as a differentiable tensor, shape () or (d,)."""
        return _forward(self.raw, self.transform)

    def numpy(self) -> np.ndarray:
        """The positive value as a numpy array (detached)."""
        return self.value.detach().numpy().copy()

    def tolist(self) -> float | list[float]:
        """The positive value as a float (scalar) or a list (vector), JSON-ready."""
        v = self.numpy()
        return float(v) if v.ndim == 0 else [float(x) for x in v]

    def set_value(self, value: float | Sequence[float] | np.ndarray) -> None:
        """Set the positive value (shape must stay the same)."""
        v = np.broadcast_to(np.asarray(value, dtype=np.float64), tuple(self.raw.shape))
        with torch.no_grad():
            self.raw.copy_(torch.as_tensor(_inverse(v, self.transform), dtype=DTYPE))

    @property
    def size(self) -> int:
        """Number of scalar entries."""
        return int(self.raw.numel())

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.raw.shape)

    # ------------------------------------------------------------ raw vector
    def get_raw(self) -> np.ndarray:
        """The unconstrained values, flat, shape (size,)."""
        return self.raw.detach().numpy().reshape(-1).copy()

    def set_raw(self, flat: np.ndarray) -> None:
        """Set the unconstrained values from a flat array of length ``size``."""
        with torch.no_grad():
            self.raw.copy_(torch.as_tensor(np.asarray(flat, dtype=np.float64).reshape(self.raw.shape)))

    def raw_bounds(self) -> list[tuple[float | None, float | None]]:
        """Box on the unconstrained values, one pair per entry (``None`` = unbounded)."""
        lo, hi = self.bounds
        rlo = None if lo <= 0 else float(_inverse(lo, self.transform))
        rhi = None if not math.isfinite(hi) else float(_inverse(hi, self.transform))
        return [(rlo, rhi)] * self.size

    def log_prior(self) -> torch.Tensor:
        """Sum of the prior log density at the value (0 without a prior)."""
        if self.prior is None:
            return torch.zeros((), dtype=DTYPE)
        return self.prior.log_prob(self.value).sum()

    def clone(self) -> "Parameter":
        """An independent copy with the same value, transform, bounds, fixed flag and prior."""
        p = Parameter.__new__(Parameter)
        p.transform, p.bounds, p.fixed, p.prior = self.transform, self.bounds, self.fixed, self.prior
        p.raw = self.raw.detach().clone().requires_grad_(not self.fixed)
        return p

    def __repr__(self) -> str:
        flag = ", fixed" if self.fixed else ""
        return f"Parameter({self.tolist()!r}, {self.transform}{flag})"


def as_parameter(value: Any, **kwargs: Any) -> Parameter:
    """``value`` itself when it is a :class:`Parameter`, else ``Parameter(value, **kwargs)``."""
    if isinstance(value, Parameter):
        return value
    return Parameter(value, **kwargs)
