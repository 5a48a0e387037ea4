"""Built-in adaptation specs (kind ``adaptation``): operators returning a new policy.

From Python::

    adapted = lfdkit.build("adaptation", {"type": "via_points",
                                          "points": [{"input": 0.5, "output": [0.1, None]}]}).apply(policy)
    combined = lfdkit.build("adaptation", {"type": "product"}).apply(policy_a, policy_b)
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from lfdkit import hookimpl
from lfdkit.builtins.uncertainties import Correlation, WhiteCorrelationSpec
from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.kinds import AdaptationSpec
from lfdkit.spec.types import FiniteFloat, PositiveFloat


def spike_reasons(policy: Any, before: Any) -> list[str]:
    """Why via-points applied after the adaptations ``before`` to the policy of spec ``policy``
    can only move the queries at their own inputs (a one-sample spike), for ``lfdkit validate``:
    a policy kernel that is white noise only (:func:`lfdkit.adaptation.via_points.white_only`),
    or an earlier ``product`` with ``joint: false``, whose points are independent."""
    from lfdkit.adaptation.via_points import white_only

    reasons = []
    kernels = [("kernel", policy.kernel)] if hasattr(policy, "kernel") else \
        [(f"kernels[{q}]", k) for q, k in enumerate(getattr(policy, "kernels", None) or [])]
    built = []
    for where, spec in kernels:
        try:
            built.append((where, spec.build()))
        except Exception:  # noqa: BLE001 - a kernel that does not build is reported by validation itself
            return []
    if built and all(white_only(k) for _, k in built):
        where = ", ".join(f"policy.{w}" for w, _ in built)
        reasons.append(f"the policy's kernel ({where}) is white noise only: nothing correlates one input with "
                       f"another, so a via-point can only set the output at its own input (a one-sample "
                       f"spike); use a smooth kernel (se, matern, ...) over the inputs it should move")
    for i, spec in enumerate(before):
        if getattr(spec, "type", None) == "product" and not getattr(spec, "joint", True):
            reasons.append(f"it adapts the product of adapt[{i}], which has joint: false: that product's "
                           f"points are independent, so a via-point can only set the output at its own "
                           f"input (a one-sample spike); set joint: true there")
    return reasons


class ViaPointSpec(BaseModel):
    """One via-point: ``input`` (a number or one per input column; a categorical input takes its
    level name, e.g. ``[1.0, 0.25, right]``, or its level code), ``output`` (one value per
    output, ``null`` = unconstrained), optional ``variance`` (one, or one per output)."""

    model_config = ConfigDict(extra="forbid")
    input: FiniteFloat | str | list[FiniteFloat | str] = Field(
        description="one value per input column: a number, or a level name of a categorical input (or its code)")
    output: list[FiniteFloat | None]
    variance: PositiveFloat | list[PositiveFloat] | None = None


class VarianceProfileSpec(BaseModel):
    """Smooth variance profile sigma_v^2(x) over input column 0, interpolated log-linearly."""

    model_config = ConfigDict(extra="forbid")
    inputs: list[FiniteFloat] = Field(min_length=2)
    variances: list[PositiveFloat] = Field(min_length=2)

    @model_validator(mode="after")
    def _check(self) -> "VarianceProfileSpec":
        if len(self.inputs) != len(self.variances):
            raise ValueError("inputs and variances must have the same length")
        if any(b <= a for a, b in zip(self.inputs, self.inputs[1:])):
            raise ValueError("inputs must be strictly increasing")
        return self


class ViaPointsSpec(AdaptationSpec):
    """Via-point constraints (thesis 6.4.1, 6.77-6.90): the policy times N(y_v, Sigma_v), no refit.

    Fields:
        points: the via-points (``input``, ``output`` with ``null`` for free outputs, ``variance``).
        variance: variance of the points that give none (output units squared).
        profile: optional smooth variance profile replacing the per-point variances.
        correlation: c(x, x') between via-points: ``{type: white}`` or ``{type: se, lengthscale}``.
    """

    kind: ClassVar[str] = "adaptation"
    type: Literal["via_points"] = "via_points"
    points: list[ViaPointSpec] = Field(min_length=1, description="via-points")
    variance: PositiveFloat = Field(1e-6, description="default via-point variance")
    profile: VarianceProfileSpec | None = Field(None, description="smooth variance profile")
    correlation: Correlation = Field(default_factory=WhiteCorrelationSpec, description="via-point correlation")

    @model_validator(mode="after")
    def _check(self) -> "ViaPointsSpec":
        dims = {len(np.atleast_1d(p.input)) for p in self.points}
        outs = {len(p.output) for p in self.points}
        if len(dims) > 1 or len(outs) > 1:
            raise ValueError("all via-points need the same number of inputs and of outputs")
        m = outs.pop()
        for i, p in enumerate(self.points):
            if isinstance(p.variance, list) and len(p.variance) != m:
                raise ValueError(f"points.{i}.variance: give one value or {m} (one per output)")
        return self

    def size_problems(self, columns: list[str], outputs: list[str]) -> list[tuple[tuple[Any, ...], str]]:
        """(location, message) when the via-points' inputs are not one per design column (``columns``:
        their names) or their outputs
        not one per task output, for ``lfdkit validate`` (every point has the widths of point 0;
        :meth:`ViaPoints.apply <lfdkit.adaptation.via_points.ViaPoints.apply>` checks them too)."""
        from lfdkit.adaptation.via_points import width_problem

        p = self.points[0]
        problems: list[tuple[tuple[Any, ...], str]] = []
        for field, given, expected, what in (("input", len(np.atleast_1d(p.input)), len(columns),
                                              f"input column(s) ({', '.join(columns)})"),
                                             ("output", len(p.output), len(outputs),
                                              f"output(s) ({', '.join(outputs)})")):
            msg = width_problem(0, len(self.points), field, given, expected, what)
            if msg:
                problems.append((("points", 0, field), msg))
        return problems

    def task_problems(self, task: Any) -> list[tuple[tuple[Any, ...], str]]:
        """(location, message) for via-point inputs the task's inputs do not take: a level name
        that is not one of a categorical input's levels, a name given for a real input, a code
        out of range (checked for points whose width matches; :meth:`size_problems` reports the others)."""
        from lfdkit.adaptation.via_points import row_problems
        from lfdkit.inputs import InputSchema

        schema = InputSchema.from_specs(task.inputs)
        problems: list[tuple[tuple[Any, ...], str]] = []
        for i, p in enumerate(self.points):
            row = p.input if isinstance(p.input, list) else [p.input]
            for k, msg in row_problems(schema, row):
                loc = ("points", i, "input", k) if isinstance(p.input, list) else ("points", i, "input")
                problems.append((loc, msg))
        return problems

    def task_warnings(self, task: Any, position: int) -> list[tuple[tuple[Any, ...], str]]:
        """(location, message) where these via-points (``task.adapt[position]``) can only make a
        one-sample spike instead of moving the policy (:func:`lfdkit.adaptation.via_points.spike_reasons`)."""
        return [((), msg) for msg in spike_reasons(task.policy, task.adapt[:position])]

    @classmethod
    def restore(cls, saved: Any, arrays: Any, parts: list[Any]) -> Any:
        """The saved via-point policy (:meth:`lfdkit.adaptation.via_points.ViaPointPolicy.from_saved`)."""
        from lfdkit.adaptation.via_points import ViaPointPolicy

        return ViaPointPolicy.from_saved(saved, arrays, parts)

    def build(self) -> Any:
        from lfdkit.adaptation.via_points import ViaPoints
        from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation

        m = len(self.points[0].output)
        rows = [p.input if isinstance(p.input, list) else [p.input] for p in self.points]
        # level names are encoded with the policy's input schema when the operator is applied
        X: Any = (rows if any(isinstance(x, str) for row in rows for x in row)
                  else np.array(rows, dtype=np.float64))
        Y = np.array([[np.nan if v is None else v for v in p.output] for p in self.points], dtype=np.float64)
        V = np.array([np.broadcast_to(np.asarray(self.variance if p.variance is None else p.variance,
                                                 dtype=np.float64), (m,)) for p in self.points])
        corr = (WhiteCorrelation() if self.correlation.type == "white"
                else SECorrelation(self.correlation.lengthscale))
        profile = None if self.profile is None else (self.profile.inputs, self.profile.variances)
        return ViaPoints(X, Y, variance=V, profile=profile, correlation=corr)


class ProductSpec(AdaptationSpec):
    """Combination of policies (thesis 6.4.2, 6.91-6.96): precision-weighted product.

    Fields:
        joint: multiply the joint predictive distributions over the query set instead of each
            query point's marginals.
        with_policies: folders of saved policies (``lfdkit run``'s ``DIR/policy``), relative to
            the task file, combined with the task's learnt policy.

    The operator's ``apply(p1, p2, ...)`` combines the given fitted policies; in a task file it
    combines the learnt policy with ``with_policies``.
    """

    kind: ClassVar[str] = "adaptation"
    type: Literal["product"] = "product"
    joint: bool = Field(False, description="product of the joint distributions over the query set")
    with_policies: list[str] = Field(
        default_factory=list, description="saved policy folders (relative to the task file) to combine with"
    )

    @classmethod
    def restore(cls, saved: Any, arrays: Any, parts: list[Any]) -> Any:
        """The saved product (:meth:`lfdkit.adaptation.product.ProductPolicy.from_saved`)."""
        from lfdkit.adaptation.product import ProductPolicy

        return ProductPolicy.from_saved(saved, arrays, parts)

    def build(self) -> Any:
        from lfdkit.adaptation.product import PolicyProduct

        op = PolicyProduct(joint=self.joint)
        return _WithSavedPolicies(op, self.with_policies) if self.with_policies else op


class _WithSavedPolicies:
    """Task-file form of the product: load saved policies (relative to the task file) and combine."""

    def __init__(self, op: Any, folders: list[str]):
        self.op = op
        self.folders = folders

    def apply(self, policy: Any, context: Any = None) -> Any:
        from pathlib import Path

        import lfdkit

        base = Path(context.task.base_dir) if context is not None else Path.cwd()
        others = [lfdkit.load_policy(base / f) for f in self.folders]
        return self.op.apply(policy, *others)


@hookimpl
def lfdkit_register_adaptations() -> list[type]:
    return [ViaPointsSpec, ProductSpec]
