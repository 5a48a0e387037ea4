"""Built-in policy specs (kind ``policy``)."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field, model_validator

from lfdkit import hookimpl
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import NonNegativeInt, PositiveFloat, PositiveInt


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
    noise_fixed: bool = Field(False, description="keep the noise variance at its given value")
    noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the noise variance while optimising"
    )
    maxiter: PositiveInt = Field(200, description="L-BFGS-B iterations per start")
    seed: NonNegativeInt = Field(0, description="seed of the random restarts")
    uncertainty: Component("uncertainty") | None = Field(  # type: ignore[valid-type]
        None, description="task-uncertainty model (default: homoscedastic, the noise above)")

    @model_validator(mode="after")
    def _check_bounds(self) -> "GPPolicySpec":
        lo, hi = self.noise_bounds
        if not lo < hi:
            raise ValueError(f"noise_bounds: lower {lo} must be below upper {hi}")
        return self

    def build(self) -> Any:
        from lfdkit.policies.gp import GPPolicy

        policy = GPPolicy(
            kernel=self.kernel.build(),
            noise=self.noise,
            optimize=self.optimize,
            restarts=self.restarts,
            normalize_y=self.normalize_y,
            replication=self.replication,
            noise_fixed=self.noise_fixed,
            noise_bounds=self.noise_bounds,
            maxiter=self.maxiter,
            seed=self.seed,
        )
        return policy if self.uncertainty is None else self.uncertainty.build().make_policy(policy)


@hookimpl
def lfdkit_register_policys() -> list[type]:
    return [GPPolicySpec]
