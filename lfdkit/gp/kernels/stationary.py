"""Stationary kernels on the scaled Euclidean distance: SE, Matérn, rational quadratic.

All take ``lengthscale`` (one positive number, or one per input dimension: ARD) and
``variance`` (the signal variance sigma_f^2, in output units squared). With the scaled
distance r = || (x - x') / lengthscale || they are

- SE, thesis (3.42):               k = variance * exp(-r^2 / 2)
- Matérn nu=1/2:                   k = variance * exp(-r)
- Matérn nu=3/2:                   k = variance * (1 + sqrt(3) r) exp(-sqrt(3) r)
- Matérn nu=5/2, thesis (3.44):    k = variance * (1 + sqrt(5) r + 5 r^2 / 3) exp(-sqrt(5) r)
- rational quadratic, (3.45):      k = variance * (1 + r^2 / (2 alpha))^(-alpha)

These are the same parametrisations as scikit-learn's ``ConstantKernel * RBF``,
``ConstantKernel * Matern`` and ``ConstantKernel * RationalQuadratic``.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


class Stationary(Kernel):
    """Base of kernels k = variance * g(r) with r the lengthscale-scaled distance, g(0) = 1.

    Args:
        lengthscale: positive, scalar or one per input dimension (input units).
        variance: positive signal variance (output units squared).
        active_dims, fixed, bounds, priors, transform: see :class:`Kernel`.
    """

    scale_parameters = ("variance",)

    def __init__(
        self,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("lengthscale", lengthscale)
        self._add_parameter("variance", variance)

    def _scaled(self, X: torch.Tensor) -> torch.Tensor:
        ls = self.lengthscale.value
        if ls.ndim == 1 and ls.shape[0] != X.shape[1]:
            raise ValueError(
                f"{type(self).__name__} has {ls.shape[0]} lengthscales but the inputs have {X.shape[1]} columns"
            )
        return X / ls

    def distance(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        """Scaled Euclidean distance r, shape (n1, n2), computed from differences (exact at 0)."""
        return torch.cdist(self._scaled(X1), self._scaled(X2), compute_mode="donot_use_mm_for_euclid_dist")

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])


class SE(Stationary):
    """Squared exponential (RBF) kernel, thesis (3.42)."""

    type_name = "se"

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        return self.variance.value * torch.exp(-0.5 * r * r)


class Matern(Stationary):
    """Matérn kernel for nu in {0.5, 1.5, 2.5}, thesis (3.43)-(3.44)."""

    type_name = "matern"

    def __init__(
        self,
        nu: float = 2.5,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        if float(nu) not in (0.5, 1.5, 2.5):
            raise ValueError(f"Matern nu must be 0.5, 1.5 or 2.5, got {nu!r}")
        self.nu = float(nu)
        super().__init__(lengthscale=lengthscale, variance=variance, active_dims=active_dims, **hp)

    def spec_extra(self) -> dict[str, Any]:
        return {"nu": self.nu}

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        if self.nu == 0.5:
            g = torch.exp(-r)
        elif self.nu == 1.5:
            s = math.sqrt(3.0) * r
            g = (1.0 + s) * torch.exp(-s)
        else:
            s = math.sqrt(5.0) * r
            g = (1.0 + s + s * s / 3.0) * torch.exp(-s)
        return self.variance.value * g


class RationalQuadratic(Stationary):
    """Rational quadratic kernel, thesis (3.45): a scale mixture of SE kernels.

    Args:
        alpha: positive shape parameter (large alpha tends to SE).
    """

    type_name = "rq"

    def __init__(
        self,
        lengthscale: float | Sequence[float] | Parameter = 1.0,
        alpha: float | Parameter = 1.0,
        variance: float | Parameter = 1.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(lengthscale=lengthscale, variance=variance, active_dims=active_dims, **hp)
        self._add_parameter("alpha", alpha)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = self.distance(X1, X2)
        a = self.alpha.value
        return self.variance.value * torch.pow(1.0 + r * r / (2.0 * a), -a)
