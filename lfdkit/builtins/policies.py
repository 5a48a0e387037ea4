"""Built-in policy specs (kind ``policy``)."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from lfdkit import hookimpl
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import MAX_ITER, MAX_RESTARTS, NonNegativeInt, PositiveFloat, PositiveInt

# Settings of the GP policy specs (here and in lfdkit.builtins.multioutput): the same name, type
# and description in each; the defaults are given per spec.
Optimize = Annotated[bool, Field(description="fit hyperparameters by maximising the log marginal likelihood")]
Restarts = Annotated[NonNegativeInt, Field(le=MAX_RESTARTS, description="extra random restarts of the optimiser")]
NormalizeY = Annotated[bool, Field(description="standardise each output before fitting")]
Replication = Annotated[Literal["auto", "off"], Field(description="exploit replicated inputs (thesis 6.5): rows equal within "
                                                     "1e-12 of each input column's range, snapped to one; off: the plain GP")]
MaxIter = Annotated[PositiveInt, Field(le=MAX_ITER, description="L-BFGS-B iterations per start")]
Seed = Annotated[NonNegativeInt, Field(description="seed of the random restarts")]


def check_bounds(name: str, bounds: tuple[float, float]) -> None:
    lo, hi = bounds
    if not lo < hi:
        raise ValueError(f"{name}: lower {lo} must be below upper {hi}")


#: Relative slack of :func:`check_inside` (that of the hyperparameters, ``lfdkit.gp.params.BOUNDS_RTOL``).
_BOUNDS_RTOL = 1e-9


def setting_error(spec: Any, loc: tuple[Any, ...], message: str) -> ValidationError:
    """A validation error of the setting at ``loc`` inside ``spec`` (reported at that setting,
    e.g. ``policy.noise``, not at the whole policy)."""
    value: Any = spec
    for part in loc:
        value = value[part] if isinstance(part, int) else getattr(value, part, None)
    error = InitErrorDetails(type=PydanticCustomError("lfdkit_setting", message), loc=loc, input=value)
    return ValidationError.from_exception_data(type(spec).__name__, [error])


def check_inside(spec: Any, name: str, bounds_name: str, loc: tuple[Any, ...] | None = None) -> None:
    """Raise :func:`setting_error` when the starting value(s) of setting ``name`` (a number or a list)
    lie outside the ``[lower, upper]`` of setting ``bounds_name`` (checked, like a hyperparameter's
    bounds, before anything is fitted)."""
    value = spec
    for part in loc or (name,):
        value = value[part] if isinstance(part, int) else getattr(value, part)
    lo, hi = getattr(spec, bounds_name)
    values = value if isinstance(value, list) else [value]
    bad = [v for v in values if v < lo * (1 - _BOUNDS_RTOL) or v > hi * (1 + _BOUNDS_RTOL)]
    if bad:
        shown = value if not isinstance(value, list) else (bad if len(bad) < len(values) else value)
        given = (loc or (name,))[0] in spec.model_fields_set
        # a default value is reported at the bounds, the setting the task file gives
        raise setting_error(spec, (loc or (name,)) if given else (bounds_name,),
                            f"{name} {shown}{'' if given else ' (the default)'} lies outside {bounds_name} "
                            f"[{lo:g}, {hi:g}]; give a {name} inside them or widen {bounds_name}")


def gp_settings(spec: Any) -> dict[str, Any]:
    """The keyword arguments of a GP policy class that every GP policy spec has."""
    names = ("optimize", "restarts", "normalize_y", "replication", "noise_fixed", "noise_bounds", "maxiter", "seed")
    return {name: getattr(spec, name) for name in names}


class GPPolicySpec(ComponentSpec):
    """Exact Gaussian-process policy, one GP per output (thesis ch. 3, 6.1)."""

    kind: ClassVar[str] = "policy"
    type: Literal["gp"] = "gp"
    kernel: Component("kernel") = Field(description="covariance function")  # type: ignore[valid-type]
    noise: PositiveFloat = Field(0.01, description="observation noise variance (in normalised units if normalize_y)")
    optimize: Optimize = True
    restarts: Restarts = 3
    normalize_y: NormalizeY = True
    replication: Replication = "auto"
    noise_fixed: bool = Field(False, description="keep the noise variance at its given value")
    noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the noise variance while optimising"
    )
    maxiter: MaxIter = 200
    seed: Seed = 0
    uncertainty: Component("uncertainty") | None = Field(  # type: ignore[valid-type]
        None, description="task-uncertainty model (default: homoscedastic, the noise above)")

    @model_validator(mode="after")
    def _check_bounds(self) -> "GPPolicySpec":
        check_bounds("noise_bounds", self.noise_bounds)
        check_inside(self, "noise", "noise_bounds")
        return self

    def build(self) -> Any:
        from lfdkit.policies.gp import GPPolicy

        policy = GPPolicy(kernel=self.kernel.build(), noise=self.noise, **gp_settings(self))
        return policy if self.uncertainty is None else self.uncertainty.build().make_policy(policy)


class SparseGPPolicySpec(ComponentSpec):
    """Sparse (inducing-point) GP policy for many unique inputs, one per output (Titsias' collapsed
    bound; docs/sparse.md)."""

    kind: ClassVar[str] = "policy"
    type: Literal["sparse_gp"] = "sparse_gp"
    kernel: Component("kernel") = Field(description="covariance function (no White term)")  # type: ignore[valid-type]
    noise: PositiveFloat = Field(0.01, description="observation noise variance (in normalised units if normalize_y)")
    inducing: PositiveInt = Field(256, le=10_000, description="inducing inputs per output (chosen by greedy variance)")
    learn_inducing: bool = Field(True, description="optimise the inducing inputs (not in integer or categorical "
                                                   "columns) with the hyperparameters")
    optimize_rows: NonNegativeInt = Field(5000, description="hyperparameters are fitted on a seeded random subset of "
                                                            "this many rows (0: all); the posterior uses every row")
    optimize: bool = Field(True, description="fit hyperparameters (and inducing inputs) by maximising the collapsed "
                                             "variational bound")
    normalize_y: NormalizeY = True
    noise_fixed: bool = Field(False, description="keep the noise variance at its given value")
    noise_bounds: tuple[PositiveFloat, PositiveFloat] = Field(
        (1e-5, 1e5), description="[lower, upper] bounds of the noise variance while optimising"
    )
    maxiter: PositiveInt = Field(100, le=MAX_ITER, description="L-BFGS-B iterations (one start)")
    seed: Seed = Field(0, description="seed of the optimisation subset and of the greedy-variance candidates")
    jitter: PositiveFloat = Field(1e-8, le=1e-2, description="relative jitter of K(Z, Z) (times its mean diagonal)")
    progress: bool = Field(True, description="print progress lines for fits on 20,000 rows or more")

    @model_validator(mode="after")
    def _check_bounds(self) -> "SparseGPPolicySpec":
        check_bounds("noise_bounds", self.noise_bounds)
        check_inside(self, "noise", "noise_bounds")
        return self

    def build(self) -> Any:
        from lfdkit.policies.sparse import SparseGPPolicy

        names = ("inducing", "learn_inducing", "optimize_rows", "optimize", "normalize_y", "noise_fixed",
                 "noise_bounds", "maxiter", "seed", "jitter", "progress")
        return SparseGPPolicy(kernel=self.kernel.build(), noise=self.noise, **{n: getattr(self, n) for n in names})


@hookimpl
def lfdkit_register_policys() -> list[type]:
    return [GPPolicySpec, SparseGPPolicySpec]
