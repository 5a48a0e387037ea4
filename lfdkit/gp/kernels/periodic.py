"""Periodic kernel, thesis (3.46), with one sine per input column.

    k(x, x') = variance * exp(-2 sum_d sin^2(pi (x_d - x'_d) / period) / lengthscale^2)
             = variance * prod_d exp(-2 sin^2(pi (x_d - x'_d) / period) / lengthscale^2)

with x, x' of shape (d,) on the active columns and one ``period`` and ``lengthscale`` shared by
all of them. For one input column (d = 1, the phase) this is exactly the form of thesis (3.46),
``exp(-2 sin^2(pi |x - x'| / p) / l^2)`` (MacKay 1998; Rasmussen and Williams (4.31) with period
2 pi; scikit-learn's ``ExpSineSquared`` times a variance). For d > 1 it is *not* that form with
the Euclidean distance |x - x'| inside the sine: it is the product of one-dimensional periodic
kernels, one per column (as GPyTorch's ``PeriodicKernel``), hence positive semi-definite in any
dimension, whereas the Euclidean-distance form is not PSD for d > 1.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


class Periodic(Kernel):
    """Periodic kernel ``variance * exp(-2 sum_d sin^2(pi (x_d - x'_d) / period) / lengthscale^2)``,
    the sum over the active columns: thesis (3.46) for one column, the product of the
    one-dimensional kernels (3.46) for several (see the module docstring).

    Args:
        lengthscale: positive scalar (dimensionless: relative to the sine).
        period: positive scalar p, input units.
        variance: positive signal variance.
    """

    type_name = "periodic"
    scale_parameters = ("variance",)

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
