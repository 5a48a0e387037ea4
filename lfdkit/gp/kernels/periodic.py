"""Periodic kernel, thesis (3.46) (scikit-learn's ``ExpSineSquared`` times a variance).

    k(x, x') = variance * exp(-2 sum_d sin^2(pi (x_d - x'_d) / period) / lengthscale^2)

The sum runs over the active input columns, i.e. a product of one-dimensional periodic kernels
(as GPyTorch's ``PeriodicKernel``): positive semi-definite in any dimension. (Using the
Euclidean distance |x - x'| instead, as scikit-learn's ExpSineSquared does, is not PSD for
d > 1; in one dimension both agree.)
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


class Periodic(Kernel):
    """Periodic kernel.

    Args:
        lengthscale: positive scalar (dimensionless: relative to the sine).
        period: positive scalar p, input units.
        variance: positive signal variance.
    """

    type_name = "periodic"

    def __init__(
        self,
        lengthscale: float | Parameter = 1.0,
        period: float | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("lengthscale", lengthscale)
        self._add_parameter("period", period)
        self._add_parameter("variance", variance)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        s = torch.sin(math.pi * (X1[:, None, :] - X2[None, :, :]) / self.period.value)  # (n1, n2, d)
        return self.variance.value * torch.exp(-2.0 * (s * s).sum(-1) / self.lengthscale.value ** 2)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])
