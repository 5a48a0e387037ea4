"""The public kernel API (lfdkit.plugin: KernelSpec, Kernel.add_hyperparameter, the type name
from the spec) and the kernel contract suite catching broken kernels."""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np
import pytest
import torch

from lfdkit.plugin import Kernel, KernelSpec, PositiveFloat
from lfdkit.testing import check_kernel


class Cauchy(Kernel):
    """k = variance / (1 + r^2), r = |x - x'| / lengthscale; no ``type_name``: the spec gives it."""

    def __init__(self, lengthscale: float = 1.0, variance: float = 1.0, **common: Any):
        super().__init__(**common)
        self.add_hyperparameter("lengthscale", lengthscale)
        self.add_hyperparameter("variance", variance)

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r2 = torch.cdist(X1 / self.lengthscale.value, X2 / self.lengthscale.value) ** 2
        return self.variance.value / (1.0 + r2)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self.variance.value.expand(X.shape[0])


class CauchySpec(KernelSpec):
    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["test_cauchy"] = "test_cauchy"
    lengthscale: PositiveFloat = 1.0
    variance: PositiveFloat = 1.0

    def build(self) -> Cauchy:
        return Cauchy(self.lengthscale, self.variance, **self.common_kwargs())


class WrongDiag(Cauchy):
    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return 1.5 * self.variance.value.expand(X.shape[0])  # not the diagonal of forward


class WrongDiagSpec(CauchySpec):
    type: Literal["test_wrong_diag"] = "test_wrong_diag"  # type: ignore[assignment]

    def build(self) -> WrongDiag:
        return WrongDiag(self.lengthscale, self.variance, **self.common_kwargs())


class NotPSD(Cauchy):
    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        r = torch.cdist(X1 / self.lengthscale.value, X2 / self.lengthscale.value)
        return self.variance.value * (1.0 - r)  # symmetric, k(x, x) = variance, but indefinite


class NotPSDSpec(CauchySpec):
    type: Literal["test_not_psd"] = "test_not_psd"  # type: ignore[assignment]

    def build(self) -> NotPSD:
        return NotPSD(self.lengthscale, self.variance, **self.common_kwargs())


def test_a_plugin_kernel_passes_the_contract_from_its_spec() -> None:
    k = check_kernel(CauchySpec(lengthscale=0.7, variance=2.0))
    assert isinstance(k, Cauchy)


def test_to_spec_type_comes_from_the_spec_without_type_name() -> None:
    """Before: a kernel class without ``type_name`` wrote ``type: ''``."""
    assert Cauchy.type_name == ""
    spec = CauchySpec(lengthscale=0.5, fixed=["variance"]).build().to_spec()
    assert spec["type"] == "test_cauchy"
    assert spec["lengthscale"] == 0.5 and spec["fixed"] == ["variance"]
    assert CauchySpec.model_validate(spec).build().to_spec() == spec
    assert CauchySpec().build().copy().to_spec()["type"] == "test_cauchy"  # copies keep it


def test_a_kernel_made_in_python_without_a_type_says_so() -> None:
    with pytest.raises(TypeError, match="Cauchy kernel has no type name"):
        Cauchy().to_spec()
    assert "lengthscale=1.0" in repr(Cauchy())


def test_builtin_kernels_take_the_spec_type() -> None:
    import lfdkit

    assert lfdkit.build("kernel", {"type": "se"}).to_spec()["type"] == "se"
    nested = lfdkit.build("kernel", {"type": "sum", "kernels": [{"type": "se"}, {"type": "white"}]})
    assert nested.to_spec()["kernels"][1]["type"] == "white"


def test_add_hyperparameter_options_and_alias() -> None:
    k = Cauchy(bounds={"lengthscale": (0.1, 10.0)}, fixed=["variance"])
    assert k.lengthscale.bounds == (0.1, 10.0) and k.variance.fixed
    assert isinstance(k.lengthscale.value, torch.Tensor) and k.lengthscale.value.dtype == torch.float64
    extra = k.add_hyperparameter("period", [1.0, 2.0], bounds=(0.5, 5.0), fixed=True)
    assert extra.fixed and extra.bounds == (0.5, 5.0) and tuple(k.period.value.shape) == (2,)
    with pytest.raises(ValueError, match="declared twice"):
        k.add_hyperparameter("period", 1.0)
    with pytest.raises(ValueError, match="Cauchy kernel"):
        k.add_hyperparameter("alpha", -1.0)
    assert k._add_parameter("beta", 3.0) is k.beta  # the internal alias


def test_contract_catches_a_wrong_diag() -> None:
    with pytest.raises(AssertionError, match="diag"):
        check_kernel(WrongDiagSpec())


def test_contract_catches_a_kernel_that_is_not_psd() -> None:
    with pytest.raises(AssertionError, match="not PSD"):
        check_kernel(NotPSDSpec(lengthscale=0.5))


def test_contract_catches_a_spec_type_that_is_not_written() -> None:
    class Renamed(Cauchy):
        type_name = "something_else"

        def spec_type(self) -> str:  # ignores the spec's type
            return "something_else"

    class RenamedSpec(CauchySpec):
        type: Literal["test_renamed"] = "test_renamed"  # type: ignore[assignment]

        def build(self) -> Renamed:
            return Renamed(self.lengthscale, self.variance, **self.common_kwargs())

    with pytest.raises(AssertionError, match="spec's type is 'test_renamed'"):
        check_kernel(RenamedSpec())


def test_kernel_spec_lives_in_the_core_and_is_public() -> None:
    import lfdkit.builtins.kernels as builtin
    import lfdkit.plugin as plugin
    from lfdkit.spec.kernel import KernelSpec as core

    assert plugin.KernelSpec is core and builtin.KernelSpec is core
    assert core.__module__ == "lfdkit.spec.kernel"
    for name in ("hookimpl", "Command", "KernelSpecBase", "InterfaceSpec", "PolicySpec", "AlignerSpec",
                 "AdaptationSpec", "UncertaintySpec", "BackendSpec", "Policy", "Prediction", "Interface",
                 "Aligner", "Adaptation", "Uncertainty", "Backend", "Protocol", "Metric", "DataError",
                 "SpecError", "NumericalError", "Demonstration", "Dataset", "Parameter", "write_policy"):
        assert getattr(plugin, name) is not None, name


def test_the_contract_runs_on_random_inputs_of_any_width() -> None:
    k = CauchySpec(active_dims=[1]).build()
    X = np.random.default_rng(0).standard_normal((5, 3))
    np.testing.assert_allclose(k.diag(X), np.diag(k(X)))
