"""Built-in multi-output and derivative policy specs (kind ``policy``): ``lmc`` and ``gp_derivative``.

The numerics are in :mod:`lfdkit.gp.multioutput` and :mod:`lfdkit.gp.derivatives`; the runtime
policies in :mod:`lfdkit.policies.lmc` and :mod:`lfdkit.policies.derivative` (imported lazily).
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from lfdkit import hookimpl
from lfdkit.builtins.policies import MaxIter, NormalizeY, Optimize, Replication, Restarts, Seed, gp_settings
from lfdkit.builtins.policies import check_bounds as _check_bounds
from lfdkit.builtins.policies import check_inside
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import FiniteFloat, NonNegativeInt, PositiveFloat


class CoregionalizationSpec(BaseModel):
    """Values of one coregionalisation matrix B_q = L L^T + diag(kappa) (thesis 6.14)."""

    model_config = ConfigDict(extra="forbid")

    L: list[list[FiniteFloat]] = Field(description="(m, rank) real matrix, one row per output")
    kappa: list[PositiveFloat] = Field(description="(m,) positive diagonal, one value per output")

    @model_validator(mode="after")
    def _check_shape(self) -> "CoregionalizationSpec":
        if len(self.L) != len(self.kappa):
            raise ValueError(f"L has {len(self.L)} rows but kappa has {len(self.kappa)} entries (one per output)")
        if len({len(row) for row in self.L}) > 1:
            raise ValueError("every row of L must have the same length (the rank)")
        return self


class LMCPolicySpec(ComponentSpec):
    """Multi-output GP policy, linear model of coregionalisation: cov(f_i(x), f_j(x')) = sum_q B_q[i, j] k_q(x, x') with learnt B_q = L_q L_q^T + diag(kappa_q) (thesis 6.14-6.15).

    Fix the latent kernels' variance (``fixed: [variance]``): B_q carries the output scale.
    """

    kind: ClassVar[str] = "policy"
    type: Literal["lmc"] = "lmc"
    kernels: list[Component("kernel")] = Field(  # type: ignore[valid-type]
        min_length=1, description="the Q latent kernels k_q"
    )
    rank: NonNegativeInt = Field(1, description="columns of each L_q (rank of B_q minus its diagonal)")
    noise: PositiveFloat | list[PositiveFloat] = Field(
        0.01, description="noise variance, one for all outputs or one per output (normalised units if normalize_y)"
    )
    coregionalization: list[CoregionalizationSpec] | None = Field(
        None, description="starting values {L, kappa} per latent kernel; null: from the empirical output covariance"
    )
    optimize: Optimize = True
    restarts: Restarts = 2
    normalize_y: NormalizeY = True
    replication: Replication = "auto"
    noise_fixed: bool = Field(False, description="keep the noise variances at their given values")
    noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the noise variances while optimising"
    )
    kappa_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-6, 1e5), description="[lower, upper] bounds of the entries of kappa_q"
    )
    maxiter: MaxIter = 200
    seed: NonNegativeInt = Field(0, description="seed of the random restarts and of the starting L_q")

    @model_validator(mode="after")
    def _check(self) -> "LMCPolicySpec":
        _check_bounds("noise_bounds", self.noise_bounds)
        _check_bounds("kappa_bounds", self.kappa_bounds)
        check_inside(self, "noise", "noise_bounds")
        if self.coregionalization is not None:
            if len(self.coregionalization) != len(self.kernels):
                raise ValueError(
                    f"coregionalization has {len(self.coregionalization)} entries for {len(self.kernels)} kernels"
                )
            for q, c in enumerate(self.coregionalization):
                if c.L and len(c.L[0]) != self.rank:
                    raise ValueError(f"coregionalization[{q}].L has {len(c.L[0])} columns but rank is {self.rank}")
            if len({len(c.kappa) for c in self.coregionalization}) > 1:
                raise ValueError("every coregionalization entry must have one kappa per output (same length)")
            for q in range(len(self.coregionalization)):
                check_inside(self, "kappa", "kappa_bounds", loc=("coregionalization", q, "kappa"))
        return self

    def size_problems(self, columns: list[str], outputs: list[str]) -> list[tuple[tuple[Any, ...], str]]:
        """(location, message) of the settings whose size does not fit the task's ``outputs`` (names)
        (``noise``: 1 or one per output; each ``coregionalization`` ``L`` and ``kappa``: one row /
        value per output), for ``lfdkit validate``; the same sizes are checked at fit."""
        m = len(outputs)
        named = f"{m} output(s) ({', '.join(outputs)})"
        problems: list[tuple[tuple[Any, ...], str]] = []
        if isinstance(self.noise, list) and len(self.noise) not in (1, m):
            problems.append((("noise",), f"{len(self.noise)} values given for the {named}; give one (for every "
                                         f"output) or {m} (one per output)"))
        for q, c in enumerate(self.coregionalization or []):
            if len(c.L) != m:
                problems.append((("coregionalization", q, "L"), f"{len(c.L)} row(s) given for the {named}; "
                                 f"give {m} rows (one per output) of {self.rank} column(s) (rank)"))
            if len(c.kappa) != m:
                problems.append((("coregionalization", q, "kappa"), f"{len(c.kappa)} value(s) given for the "
                                 f"{named}; give {m} (one per output)"))
        return problems

    def build(self) -> Any:
        from lfdkit.policies.lmc import LMCPolicy

        coreg = None
        if self.coregionalization is not None:
            coreg = [{"L": c.L, "kappa": c.kappa} for c in self.coregionalization]
        return LMCPolicy(
            kernels=[k.build() for k in self.kernels],
            rank=self.rank,
            noise=self.noise,
            coregionalization=coreg,
            kappa_bounds=self.kappa_bounds,
            **gp_settings(self),
        )


class DerivativeGPPolicySpec(ComponentSpec):
    """Exact GP policy, one GP per output, trained on values and derivative observations (e.g. velocities) and predicting both with their uncertainty (thesis 6.17-6.25).

    ``fit(X, Y, dY=, dX=)`` takes derivatives with respect to input column ``derivative_dim``;
    ``predict_derivative(Xs)`` returns their predictive distribution.
    """

    kind: ClassVar[str] = "policy"
    type: Literal["gp_derivative"] = "gp_derivative"
    kernel: Component("kernel") = Field(  # type: ignore[valid-type]
        description="covariance function: se, matern (nu 2.5), rq, linear, constant, or sum/product/anova of them on "
        "the derivative column (other kernels only on other columns)"
    )
    derivative_dim: NonNegativeInt | None = Field(
        None, description="input column the derivatives are taken with respect to (default: the column of the "
                          "task's derivatives.wrt, else 0)")
    noise: PositiveFloat = Field(0.01, description="value noise variance (normalised units if normalize_y)")
    derivative_noise: PositiveFloat = Field(
        0.01, description="derivative noise variance ((normalised) output units per input unit, squared)"
    )
    optimize: Optimize = True
    restarts: Restarts = 3
    normalize_y: bool = Field(True, description="standardise each output (values; derivatives scaled alike)")
    replication: Replication = "auto"
    noise_fixed: bool = Field(False, description="keep the value noise variance at its given value")
    noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the value noise variance"
    )
    derivative_noise_fixed: bool = Field(False, description="keep the derivative noise variance at its given value")
    derivative_noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the derivative noise variance"
    )
    warm_start: bool = Field(
        True, description="also start each output from a fit on its values alone (derivative noise at the residual of the "
        "derivative data about it) and keep the better fit"
    )
    maxiter: MaxIter = 200
    seed: Seed = 0

    @model_validator(mode="after")
    def _check(self) -> "DerivativeGPPolicySpec":
        _check_bounds("noise_bounds", self.noise_bounds)
        _check_bounds("derivative_noise_bounds", self.derivative_noise_bounds)
        check_inside(self, "noise", "noise_bounds")
        check_inside(self, "derivative_noise", "derivative_noise_bounds")
        return self

    def build(self) -> Any:
        from lfdkit.policies.derivative import DerivativeGPPolicy

        return DerivativeGPPolicy(
            kernel=self.kernel.build(),
            noise=self.noise,
            derivative_noise=self.derivative_noise,
            derivative_dim=self.derivative_dim,
            derivative_noise_fixed=self.derivative_noise_fixed,
            derivative_noise_bounds=self.derivative_noise_bounds,
            warm_start=self.warm_start,
            **gp_settings(self),
        )


@hookimpl
def lfdkit_register_policys() -> list[type]:
    return [LMCPolicySpec, DerivativeGPPolicySpec]
