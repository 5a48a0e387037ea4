"""Built-in specs of the structured kernels (kind ``kernel``): SE(3) poses, integer and
categorical task variables, and the ANOVA composition (thesis 6.1.3, 6.3).

============================  ===========================================  ================
``type``                      kernel                                        thesis
============================  ===========================================  ================
``se3``                       stationary (SE / Matérn) on the pose distance  (6.31), (6.33)
``se3_dot``                   dot product on canonical poses                 (6.29)
``integer``                   a real kernel on warped integers               (6.66)-(6.67)
``cosine``                    cosine kernel                                  (6.68)
``compound_symmetry``         compound symmetry over category codes          (6.69)
``group_compound_symmetry``   group compound symmetry                        (6.70)-(6.71)
``anova``                     prod (1 + k_i) - 1 over child kernels          (6.75)
============================  ===========================================  ================

Sums (6.73) and products (6.74) across input dimensions are the core ``sum`` and ``product``
kernels; any of these nest in any other in a task file. Each kernel sees the input columns of
its ``active_dims``; the columns are the task's ``inputs`` in order. :func:`lfdkit.spec.input_names.resolve_input_names`
turns input *names* in ``active_dims`` into those column numbers (and fills the ``levels`` of a
compound-symmetry kernel from a categorical input), for a task loader to apply to the raw
policy mapping before validation.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from lfdkit import hookimpl
from lfdkit.spec.kernel import KernelSpec
from lfdkit.spec.base import Component
from lfdkit.spec.types import FiniteFloat, NonNegativeFloat, PositiveFloat, PositiveInt

Lengthscale = PositiveFloat | list[PositiveFloat]
#: Columns of an ``se3`` input variable: axis-angle (3) then translation (3).
Rho = tuple[NonNegativeFloat, NonNegativeFloat]


#: Same common fields (active_dims, fixed, bounds, priors) and checks as the real kernels.
_StructuredSpec = KernelSpec


def _check_rho(rho: tuple[float, float]) -> tuple[float, float]:
    if abs(rho[0] + rho[1] - 1.0) > 1e-9:
        raise ValueError(f"rho must be two weights >= 0 that sum to 1 (rotation, translation), got {list(rho)}")
    return rho


# --------------------------------------------------------------------------- SE(3)
class SE3Spec(_StructuredSpec):
    """Stationary kernel over poses (axis-angle, translation: 6 columns; 3 for rotations only) on the
    distance sqrt(rho1 d_rot^2 + rho2 |v - v'|^2) (6.31); form se is (6.33). The default metric chordal
    (d_rot = 2 sin(d_geo / 2)) is positive definite for every lengthscale; so3 (the geodesic angle) and
    quaternion ((6.30); except Matérn 1/2) are not at any lengthscale and need allow_indefinite: true,
    which bounds the lengthscale by limit * sqrt(rho1) (limit in radians: so3 SE 0.45, Matérn 1/2 0.4,
    3/2 0.3, 5/2 0.3; quaternion SE 0.95, 3/2 1.1, 5/2 0.85; see docs/kernels.md)."""

    #: (metric, profile) pairs positive definite for every lengthscale; the same set as
    #: lfdkit.gp.kernels.se3.POSITIVE_DEFINITE (kept here so that validation does not import torch).
    positive_definite: ClassVar[frozenset[tuple[str, str | float]]] = frozenset(
        {("chordal", "se"), ("chordal", 0.5), ("chordal", 1.5), ("chordal", 2.5), ("quaternion", 0.5)})

    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["se3"] = "se3"
    form: Literal["se", "matern"] = Field("se", description="profile: squared exponential or Matérn")
    nu: Literal[0.5, 1.5, 2.5] = Field(2.5, description="Matérn smoothness (form matern)")
    lengthscale: PositiveFloat | None = Field(
        None, description="lengthscale of the pose distance (radians for rotations); default 0.2, "
                          "clipped into its bounds (with allow_indefinite: at most limit * sqrt(rho1))")
    variance: PositiveFloat = Field(1.0, description="signal variance")
    rho: Rho = Field((0.5, 0.5), description="(rotation, translation) weights of (6.31), >= 0, sum 1; not optimised")
    # before metric: the metric's check reads it
    allow_indefinite: bool = Field(
        False, description="accept a metric and form that are not positive definite (so3; quaternion except "
                           "Matérn 1/2)")
    metric: Literal["chordal", "so3", "quaternion"] = Field(
        "chordal", description="rotation distance: chordal 2 sin(d_geo/2) (positive definite), so3 geodesic angle "
                               "of R^T R' or quaternion ((6.30) as printed); see docs/kernels.md"
    )

    @model_validator(mode="after")
    def _rho_sum(self) -> "SE3Spec":
        _check_rho(self.rho)
        return self

    @field_validator("metric")
    @classmethod
    def _positive_definite(cls, metric: str, info: ValidationInfo) -> str:
        """A metric given with a form that is not positive definite needs ``allow_indefinite``
        (the default metric is positive definite, so the error points at the ``metric`` line)."""
        data = info.data
        if not {"form", "nu", "rho", "allow_indefinite"} <= set(data):
            return metric  # an earlier field failed and is reported on its own
        form, nu = data["form"], float(data["nu"])
        key = (metric, "se" if form == "se" else nu)
        if key not in cls.positive_definite and data["rho"][0] > 0 and not data["allow_indefinite"]:
            name = "SE" if form == "se" else f"Matérn {nu:g}"
            raise ValueError(f"metric {metric} with form {form} ({name}) is not positive definite at any "
                             f"lengthscale; use metric: chordal (the default, positive definite for every "
                             f"lengthscale) or set allow_indefinite: true (see docs/kernels.md)")
        return metric

    def build(self) -> Any:
        from lfdkit.gp.kernels.se3 import SE3Stationary

        return SE3Stationary(form=self.form, nu=self.nu, lengthscale=self.lengthscale, variance=self.variance,
                             rho=self.rho, metric=self.metric, allow_indefinite=self.allow_indefinite,
                             **self._common())


class SE3DotSpec(_StructuredSpec):
    """Dot product on canonical poses (6.29): bias + variance * (rho1 <r, r'> + rho2 <v, v'>)."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("variance", "bias")
    type: Literal["se3_dot"] = "se3_dot"
    variance: PositiveFloat = Field(1.0, description="scale of the dot product")
    bias: NonNegativeFloat = Field(0.0, description="sigma_0^2; 0 means no bias term")
    rho: Rho = Field((0.5, 0.5), description="(rotation, translation) weights, >= 0, sum 1; not optimised")

    @model_validator(mode="after")
    def _rho_sum(self) -> "SE3DotSpec":
        _check_rho(self.rho)
        return self

    def build(self) -> Any:
        from lfdkit.gp.kernels.se3 import SE3Dot

        return SE3Dot(variance=self.variance, bias=self.bias, rho=self.rho, **self._common())


# --------------------------------------------------------------------------- integers
class _Warp(BaseModel):
    model_config = ConfigDict(extra="forbid")

    def settings(self) -> dict[str, Any]:
        return self.model_dump(exclude={"type"})


class IdentityWarp(_Warp):
    """F(i) = i."""

    type: Literal["identity"] = "identity"


class PiecewiseLinearWarp(_Warp):
    """F linear between the knots, F(knot_0) = 0, with positive learnt increments."""

    type: Literal["piecewise_linear"] = "piecewise_linear"
    knots: list[FiniteFloat] = Field(min_length=2, description="strictly increasing integer knots, e.g. the levels")
    increments: list[PositiveFloat] | None = Field(
        None, description="F(knot_j+1) - F(knot_j), hyperparameters (default: the knot spacing)"
    )

    @model_validator(mode="after")
    def _check(self) -> "PiecewiseLinearWarp":
        if any(b <= a for a, b in zip(self.knots, self.knots[1:])):
            raise ValueError("knots must be strictly increasing")
        if self.increments is not None and len(self.increments) != len(self.knots) - 1:
            raise ValueError(f"{len(self.knots)} knots need {len(self.knots) - 1} increments")
        return self


class UniformWarp(_Warp):
    """F = CDF of the uniform distribution on [low, high]."""

    type: Literal["uniform"] = "uniform"
    low: FiniteFloat = Field(0.0, description="lower end (F = 0)")
    high: FiniteFloat = Field(1.0, description="upper end (F = 1)")

    @model_validator(mode="after")
    def _check(self) -> "UniformWarp":
        if not self.high > self.low:
            raise ValueError("high must be above low")
        return self


class NormalWarp(_Warp):
    """F = CDF of the normal distribution N(mean, std^2)."""

    type: Literal["normal"] = "normal"
    mean: FiniteFloat = Field(0.0, description="mean")
    std: PositiveFloat = Field(1.0, description="standard deviation")


class LognormalWarp(_Warp):
    """F = CDF of the lognormal distribution (log i ~ N(mu, sigma^2)); F = 0 for i <= 0."""

    type: Literal["lognormal"] = "lognormal"
    mu: FiniteFloat = Field(0.0, description="mean of log i")
    sigma: PositiveFloat = Field(1.0, description="standard deviation of log i")


Warp = Annotated[IdentityWarp | PiecewiseLinearWarp | UniformWarp | NormalWarp | LognormalWarp,
                 Field(discriminator="type")]


class IntegerSpec(_StructuredSpec):
    """A real kernel on warped integers, k(i, i') = kernel(F(i), F(i')) (6.67); inputs are rounded."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("increments",)
    contract_example: ClassVar[dict[str, Any]] = {
        "type": "integer", "warp": {"type": "piecewise_linear", "knots": [2, 3, 4, 5, 6]},
        "kernel": {"type": "se", "lengthscale": 1.5},
    }
    type: Literal["integer"] = "integer"
    warp: Warp = Field(default_factory=IdentityWarp, description="order-preserving warping F (6.66)")
    kernel: Component("kernel") = Field(description="kernel on the warped values")  # type: ignore[valid-type]
    round: bool = Field(True, description="round inputs to the nearest integer before warping")

    def build(self) -> Any:
        from lfdkit.gp.kernels.integer import IntegerKernel

        settings = self.warp.settings()
        return IntegerKernel(self.kernel.build(), self.warp.type, round=self.round, **settings, **self._common())


class CosineSpec(_StructuredSpec):
    """Cosine kernel (6.68), variance * cos(beta (x - x')); beta bounded to (1e-5, pi] by default."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("beta", "variance")
    type: Literal["cosine"] = "cosine"
    beta: Lengthscale = Field(1.0, description="frequency, one value or one per column")
    variance: PositiveFloat = Field(1.0, description="signal variance")

    def build(self) -> Any:
        from lfdkit.gp.kernels.integer import Cosine

        return Cosine(beta=self.beta, variance=self.variance, **self._common())


# --------------------------------------------------------------------------- categories
class CompoundSymmetrySpec(_StructuredSpec):
    """Compound symmetry (6.69) on category codes: K = shared_variance J + category_variance (I - J/m),
    PSD for every value; v = shared + category (1 - 1/m), c = shared - category / m."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("shared_variance", "category_variance")
    type: Literal["compound_symmetry"] = "compound_symmetry"
    levels: PositiveInt | list[str] | None = Field(
        None, description="the categories (or their number m); without it covariances are >= 0 only"
    )
    shared_variance: PositiveFloat = Field(0.5, description="variance common to all categories")
    category_variance: PositiveFloat = Field(1.0, description="variance specific to each category")

    def build(self) -> Any:
        from lfdkit.gp.kernels.categorical import CompoundSymmetry

        m = len(self.levels) if isinstance(self.levels, list) else self.levels
        return CompoundSymmetry(levels=m, shared_variance=self.shared_variance,
                                category_variance=self.category_variance, **self._common())


class GroupCompoundSymmetrySpec(_StructuredSpec):
    """Group compound symmetry (6.70)-(6.71): K = Z C Z^T + sum_g w_g P_g, C from group variances and
    spherical angles; PSD for every value."""

    hyperparameters: ClassVar[tuple[str, ...]] = ("group_variance", "within_variance", "angles")
    contract_example: ClassVar[dict[str, Any]] = {
        "type": "group_compound_symmetry", "groups": [0, 0, 1, 1, 1, 2], "angles": [1.0, 2.0, 0.7],
    }
    type: Literal["group_compound_symmetry"] = "group_compound_symmetry"
    groups: list[Annotated[int, Field(strict=True, ge=0)]] = Field(
        min_length=1, description="group 0..G-1 of each category code 0..m-1"
    )
    group_variance: PositiveFloat | list[PositiveFloat] = Field(1.0, description="(G) variances of the group means")
    within_variance: PositiveFloat | list[PositiveFloat] = Field(1.0, description="(G) variances within each group")
    angles: list[Annotated[float, Field(strict=True, gt=0, lt=math.pi)]] | None = Field(
        None, description="G(G-1)/2 angles in (0, pi) of the group correlations (default pi/2: uncorrelated)"
    )

    @model_validator(mode="after")
    def _check_groups(self) -> "GroupCompoundSymmetrySpec":
        G = max(self.groups) + 1
        if set(self.groups) != set(range(G)):
            raise ValueError(f"groups must use every group 0..{G - 1}")
        for name in ("group_variance", "within_variance"):
            v = getattr(self, name)
            if isinstance(v, list) and len(v) != G:
                raise ValueError(f"{name} needs {G} values, one per group")
        if self.angles is not None and len(self.angles) != G * (G - 1) // 2:
            raise ValueError(f"angles needs {G * (G - 1) // 2} values for {G} groups")
        return self

    def build(self) -> Any:
        from lfdkit.gp.kernels.categorical import GroupCompoundSymmetry

        return GroupCompoundSymmetry(self.groups, group_variance=self.group_variance,
                                     within_variance=self.within_variance, angles=self.angles, **self._common())


# --------------------------------------------------------------------------- ANOVA
class AnovaSpec(_StructuredSpec):
    """ANOVA composition (6.75): prod_i (1 + k_i) - 1, every interaction order (or up to max_order).

    With ``order_variances`` each order n is weighted by its own learnt sigma_n^2 (additive GPs,
    Duvenaud et al. 2011), so maximum likelihood can shift weight between the sum-like and the
    product-like parts.
    """

    hyperparameters: ClassVar[tuple[str, ...]] = ("order_variances",)
    contract_example: ClassVar[dict[str, Any]] = {
        "type": "anova",
        "kernels": [{"type": "se", "active_dims": [0]},
                    {"type": "integer", "warp": {"type": "uniform", "low": 2, "high": 6},
                     "kernel": {"type": "cosine", "beta": 2.0}, "active_dims": [1]},
                    {"type": "compound_symmetry", "levels": 4, "active_dims": [2]}],
    }
    type: Literal["anova"] = "anova"
    kernels: list[Component("kernel")] = Field(min_length=1, description="the kernels combined")  # type: ignore[valid-type]
    max_order: PositiveInt | None = Field(None, description="highest interaction order kept (default: all)")
    order_variances: list[PositiveFloat] | None = Field(
        None, description="initial weights of the interaction orders 1..q (q = max_order or the number of "
                          "kernels), learnt; default: unweighted, exactly (6.75)")

    @model_validator(mode="after")
    def _check_orders(self) -> "AnovaSpec":
        if self.order_variances is not None:
            q = min(self.max_order or len(self.kernels), len(self.kernels))
            if len(self.order_variances) != q:
                raise ValueError(f"order_variances needs {q} values (one per interaction order 1..{q}), "
                                 f"got {len(self.order_variances)}")
        elif self.fixed or self.bounds:
            raise ValueError("fixed/bounds name order_variances, which is only there when order_variances is given")
        return self

    def build(self) -> Any:
        from lfdkit.gp.kernels.anova import Anova

        return Anova([k.build() for k in self.kernels], max_order=self.max_order,
                     order_variances=self.order_variances, **self._common())


@hookimpl
def lfdkit_register_kernels() -> list[type]:
    return [SE3Spec, SE3DotSpec, IntegerSpec, CosineSpec, CompoundSymmetrySpec, GroupCompoundSymmetrySpec, AnovaSpec]
