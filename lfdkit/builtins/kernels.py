"""Built-in kernel specs (kind ``kernel``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from lfdkit import hookimpl
from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.types import PositiveFloat


class _KernelSpec(ComponentSpec):
    kind: ClassVar[str] = "kernel"
    active_dims: list[int] | None = Field(None, description="input columns this kernel sees (default: all)")


class SESpec(_KernelSpec):
    """Squared exponential k(r) = variance * exp(-r^2 / 2), r scaled by the lengthscale(s). Thesis (3.42)."""

    type: Literal["se"] = "se"
    lengthscale: PositiveFloat | list[PositiveFloat] = Field(1.0, description="one value, or one per input dimension")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.stationary import SE

        return SE(lengthscale=self.lengthscale, variance=self.variance, active_dims=self.active_dims)


class MaternSpec(_KernelSpec):
    """Matérn kernel with smoothness nu in {1/2, 3/2, 5/2}. Thesis (3.43)."""

    type: Literal["matern"] = "matern"
    nu: Literal[0.5, 1.5, 2.5] = Field(2.5, description="smoothness: 0.5, 1.5 or 2.5")
    lengthscale: PositiveFloat | list[PositiveFloat] = Field(1.0, description="one value, or one per input dimension")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.stationary import Matern

        return Matern(nu=self.nu, lengthscale=self.lengthscale, variance=self.variance, active_dims=self.active_dims)


@hookimpl
def lfdkit_register_kernels() -> list[type]:
    return [SESpec, MaternSpec]
