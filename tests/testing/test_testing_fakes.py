"""Every contract suite of lfdkit.testing can fail: deliberately broken fakes of each kind are
caught, with a message naming the broken rule (and a correct fake passes)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import pytest

from lfdkit.plugin import (
    AdaptationSpec,
    AlignerSpec,
    BackendSpec,
    ComponentSpec,
    DataError,
    Demonstration,
    GaussianPrediction,
    InterfaceSpec,
    Metric,
    PolicySpec,
    UncertaintySpec,
    write_policy,
)
from lfdkit.testing import (
    check_adaptation,
    check_aligner,
    check_backend,
    check_interface,
    check_metric,
    check_policy,
    check_protocol,
    check_uncertainty,
)


# --------------------------------------------------------------------------- policy
class MeanPolicy:
    """Predicts each output's training mean; ``jitter_on_load`` breaks the bit-for-bit reload."""

    input_schema = None
    takes_groups = takes_derivatives = False
    predicts_variance = True
    native_via_points = False
    jitter_on_load = 0.0
    negative_var = False

    def __init__(self) -> None:
        self.mu = np.zeros(0)
        self.d = 0

    @property
    def input_dim(self) -> int:
        return self.d

    @property
    def output_dim(self) -> int:
        return int(self.mu.size)

    def fit(self, X: np.ndarray, Y: np.ndarray, **data: Any) -> "MeanPolicy":
        self.mu, self.d = np.asarray(Y).mean(axis=0), X.shape[1]
        return self

    def predict(self, Xs: Any, full_cov: bool = False) -> GaussianPrediction:
        Xs = np.asarray(Xs, dtype=np.float64)
        if Xs.ndim != 2 or Xs.shape[1] != self.d:
            raise DataError(f"query inputs have shape {Xs.shape}, expected (n, {self.d})")
        mean = np.tile(self.mu, (len(Xs), 1))
        var = np.full_like(mean, -1.0 if self.negative_var else 0.1)
        return GaussianPrediction(mean=mean, var=var, latent_var=var, noise_var=np.zeros_like(var))

    def save(self, directory: Any) -> Path:
        return write_policy(directory, {"policy": {"type": "test_mean"}, "d": self.d}, {"mu": self.mu})

    @classmethod
    def load(cls, directory: Any) -> "MeanPolicy":
        p = cls()
        p.d = json.loads((Path(directory) / "policy.json").read_text())["d"]
        with np.load(Path(directory) / "arrays.npz") as f:
            p.mu = f["mu"] + cls.jitter_on_load
        return p


class DriftingPolicy(MeanPolicy):
    jitter_on_load = 1e-12


class NegativeVarPolicy(MeanPolicy):
    negative_var = True


def _policy_spec(cls: type, name: str) -> ComponentSpec:
    spec_cls = type(f"{cls.__name__}Spec", (PolicySpec,), {
        "__annotations__": {"type": Literal[name]}, "type": name, "build": lambda self: cls()})
    return spec_cls()


def test_policy_suite_passes_a_correct_policy() -> None:
    check_policy(_policy_spec(MeanPolicy, "test_mean"))


def test_policy_suite_catches_a_reload_that_differs() -> None:
    with pytest.raises(AssertionError, match="reloaded policy's mean differs"):
        check_policy(_policy_spec(DriftingPolicy, "test_drift"))


def test_policy_suite_names_an_undeclared_capability() -> None:
    class Undeclared(MeanPolicy):
        def __getattribute__(self, name: str) -> Any:
            if name == "predicts_variance":
                raise AttributeError(name)
            return super().__getattribute__(name)

    with pytest.raises(AssertionError, match="lacks predicts_variance of lfdkit.plugin.Policy"):
        check_policy(_policy_spec(Undeclared, "test_undeclared"))


def test_policy_suite_catches_a_negative_variance() -> None:
    with pytest.raises(AssertionError, match="var is negative"):
        check_policy(_policy_spec(NegativeVarPolicy, "test_negvar"))


# --------------------------------------------------------------------------- aligner
class _Aligner:
    def __init__(self, mode: str):
        self.mode = mode

    def align(self, demos: Any, channels: Any = None) -> list[Demonstration]:
        out = [d.resample(20) for d in demos]
        if self.mode == "drop":
            out = out[:-1]
        elif self.mode == "reorder":
            out = out[::-1]
        elif self.mode == "channels":
            out = [Demonstration(name=d.name, t=d.t, channels={"x": d.channels["x"]}, attrs=d.attrs) for d in out]
        return out


class AlignerFakeSpec(AlignerSpec):
    type: Literal["test_aligner"] = "test_aligner"
    mode: Literal["ok", "drop", "reorder", "channels"] = "ok"

    def build(self) -> _Aligner:
        return _Aligner(self.mode)


def test_aligner_suite_passes_a_correct_aligner() -> None:
    check_aligner(AlignerFakeSpec())


@pytest.mark.parametrize("mode, message", [("drop", "returned 2 demonstrations for 3"),
                                           ("reorder", "changed the order"),
                                           ("channels", "dropped the channel")])
def test_aligner_suite_catches_a_broken_aligner(mode: str, message: str) -> None:
    with pytest.raises(AssertionError, match=message):
        check_aligner(AlignerFakeSpec(mode=mode))


# ------------------------------------------------------------------------- interface
class _Source:
    def __init__(self, path: str, raw: bool):
        self.path, self.raw = path, raw

    def load(self, rng: Any = None, base_dir: Any = None) -> list[Demonstration]:
        path = Path(base_dir or ".") / self.path
        if not path.is_file() and not self.raw:
            raise DataError(f"{path}: no such recording")
        values = np.loadtxt(path)  # FileNotFoundError when raw
        return [Demonstration(name="r0", t=np.arange(len(values)) * 0.1, channels={"x": values})]


class SourceFakeSpec(InterfaceSpec):
    file_fields: ClassVar[tuple[str, ...]] = ("recording",)
    type: Literal["test_source"] = "test_source"
    recording: str = "rec.txt"
    raw: bool = False

    def build(self) -> _Source:
        return _Source(self.recording, self.raw)


def test_interface_suite_passes_a_correct_source(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "rec.txt", np.linspace(0, 1, 12))
    demos = check_interface(SourceFakeSpec(), base_dir=tmp_path)
    assert [d.name for d in demos] == ["r0"]


def test_interface_suite_catches_a_raw_file_not_found(tmp_path: Path) -> None:
    np.savetxt(tmp_path / "rec.txt", np.linspace(0, 1, 12))
    with pytest.raises(AssertionError, match="raised FileNotFoundError.*expected a DataError"):
        check_interface(SourceFakeSpec(raw=True), base_dir=tmp_path)


# ------------------------------------------------------------------------ adaptation
class _Shift:
    def __init__(self, in_place: bool):
        self.in_place = in_place

    def apply(self, policy: Any, context: Any = None) -> Any:
        new = MeanPolicy()
        new.d, new.mu = policy.input_dim, policy.predict(np.zeros((1, policy.input_dim))).mean[0] + 1.0
        if self.in_place:  # the bug: it also shifts the policy it was given
            policy.mu = policy.mu + 1.0
        return new


class ShiftSpec(AdaptationSpec):
    type: Literal["test_shift"] = "test_shift"
    in_place: bool = False

    def build(self) -> _Shift:
        return _Shift(self.in_place)


def test_adaptation_suite_catches_an_operator_that_modifies_its_policy() -> None:
    with pytest.raises(AssertionError, match="modified the policy it was given"):
        check_adaptation(ShiftSpec(in_place=True), policy=MeanPolicy().fit(np.zeros((4, 1)), np.ones((4, 2))),
                         saves=False)


def test_adaptation_suite_catches_an_adapted_policy_that_does_not_reload(tmp_path: Path) -> None:
    # MeanPolicy's save writes a type that lfdkit.load_policy cannot restore
    with pytest.raises(AssertionError, match="does not reload.*unknown policy type 'test_mean'"):
        check_adaptation(ShiftSpec(), tmp_path / "a", policy=MeanPolicy().fit(np.zeros((4, 1)), np.ones((4, 2))))


# --------------------------------------------------------------------------- backend
class _Robot:
    def __init__(self, mode: str):
        self.mode = mode

    def execute(self, policy: Any, context: Any = None) -> dict[str, Any]:
        path = policy.predict(np.linspace(0, 1, 10)[:, None]).mean
        err = float(np.linalg.norm(path[-1]))
        if self.mode == "unclaimed":
            (context.out_dir / "trace.txt").write_text("x")
        elif self.mode == "late":
            (context.out_dir / "trace.txt").write_text("x")
            context.files.claim("trace.txt")
        elif self.mode == "claimed":
            with context.files.file("trace.txt") as f:
                f.write_text("x")
            context.files.claim("frames/")
            (context.out_dir / "frames").mkdir()
            (context.out_dir / "frames" / "0.txt").write_text("y")
        return {"final_error": float("nan") if self.mode == "nan" else err}


class RobotSpec(BackendSpec):
    type: Literal["test_robot"] = "test_robot"
    mode: Literal["ok", "nan", "unclaimed", "late", "claimed"] = "ok"

    def build(self) -> _Robot:
        return _Robot(self.mode)


def test_backend_suite_passes_a_correct_robot(tmp_path: Path) -> None:
    assert check_backend(RobotSpec(mode="claimed"), tmp_path)["final_error"] > 0


@pytest.mark.parametrize("mode, message", [("nan", "not a finite number"), ("unclaimed", "did not claim"),
                                           ("late", "after writing them")])
def test_backend_suite_catches_a_broken_robot(mode: str, message: str, tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match=message):
        check_backend(RobotSpec(mode=mode), tmp_path)


# ---------------------------------------------------------------------------- metric
class _Metric(Metric):
    unit = "{u}"

    def __init__(self, name: str, mode: str = "ok"):
        self.name, self.mode, self.calls = name, mode, 0

    def score(self, y: np.ndarray, pred: Any) -> float:
        self.calls += 1
        if self.mode == "mutates":
            pred.mean[:] = 0.0
        value = float(np.max(np.abs(y - pred.mean)))
        return value + (self.calls if self.mode == "random" else 0.0)

    def per_output(self, y: np.ndarray, pred: Any) -> np.ndarray:
        out = np.max(np.abs(y - pred.mean), axis=0)
        return out[:1] if self.mode == "shape" else out


def test_metric_suite_passes_a_correct_metric() -> None:
    check_metric(_Metric("max_error"))


def test_metric_suite_names_what_a_metric_lacks() -> None:
    class Bare:
        name = "bare"

        def score(self, y: Any, pred: Any) -> float:
            return 0.0

    with pytest.raises(AssertionError, match="lacks .*per_output"):
        check_metric(Bare())


@pytest.mark.parametrize("mode, message", [("random", "not deterministic"), ("mutates", "modified"),
                                           ("shape", "per_output")])
def test_metric_suite_catches_a_broken_metric(mode: str, message: str) -> None:
    with pytest.raises(AssertionError, match=message):
        check_metric(_Metric("max_error", mode))


# -------------------------------------------------------------------------- protocol
class _Protocol:
    uses = frozenset({"metrics"})
    options = None

    def __init__(self, name: str, value: float):
        self.name, self.value = name, value

    def run(self, context: Any) -> None:
        context.metrics["fake_score"] = self.value


@pytest.fixture
def register_protocol():
    from lfdkit.registry import Entry, get_registry

    added: list[str] = []

    def add(obj: Any) -> None:
        get_registry().add(Entry("protocol", obj.name, type(obj), "test", "test-pkg", "0", component=obj))
        added.append(obj.name)

    yield add
    for name in added:
        get_registry().entries["protocol"].pop(name, None)


@pytest.mark.slow
def test_protocol_suite_catches_a_non_finite_score(register_protocol: Any, tmp_path: Path) -> None:
    register_protocol(_Protocol("test_nan_protocol", float("inf")))
    with pytest.raises(AssertionError, match="metric 'fake_score' = None is not a finite number"):
        check_protocol("test_nan_protocol", tmp_path)


def test_protocol_suite_refuses_an_unregistered_protocol() -> None:
    with pytest.raises(AssertionError, match="not registered"):
        check_protocol(_Protocol("test_not_registered", 1.0))


# ----------------------------------------------------------------------- uncertainty
class _Noise:
    def __init__(self, policy_class: type, spec: dict[str, Any]):
        self.policy_class, self.spec = policy_class, spec

    def make_policy(self, base: Any) -> Any:
        return self.policy_class()

    def to_spec(self) -> dict[str, Any]:
        return self.spec


class NoiseFakeSpec(UncertaintySpec):
    type: Literal["test_noise"] = "test_noise"
    mode: Literal["ok", "drift", "spec"] = "ok"

    def build(self) -> _Noise:
        spec = {"type": "test_noise", "mode": "ok" if self.mode == "spec" else self.mode}
        return _Noise(DriftingPolicy if self.mode == "drift" else MeanPolicy, spec)


def test_uncertainty_suite_passes_a_correct_model() -> None:
    check_uncertainty(NoiseFakeSpec())


@pytest.mark.parametrize("mode, message", [("drift", "reloaded policy's mean differs"),
                                           ("spec", "does not validate back")])
def test_uncertainty_suite_catches_a_broken_model(mode: str, message: str) -> None:
    with pytest.raises(AssertionError, match=message):
        check_uncertainty(NoiseFakeSpec(mode=mode))
