"""Kernels for integer task variables, thesis 6.3.1 (6.66)-(6.68).

An integer variable keeps its order, so a kernel for reals can be used on it after an
order-preserving warping ``F: Z -> R`` (6.66): ``k_Z(i, i') = k_R(F(i), F(i'))`` (6.67).
:class:`IntegerKernel` rounds its inputs to the nearest integer, warps them and hands them to
any real kernel (its child). Warpings (:data:`WARPS`):

- ``identity``: ``F(i) = i``;
- ``piecewise_linear``: ``F`` linear between ``knots`` (sorted integers) with positive
  ``increments`` ``F(knot_{j+1}) - F(knot_j)`` that are hyperparameters (learnt unless fixed);
  ``F(knot_0) = 0`` and F is extended linearly beyond the end knots with the end slopes;
- ``uniform``, ``normal``, ``lognormal``: the CDF of that distribution, ``F: Z -> [0, 1]``, with
  fixed parameters (``low``/``high``; ``mean``/``std``; ``mu``/``sigma`` of log i).

:class:`Cosine` is the cosine kernel (6.68) ``k = variance * cos(beta (x - x'))``, positive
semi-definite for every ``beta`` (it is ``<phi(x), phi(x')>`` with ``phi = (cos beta x, sin beta x)``).
On a warping into [0, 1], ``beta`` in (0, pi] sets the smallest correlation ``cos(beta)``,
which may be negative; ``beta`` is bounded to (1e-5, pi] by default.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter

WARPS = ("identity", "piecewise_linear", "uniform", "normal", "lognormal")
_SQRT2 = math.sqrt(2.0)


def _normal_cdf(z: torch.Tensor) -> torch.Tensor:
    return 0.5 * (1.0 + torch.erf(z / _SQRT2))


class IntegerKernel(Kernel):
    """``k(i, i') = kernel(F(round(i)), F(round(i')))``, thesis (6.67).

    Args:
        kernel: a kernel for real inputs; it sees the warped columns (its own ``active_dims``
            index those).
        warp: one of :data:`WARPS`.
        knots: ``piecewise_linear``: the sorted integer knots (at least 2).
        increments: ``piecewise_linear``: positive ``F(knot_{j+1}) - F(knot_j)`` (default 1 each:
            the identity shifted to ``F(knot_0) = 0``).
        low, high: ``uniform``; mean, std: ``normal``; mu, sigma: ``lognormal`` (of log i).
        round: round the inputs to the nearest integer first (default true).
    """

    type_name = "integer"
    input_type = "integer"

    def __init__(self, kernel: Kernel, warp: str = "identity", *, knots: Sequence[float] | None = None,
                 increments: Sequence[float] | Parameter | None = None, low: float = 0.0, high: float = 1.0,
                 mean: float = 0.0, std: float = 1.0, mu: float = 0.0, sigma: float = 1.0,
                 round: bool = True, active_dims: Sequence[int] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        if not isinstance(kernel, Kernel):
            raise TypeError(f"IntegerKernel takes a kernel, got {type(kernel).__name__}")
        if warp not in WARPS:
            raise ValueError(f"unknown warp {warp!r}; use one of {', '.join(WARPS)}")
        self.kernel, self.warp, self.round = kernel, warp, bool(round)
        self.settings: dict[str, Any] = {}
        if warp == "piecewise_linear":
            if knots is None or len(knots) < 2:
                raise ValueError("piecewise_linear warp needs at least 2 knots")
            k = [float(x) for x in knots]
            if any(b <= a for a, b in zip(k, k[1:])):
                raise ValueError(f"piecewise_linear knots must be strictly increasing, got {list(knots)}")
            self.settings["knots"] = k
            inc = increments if increments is not None else [b - a for a, b in zip(k, k[1:])]
            p = self._add_parameter("increments", inc)
            if p.shape != (len(k) - 1,):
                raise ValueError(f"piecewise_linear needs {len(k) - 1} increments for {len(k)} knots")
        elif warp == "uniform":
            if not high > low:
                raise ValueError(f"uniform warp needs high > low, got low={low}, high={high}")
            self.settings.update(low=float(low), high=float(high))
        elif warp == "normal":
            if not std > 0:
                raise ValueError(f"normal warp needs std > 0, got {std}")
            self.settings.update(mean=float(mean), std=float(std))
        elif warp == "lognormal":
            if not sigma > 0:
                raise ValueError(f"lognormal warp needs sigma > 0, got {sigma}")
            self.settings.update(mu=float(mu), sigma=float(sigma))

    def children(self) -> list[Kernel]:
        return [self.kernel]

    def scale(self) -> list[Parameter]:
        """The scale of the warped kernel (the warp does not change it)."""
        return self.kernel.scale()

    def warp_values(self, X: torch.Tensor) -> torch.Tensor:
        """``F(round(X))`` elementwise (differentiable in the increments)."""
        x = torch.round(X) if self.round else X
        w, s = self.warp, self.settings
        if w == "identity":
            return x
        if w == "uniform":
            return torch.clamp((x - s["low"]) / (s["high"] - s["low"]), 0.0, 1.0)
        if w == "normal":
            return _normal_cdf((x - s["mean"]) / s["std"])
        if w == "lognormal":
            pos = x > 0
            z = (torch.log(torch.where(pos, x, torch.ones_like(x))) - s["mu"]) / s["sigma"]
            return torch.where(pos, _normal_cdf(z), torch.zeros_like(x))
        knots = torch.as_tensor(s["knots"], dtype=X.dtype)
        inc = self.increments.value
        values = torch.cat([torch.zeros(1, dtype=X.dtype), torch.cumsum(inc, 0)])
        slopes = inc / (knots[1:] - knots[:-1])
        # segment j covers [knot_j, knot_{j+1}); ends extend with the end slopes
        j = torch.clamp(torch.searchsorted(knots, x.contiguous(), right=True) - 1, 0, len(s["knots"]) - 2)
        return values[j] + slopes[j] * (x - knots[j])

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        Z1 = self.warp_values(X1)
        return self.kernel.K(Z1) if X2 is X1 else self.kernel.K(Z1, self.warp_values(X2))

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.kernel.Kdiag(self.warp_values(X))

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        d = self.input_dim_hint()
        lo, hi = (1, 7)
        if self.warp == "piecewise_linear":
            lo, hi = int(self.settings["knots"][0]) - 1, int(self.settings["knots"][-1]) + 2
        elif self.warp == "uniform":
            lo, hi = int(math.floor(self.settings["low"])), int(math.ceil(self.settings["high"])) + 1
        return rng.integers(lo, hi, size=(n, d)).astype(np.float64)

    def input_dim_hint(self) -> int:
        return max(self.kernel.input_dim_hint() if self.kernel.active_dims else 1,
                   max(self.active_dims) + 1 if self.active_dims else 1)

    def to_spec(self) -> dict[str, Any]:
        warp: dict[str, Any] = {"type": self.warp, **self.settings}
        if self.warp == "piecewise_linear":
            warp["increments"] = self.increments.tolist()
        spec: dict[str, Any] = {"type": self.type_name, "warp": warp, "kernel": self.kernel.to_spec()}
        if not self.round:
            spec["round"] = False
        if self.active_dims is not None:
            spec["active_dims"] = list(self.active_dims)
        base = super().to_spec()
        for key in ("fixed", "bounds"):
            if key in base:
                spec[key] = base[key]
        return spec


class Cosine(Kernel):
    """Cosine kernel (6.68): ``k = variance * cos(sum_j beta_j (x_j - x'_j))``.

    Args:
        beta: positive frequency, one value or one per column; bounded to (1e-5, pi] by default.
        variance: signal variance.
    """

    type_name = "cosine"
    scale_parameters = ("variance",)

    def __init__(self, beta: float | Sequence[float] | Parameter = 1.0, variance: float | Parameter = 1.0,
                 active_dims: Sequence[int] | None = None, **hp: Any):
        bounds = dict(hp.pop("bounds", None) or {})
        bounds.setdefault("beta", (1e-5, math.pi))
        super().__init__(active_dims=active_dims, bounds=bounds, **hp)
        self._add_parameter("beta", beta)
        self._add_parameter("variance", variance)

    def _phase(self, X: torch.Tensor) -> torch.Tensor:
        b = self.beta.value
        if b.ndim == 1 and b.shape[0] != X.shape[1]:
            raise ValueError(f"cosine has {b.shape[0]} beta values but the inputs have {X.shape[1]} columns")
        return (X * b).sum(1)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        p1 = self._phase(X1)
        p2 = p1 if X2 is X1 else self._phase(X2)
        return self.variance.value * torch.cos(p1[:, None] - p2[None, :])

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])


__all__ = ["Cosine", "IntegerKernel", "WARPS"]
