"""Hook implementations of lfdkit-baselines: the policy specs ``promp``, ``dmp``, ``gmr``, ``kmp``."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

from pydantic import Field

from lfdkit.plugin import NonNegativeInt, PolicySpec, PositiveFloat, PositiveInt, hookimpl

Grid = PositiveInt | None


class ProMPSpec(PolicySpec):
    """Probabilistic movement primitive (thesis 4.3; movement_primitives' ProMP): a Gaussian over
    RBF weights learnt by EM from the demonstrations on a common phase grid. Mean, variance and
    full covariance; via-points by conditioning. One input: the phase."""

    type: Literal["promp"] = "promp"
    n_weights: PositiveInt = Field(30, le=500, description="RBF weights per output")
    observation_noise: bool = Field(True, description="add the noise variance EM learnt to the predictive "
                                    "variance (a new demonstration varies around its own weights)")
    grid: Grid = Field(None, ge=2, le=100_000, description="phase grid the demonstrations are interpolated "
                       "onto (default: their median length)")

    def build(self) -> Any:
        from lfdkit_baselines.policies import ProMPPolicy

        return ProMPPolicy(self.n_weights, self.observation_noise, self.grid)


class DMPSpec(PolicySpec):
    """Dynamic movement primitive (thesis 4.1; movement_primitives' DMP) imitating the mean
    demonstration. Deterministic: it predicts no variance, so NLPD and coverage are not defined
    for it. One input: the phase."""

    type: Literal["dmp"] = "dmp"
    n_weights: PositiveInt = Field(30, le=500, description="forcing-term weights per output")
    grid: Grid = Field(None, ge=2, le=100_000, description="phase grid (default: the median demonstration length)")

    def build(self) -> Any:
        from lfdkit_baselines.policies import DMPPolicy

        return DMPPolicy(self.n_weights, self.grid)


class GMRSpec(PolicySpec):
    """Gaussian mixture regression (thesis 4.2; gmr): a GMM on [phase, outputs] by EM, the
    conditional mean and variance at each phase. No via-points. One input: the phase."""

    type: Literal["gmr"] = "gmr"
    n_components: PositiveInt = Field(5, le=200, description="Gaussian components")
    seed: NonNegativeInt = Field(0, description="seed of the EM initialisation (k-means++)")

    def build(self) -> Any:
        from lfdkit_baselines.policies import GMRPolicy

        return GMRPolicy(self.n_components, self.seed)


class KMPSpec(PolicySpec):
    """Kernelized movement primitive (thesis 4.4): a GMR reference distribution at
    ``n_reference`` phases, mean (4.69) and covariance (4.71) with the SE kernel; via-points
    extend the reference (4.73). One input: the phase."""

    type: Literal["kmp"] = "kmp"
    n_components: PositiveInt = Field(5, le=200, description="GMM components of the GMR reference")
    n_reference: PositiveInt = Field(100, ge=2, le=5000, description="reference points over the phase")
    lengthscale: PositiveFloat = Field(0.05, description="SE kernel lengthscale on the phase")
    lambda_mean: PositiveFloat = Field(1.0, description="mean regularisation lambda (4.69)")
    lambda_cov: PositiveFloat | Literal["auto"] = Field(
        "auto", description="covariance regularisation lambda_Sigma (4.71); auto: the value at which the KMP "
        "reproduces its reference's mean variance at the reference points")
    seed: NonNegativeInt = Field(0, description="seed of the GMM's EM initialisation")
    standardize: bool = Field(True, description="fit the KMP on outputs centred on their training mean and "
                              "divided by their training standard deviation, so that lambda_mean does not "
                              "depend on the output units (the kernel has unit variance and zero mean)")

    def build(self) -> Any:
        from lfdkit_baselines.policies import KMPPolicy

        return KMPPolicy(self.n_components, self.n_reference, self.lengthscale, self.lambda_mean,
                         self.lambda_cov, self.seed, self.standardize)


@hookimpl
def lfdkit_register_policys() -> list[type]:
    return [ProMPSpec, DMPSpec, GMRSpec, KMPSpec]
