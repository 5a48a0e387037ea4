"""White-noise and constant kernels, thesis (3.41).

- White:    k(x_i, x_j) = variance * delta_ij (delta on the *sample index*: K(X) = variance I,
            K(X, X*) = 0 between different sets, diag = variance), as scikit-learn's WhiteKernel.
- Constant: k(x, x') = variance (a random constant offset).

Prefer the policy's ``noise`` over a White kernel: the noise is handled exactly by the
replicated path, whereas a White kernel forces the full O(N^3) path.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import DTYPE, Parameter


class White(Kernel):
    """White noise; ``variance`` in output units^2."""

    type_name = "white"
    scale_parameters = ("variance",)
    input_type = "any"
    index_dependent = True

    def __init__(self, variance: float | Parameter = 1.0, active_dims: Sequence[int] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("variance", variance)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        if X1 is X2:
            return self.variance.value * torch.eye(X1.shape[0], dtype=DTYPE)
        return torch.zeros(X1.shape[0], X2.shape[0], dtype=DTYPE) * self.variance.value

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])


class Constant(Kernel):
    """Constant covariance ``variance`` (output units^2)."""

    type_name = "constant"
    scale_parameters = ("variance",)
    input_type = "any"

    def __init__(self, variance: float | Parameter = 1.0, active_dims: Sequence[int] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("variance", variance)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X1.shape[0], X2.shape[0])

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])
