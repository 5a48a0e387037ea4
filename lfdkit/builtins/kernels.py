"""Built-in kernel specs (kind ``kernel``): the task-file side of :mod:`lfdkit.gp.kernels`.

Every kernel mapping accepts, besides its hyperparameters:

- ``active_dims``: the input columns the kernel sees (default: all);
- ``fixed``: names of hyperparameters never optimised, e.g. ``[variance]``;
- ``bounds``: name -> ``[lower, upper]`` on the positive value (default ``[1e-5, 1e5]``);
- ``priors``: name -> ``{type: lognormal|gamma|halfnormal, ...}`` (see :mod:`lfdkit.gp.priors`).

``kernel.to_spec()`` of any built kernel is such a mapping, with the current values. The spec
bases (:class:`~lfdkit.spec.kernel.KernelSpec`, :class:`~lfdkit.spec.kernel.KernelSpecBase`) and
the prior specs live in :mod:`lfdkit.spec.kernel` (plugins import them from :mod:`lfdkit.plugin`).
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, field_validator

from lfdkit import hookimpl
from lfdkit.spec.base import Component
from lfdkit.spec.kernel import (  # noqa: F401  (re-exported: older code imports the bases from here)
    GammaPriorSpec,
    HalfNormalPriorSpec,
    KernelSpec,
    KernelSpecBase,
    Lengthscale,
    LogNormalPriorSpec,
    PriorSpec,
    not_empty_active_dims,
)
from lfdkit.spec.types import NonNegativeFloat, PositiveFloat


class SESpec(KernelSpec):
    """Squared exponential k = variance * exp(-r^2 / 2), r scaled by the lengthscale(s). Thesis (3.42)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["se"] = "se"
    lengthscale: Lengthscale = Field(1.0, description="one value, or one per input dimension")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.stationary import SE

        return SE(lengthscale=self.lengthscale, variance=self.variance, **self._common())


class MaternSpec(KernelSpec):
    """Matérn kernel with smoothness nu in {1/2, 3/2, 5/2}. Thesis (3.43)-(3.44)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["matern"] = "matern"
    nu: Literal[0.5, 1.5, 2.5] = Field(2.5, description="smoothness: 0.5, 1.5 or 2.5")
    lengthscale: Lengthscale = Field(1.0, description="one value, or one per input dimension")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.stationary import Matern

        return Matern(nu=self.nu, lengthscale=self.lengthscale, variance=self.variance, **self._common())


class RQSpec(KernelSpec):
    """Rational quadratic k = variance * (1 + r^2 / (2 alpha))^-alpha. Thesis (3.45)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "alpha", "variance")
    type: Literal["rq"] = "rq"
    lengthscale: Lengthscale = Field(1.0, description="one value, or one per input dimension")
    alpha: PositiveFloat = Field(1.0, description="shape (scale-mixture) parameter")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.stationary import RationalQuadratic

        return RationalQuadratic(lengthscale=self.lengthscale, alpha=self.alpha, variance=self.variance, **self._common())


class PeriodicSpec(KernelSpec):
    """Periodic k = variance * exp(-2 sum_d sin^2(pi (x_d - x'_d) / period) / lengthscale^2), one term per
    active column. Thesis (3.46) for one column."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "period", "variance")
    type: Literal["periodic"] = "periodic"
    lengthscale: PositiveFloat = Field(1.0, description="lengthscale relative to the sine")
    period: PositiveFloat = Field(1.0, description="period, input units")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.periodic import Periodic

        return Periodic(lengthscale=self.lengthscale, period=self.period, variance=self.variance, **self._common())


class LinearSpec(KernelSpec):
    """Linear / dot product k = bias + variance * x.x'. Thesis (3.47)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("variance", "bias")
    type: Literal["linear"] = "linear"
    variance: PositiveFloat = Field(1.0, description="scale of the dot product")
    bias: NonNegativeFloat = Field(0.0, description="sigma_0^2; 0 means no bias term")

    def build(self) -> Any:
        from lfdkit.gp.kernels.linear import Linear

        return Linear(variance=self.variance, bias=self.bias, **self._common())


class WhiteSpec(KernelSpec):
    """White noise k = variance * delta_ij. Thesis (3.41). Prefer the policy's ``noise``."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("variance",)
    type: Literal["white"] = "white"
    variance: PositiveFloat = Field(1.0, description="noise variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.basic import White

        return White(variance=self.variance, **self._common())


class ConstantSpec(KernelSpec):
    """Constant k = variance."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("variance",)
    type: Literal["constant"] = "constant"
    variance: PositiveFloat = Field(1.0, description="variance of the constant offset")

    def build(self) -> Any:
        from lfdkit.gp.kernels.basic import Constant

        return Constant(variance=self.variance, **self._common())


class _CombinationSpec(KernelSpecBase):
    #: example mapping for the kernel contract tests (``lfdkit.testing.kernels``)
    contract_example: ClassVar[dict[str, Any]] = {}
    kernels: list[Component("kernel")] = Field(min_length=1, description="the kernels combined")  # type: ignore[valid-type]
    active_dims: list[int] | None = Field(None, description="input columns this kernel sees (default: all)")

    @field_validator("active_dims")
    @classmethod
    def _active_dims_not_empty(cls, value: list[int] | None) -> list[int] | None:
        return not_empty_active_dims(value)


class SumSpec(_CombinationSpec):
    """Sum of kernels, thesis (3.49); each child may see its own ``active_dims``."""

    type: Literal["sum"] = "sum"
    contract_example: ClassVar[dict[str, Any]] = {
        "type": "sum",
        "kernels": [{"type": "se", "active_dims": [0]}, {"type": "matern", "nu": 1.5, "active_dims": [1]}],
    }

    def build(self) -> Any:
        from lfdkit.gp.kernels.combination import Sum

        return Sum([k.build() for k in self.kernels], active_dims=self.active_dims)


class ProductSpec(_CombinationSpec):
    """Product of kernels, thesis (3.51); each child may see its own ``active_dims``. A product
    depends on the product of its factors' scales (variances) only, so by default
    (``scales: one``) one factor's scale is learnt (the first with several scale parameters,
    such as compound symmetry, else the first) and the others' are fixed at their values."""

    type: Literal["product"] = "product"
    contract_example: ClassVar[dict[str, Any]] = {
        "type": "product",
        "kernels": [{"type": "se", "active_dims": [0]}, {"type": "periodic", "active_dims": [1]}],
    }

    scales: Literal["one", "all"] = Field(
        "one", description="one: only one factor's scale (variance) is learnt, the others are fixed at their "
        "values, since a product depends on the product of the scales alone; all: every factor's as given")

    def build(self) -> Any:
        from lfdkit.gp.kernels.combination import Product

        return Product([k.build() for k in self.kernels], active_dims=self.active_dims, scales=self.scales)


@hookimpl
def lfdkit_register_kernels() -> list[type]:
    return [SESpec, MaternSpec, RQSpec, PeriodicSpec, LinearSpec, WhiteSpec, ConstantSpec, SumSpec, ProductSpec]
