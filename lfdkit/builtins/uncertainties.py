"""Built-in task-uncertainty specs (kind ``uncertainty``), used in a policy::

    policy:
      type: gp
      kernel: {type: se}
      uncertainty: {type: heteroscedastic, correlation: {type: se, lengthscale: 0.1}}
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

from lfdkit import hookimpl
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.types import MAX_REFITS, MAX_RESTARTS, NonNegativeInt, PositiveFloat, PositiveInt


class HomoscedasticSpec(ComponentSpec):
    """Constant task uncertainty: the policy's own ``noise`` variance (the plain GP). No fields."""

    kind: ClassVar[str] = "uncertainty"
    type: Literal["homoscedastic"] = "homoscedastic"

    def build(self) -> Any:
        from lfdkit.uncertainty.homoscedastic import Homoscedastic

        return Homoscedastic()


class WhiteCorrelationSpec(BaseModel):
    """c(x, x') = delta (6.44): uncorrelated task uncertainty; fitted on the replication path."""

    model_config = ConfigDict(extra="forbid")
    type: Literal["white"] = "white"


class SECorrelationSpec(BaseModel):
    """c(x, x') = exp(-|x - x'|^2 / 2 l^2) (6.45), within each demonstration; smooth samples.

    Fields: lengthscale — ``l`` in input units (one value or one per input dimension).
    """

    model_config = ConfigDict(extra="forbid")
    type: Literal["se"] = "se"
    lengthscale: PositiveFloat | list[PositiveFloat] = Field(0.1, description="correlation lengthscale")


Correlation = Annotated[Union[WhiteCorrelationSpec, SECorrelationSpec], Field(discriminator="type")]


class HeteroscedasticSpec(ComponentSpec):
    """Most-likely heteroscedastic GP (thesis 6.2.1, Algorithm 4): input-dependent task uncertainty.

    Fields:
        correlation: ``{type: white}`` (6.44, default) or ``{type: se, lengthscale: l}`` (6.45).
        kernel: kernel of the GP on the log-variance (default: SE, lengthscale 0.2, fitted).
        max_iter: maximum number of iterations of Algorithm 4.
        tol_mean: stop when the RMS change of the mean is below this (relative to the output std)...
        tol_cov: ...and the RMS relative change of the predictive standard deviation below this.
        bias_correction: average the squared residuals over replicates and remove the bias of the
            log of a variance estimate (default); false: the textbook estimate (6.54).
        predictive: ``student_t`` (accounts for sigma_r being estimated from few demonstrations;
            falls back to the Gaussian without replicated inputs, see ``fit_info["predictive"]``)
            or ``gaussian`` (6.41).
        dof: fix the Student-t degrees of freedom (default: from the log-variance uncertainty).
        nugget: fixed white noise variance added to the task uncertainty with the white correlation
            (standardised units); with the SE correlation a white noise is learnt instead,
            starting from and bounded like the policy's ``noise``.
    """

    kind: ClassVar[str] = "uncertainty"
    type: Literal["heteroscedastic"] = "heteroscedastic"
    correlation: Correlation = Field(default_factory=WhiteCorrelationSpec, description="noise correlation c(x, x')")
    kernel: Component("kernel") | None = Field(None, description="kernel of the log-variance GP")  # type: ignore[valid-type]
    max_iter: PositiveInt = Field(10, le=MAX_REFITS, description="maximum iterations of Algorithm 4")
    tol_mean: PositiveFloat = Field(1e-3, description="tolerance on the change of the mean")
    tol_cov: PositiveFloat = Field(1e-2, description="tolerance on the change of the predictive sd")
    bias_correction: bool = Field(True, description="replicate-averaged, bias-corrected log-variance")
    predictive: Literal["student_t", "gaussian"] = Field("student_t", description="predictive distribution")
    dof: PositiveFloat | None = Field(None, description="fixed Student-t degrees of freedom")
    nugget: PositiveFloat = Field(1e-6, description="fixed white noise variance, white correlation (standardised units)")
    z_restarts: NonNegativeInt = Field(1, le=MAX_RESTARTS, description="optimiser restarts of the log-variance GP")

    def build(self) -> Any:
        from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation
        from lfdkit.uncertainty.heteroscedastic import MostLikelyHeteroscedastic

        corr = (WhiteCorrelation() if self.correlation.type == "white"
                else SECorrelation(self.correlation.lengthscale))
        return MostLikelyHeteroscedastic(
            correlation=corr, kernel=None if self.kernel is None else self.kernel.build(),
            max_iter=self.max_iter, tol_mean=self.tol_mean, tol_cov=self.tol_cov,
            bias_correction=self.bias_correction, predictive=self.predictive, dof=self.dof,
            nugget=self.nugget, z_restarts=self.z_restarts)


@hookimpl
def lfdkit_register_uncertaintys() -> list[type]:
    return [HomoscedasticSpec, HeteroscedasticSpec]
