"""Kernel spec bases (kind ``kernel``): the task-file side every kernel spec builds on.

:class:`KernelSpecBase` is the base of every kernel spec (it stamps the spec's ``type`` onto the
kernel it builds, the one source of a kernel's type name); :class:`KernelSpec` adds the common keys
of every kernel mapping:

- ``active_dims``: the input columns the kernel sees (default: all);
- ``fixed``: names of hyperparameters never optimised, e.g. ``[variance]``;
- ``bounds``: name -> ``[lower, upper]`` on the positive value (default ``[1e-5, 1e5]``);
- ``priors``: name -> ``{type: lognormal|gamma|halfnormal, ...}`` (see :mod:`lfdkit.gp.priors`);
- ``transform``: ``exp`` or ``softplus``.

This is core plumbing (no hook implementations): the built-in kernels
(:mod:`lfdkit.builtins.kernels`) and plugin packages (through :mod:`lfdkit.plugin`) import it.
"""

from __future__ import annotations

import functools
from typing import Annotated, Any, Callable, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.types import FiniteFloat, PositiveFloat


def _stamping(build: Callable[..., Any]) -> Callable[..., Any]:
    """``build`` that records the spec's ``type`` on the kernel it returns (``kernel.type_name``)."""

    @functools.wraps(build)
    def wrapper(self: "KernelSpecBase", *args: Any, **kwargs: Any) -> Any:
        kernel = build(self, *args, **kwargs)
        stamp = getattr(kernel, "_set_type_name", None)
        if callable(stamp):  # a lfdkit.gp.kernels.base.Kernel
            stamp(self.type)
        return kernel

    wrapper.__lfdkit_stamps_type__ = True  # type: ignore[attr-defined]
    return wrapper


class KernelSpecBase(ComponentSpec):
    """Base of every kernel spec (kind ``kernel``), with or without the common keys.

    The kernel its ``build()`` returns gets the spec's ``type`` as its type name, so that
    ``kernel.to_spec()`` names the registered type without the runtime class repeating it.
    """

    kind: ClassVar[str] = "kernel"

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        build = cls.__dict__.get("build")
        if build is not None and not getattr(build, "__lfdkit_stamps_type__", False):
            setattr(cls, "build", _stamping(build))


Lengthscale = PositiveFloat | list[PositiveFloat]


class _Prior(BaseModel):
    model_config = ConfigDict(extra="forbid")


class LogNormalPriorSpec(_Prior):
    """Prior on a positive hyperparameter: log(value) ~ N(loc, scale^2)."""

    type: Literal["lognormal"]
    loc: FiniteFloat = 0.0
    scale: PositiveFloat = 1.0


class GammaPriorSpec(_Prior):
    """Prior on a positive hyperparameter: Gamma(concentration, rate), mean concentration / rate."""

    type: Literal["gamma"]
    concentration: PositiveFloat = 2.0
    rate: PositiveFloat = 1.0


class HalfNormalPriorSpec(_Prior):
    """Prior on a positive hyperparameter: |N(0, scale^2)|."""

    type: Literal["halfnormal"]
    scale: PositiveFloat = 1.0


def not_empty_active_dims(active_dims: list[int] | None) -> list[int] | None:
    """``active_dims`` checked to name at least one column (``[]`` would let a kernel see nothing)."""
    if active_dims is not None and not active_dims:
        raise ValueError("active_dims is empty: list at least one input column, or leave active_dims out "
                         "for all columns")
    return active_dims


PriorSpec = Annotated[LogNormalPriorSpec | GammaPriorSpec | HalfNormalPriorSpec, Field(discriminator="type")]


class KernelSpec(KernelSpecBase):
    """Base of kernel specs with the common keys of every kernel mapping: ``active_dims``,
    ``fixed``, ``bounds``, ``priors``, ``transform`` (checked against ``hyperparameters``).

    Plugin kernels subclass it too, list their hyperparameter names in ``hyperparameters`` (the
    names the runtime kernel declares with :meth:`~lfdkit.gp.kernels.base.Kernel.add_hyperparameter`)
    and pass ``**self.common_kwargs()`` to their :class:`~lfdkit.gp.kernels.base.Kernel` subclass.
    """

    #: names of the hyperparameters (for ``fixed`` / ``bounds`` validation)
    hyperparameters: ClassVar[tuple[str, ...]] = ()

    active_dims: list[int] | None = Field(None, description="input columns this kernel sees (default: all)")
    fixed: list[str] = Field(default_factory=list, description="hyperparameters that are not optimised")
    bounds: dict[str, tuple[PositiveFloat, PositiveFloat]] = Field(
        default_factory=dict, description="hyperparameter -> [lower, upper] bounds (default [1e-5, 1e5])"
    )
    priors: dict[str, PriorSpec] = Field(
        default_factory=dict,
        description="hyperparameter -> prior {type: lognormal (loc, scale) | gamma (concentration, rate) | "
        "halfnormal (scale)}; the fit then maximises LML + log prior",
    )

    transform: Literal["exp", "softplus"] = Field(
        "exp", description="positivity transform the optimiser works through: exp (log space) or softplus")

    @model_validator(mode="after")
    def _check_names(self) -> "KernelSpec":
        known = set(self.hyperparameters)
        for name in list(self.fixed) + list(self.bounds) + list(self.priors):
            if name not in known:
                raise ValueError(f"unknown hyperparameter {name!r}; this kernel has {', '.join(sorted(known)) or 'none'}")
        for name, (lo, hi) in self.bounds.items():
            if not lo < hi:
                raise ValueError(f"bounds of {name!r}: lower {lo} must be below upper {hi}")
        if self.active_dims is not None and any(i < 0 for i in self.active_dims):
            raise ValueError("active_dims must be column indices >= 0")
        return self

    @field_validator("active_dims")
    @classmethod
    def _active_dims_not_empty(cls, value: list[int] | None) -> list[int] | None:
        return not_empty_active_dims(value)

    def common_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~lfdkit.gp.kernels.base.Kernel` from the common keys."""
        from lfdkit.gp.priors import prior_from_spec

        priors = {n: prior_from_spec(p.model_dump()) for n, p in self.priors.items()}
        return {"active_dims": self.active_dims, "fixed": self.fixed, "bounds": self.bounds, "priors": priors,
                "transform": self.transform}

    _common = common_kwargs
