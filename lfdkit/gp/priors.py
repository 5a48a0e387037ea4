"""Serialisable hyperparameter priors (log densities on the positive value), float64.

Each prior has ``log_prob(value: Tensor) -> Tensor`` (elementwise) and ``to_spec() -> dict``;
:func:`prior_from_spec` builds one back. In a task file, a kernel takes
``priors: {lengthscale: {type: lognormal, loc: 0.0, scale: 1.0}}``; the optimiser then maximises
log marginal likelihood + log prior (a MAP estimate).

- ``lognormal``: log x ~ N(loc, scale^2)
- ``gamma``: shape ``concentration``, ``rate``
- ``halfnormal``: |N(0, scale^2)|
"""

from __future__ import annotations

import math
from typing import Any

import torch


class LogNormalPrior:
    def __init__(self, loc: float = 0.0, scale: float = 1.0):
        if not scale > 0:
            raise ValueError("lognormal prior needs scale > 0")
        self.loc, self.scale = float(loc), float(scale)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        z = (torch.log(value) - self.loc) / self.scale
        return -0.5 * z * z - torch.log(value) - math.log(self.scale * math.sqrt(2 * math.pi))

    def to_spec(self) -> dict[str, Any]:
        return {"type": "lognormal", "loc": self.loc, "scale": self.scale}


class GammaPrior:
    def __init__(self, concentration: float = 2.0, rate: float = 1.0):
        if not (concentration > 0 and rate > 0):
            raise ValueError("gamma prior needs concentration > 0 and rate > 0")
        self.concentration, self.rate = float(concentration), float(rate)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        a, b = self.concentration, self.rate
        return a * math.log(b) - math.lgamma(a) + (a - 1) * torch.log(value) - b * value

    def to_spec(self) -> dict[str, Any]:
        return {"type": "gamma", "concentration": self.concentration, "rate": self.rate}


class HalfNormalPrior:
    def __init__(self, scale: float = 1.0):
        if not scale > 0:
            raise ValueError("halfnormal prior needs scale > 0")
        self.scale = float(scale)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        return math.log(math.sqrt(2 / math.pi) / self.scale) - 0.5 * (value / self.scale) ** 2

    def to_spec(self) -> dict[str, Any]:
        return {"type": "halfnormal", "scale": self.scale}


PRIORS = {"lognormal": LogNormalPrior, "gamma": GammaPrior, "halfnormal": HalfNormalPrior}


def prior_from_spec(spec: dict[str, Any]) -> Any:
    """Build a prior from ``{"type": name, **arguments}``."""
    kw = dict(spec)
    name = kw.pop("type", None)
    if name not in PRIORS:
        raise ValueError(f"unknown prior type {name!r}; known: {', '.join(PRIORS)}")
    return PRIORS[name](**kw)
