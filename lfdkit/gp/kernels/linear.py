"""Linear (dot-product) kernel, thesis (3.47), with a signal variance.

    k(x, x') = bias + variance * x . x'

``bias`` is sigma_0^2 of the thesis (scikit-learn ``DotProduct``'s sigma_0^2); ``bias=0`` drops
the term (homogeneous linear kernel, as in thesis figures 3.14-3.16). Not stationary.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


class Linear(Kernel):
    """Dot-product kernel.

    Args:
        variance: positive scale of x . x' (output units^2 per input unit^2).
        bias: sigma_0^2 >= 0; 0 means no bias term (and no bias hyperparameter).
    """

    type_name = "linear"
    scale_parameters = ("variance", "bias")

    def __init__(
        self,
        variance: float | Parameter = 1.0,
        bias: float | Parameter = 0.0,
        active_dims: Sequence[int] | None = None,
        **hp: Any,
    ):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("variance", variance)
        if isinstance(bias, Parameter) or float(bias) > 0:
            self._add_parameter("bias", bias)

    def _bias(self) -> torch.Tensor | float:
        return self._params["bias"].value if "bias" in self._params else 0.0

    def to_spec(self) -> dict[str, Any]:
        spec = super().to_spec()
        spec.setdefault("bias", 0.0)
        return spec

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        return self._bias() + self.variance.value * (X1 @ X2.T)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self._bias() + self.variance.value * (X * X).sum(1)
