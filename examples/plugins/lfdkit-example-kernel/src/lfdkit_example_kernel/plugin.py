"""The ``laplace`` kernel: spec (task-file side) and runtime class, registered with lfdkit.

k(x, x') = variance * exp(-sum_d |x_d - x'_d| / lengthscale_d): a product of one-dimensional
exponential (Matern 1/2) kernels, hence positive definite. Imports only ``lfdkit.plugin``.
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from lfdkit.plugin import Kernel, KernelSpec, PositiveFloat, hookimpl


class Laplace(Kernel):
    """Runtime kernel; inputs (n, d) float64 tensors on ``active_dims``."""

    scale_parameters: ClassVar[tuple[str, ...]] = ("variance",)

    def __init__(self, lengthscale: float | list[float] = 1.0, variance: float = 1.0, **common: Any):
        super().__init__(**common)  # active_dims, fixed, bounds, priors, transform
        self.add_hyperparameter("lengthscale", lengthscale)
        self.add_hyperparameter("variance", variance)

    def forward(self, X1, X2):  # (n1, d), (n2, d) -> (n1, n2)
        A, B = X1 / self.lengthscale.value, X2 / self.lengthscale.value
        r1 = (A[:, None, :] - B[None, :, :]).abs().sum(-1)
        return self.variance.value * (-r1).exp()

    def forward_diag(self, X):  # (n, d) -> (n,)
        return self.variance.value.expand(X.shape[0])


class LaplaceSpec(KernelSpec):
    """Laplace kernel k = variance * exp(-||x - x'||_1 / lengthscale)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["laplace"] = "laplace"
    lengthscale: PositiveFloat | list[PositiveFloat] = Field(1.0, description="one value or one per column")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Laplace:
        return Laplace(self.lengthscale, self.variance, **self.common_kwargs())


@hookimpl
def lfdkit_register_kernels() -> list[type]:
    return [LaplaceSpec]
