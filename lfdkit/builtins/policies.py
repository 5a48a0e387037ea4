"""Built-in policy specs (kind ``policy``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from lfdkit import hookimpl
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import NonNegativeInt, PositiveFloat


class GPPolicySpec(ComponentSpec):
    """Exact Gaussian-process policy, one GP per output (thesis ch. 3, 6.1)."""

    kind: ClassVar[str] = "policy"
    type: Literal["gp"] = "gp"
    kernel: Component("kernel") = Field(description="covariance function")  # type: ignore[valid-type]
    noise: PositiveFloat = Field(0.01, description="observation noise variance (in normalised units if normalize_y)")
    optimize: bool = Field(True, description="fit hyperparameters by maximising the log marginal likelihood")
    restarts: NonNegativeInt = Field(3, description="extra random restarts of the optimiser")
    normalize_y: bool = Field(True, description="standardise each output before fitting")
    replication: Literal["auto", "off"] = Field("auto", description="exploit replicated inputs (thesis 6.5)")

    def build(self) -> Any:
        from lfdkit.policies.gp import GPPolicy

        return GPPolicy(
            kernel=self.kernel.build(),
            noise=self.noise,
            optimize=self.optimize,
            restarts=self.restarts,
            normalize_y=self.normalize_y,
            replication=self.replication,
        )


@hookimpl
def lfdkit_register_policys() -> list[type]:
    return [GPPolicySpec]
