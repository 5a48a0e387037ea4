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
from lfdkit.spec.types import FiniteFloat, PositiveFloat


class ViaPointSpec(BaseModel):
    """One via-point: ``input`` (a number or one per input dimension), ``output`` (one value per
    output, ``null`` = unconstrained), optional ``variance`` (one, or one per output)."""

    model_config = ConfigDict(extra="forbid")
    input: FiniteFloat | list[FiniteFloat]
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


class ViaPointsSpec(ComponentSpec):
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

    def build(self) -> Any:
        from lfdkit.adaptation.via_points import ViaPoints
        from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation

        m = len(self.points[0].output)
        X = np.array([np.atleast_1d(p.input) for p in self.points], dtype=np.float64)
        Y = np.array([[np.nan if v is None else v for v in p.output] for p in self.points], dtype=np.float64)
        V = np.array([np.broadcast_to(np.asarray(self.variance if p.variance is None else p.variance,
                                                 dtype=np.float64), (m,)) for p in self.points])
        corr = (WhiteCorrelation() if self.correlation.type == "white"
                else SECorrelation(self.correlation.lengthscale))
        profile = None if self.profile is None else (self.profile.inputs, self.profile.variances)
        return ViaPoints(X, Y, variance=V, profile=profile, correlation=corr)


class ProductSpec(ComponentSpec):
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
