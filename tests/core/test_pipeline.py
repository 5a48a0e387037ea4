"""The pipeline (lfdkit.pipeline): derivative observations from velocity channels, held-out demos."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import lfdkit
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import LfdkitError

TASK = """\
name: velocities
demonstrations: {type: files, paths: ["demos/*.npz"]}
outputs: [y]
derivatives: {channels: {y: dy}}
policy:
  type: gp_derivative
  kernel: {type: se, lengthscale: 0.3, variance: 1.0}
  noise: 0.0001
  optimize: false
evaluate: {protocol: none}
report: {plots: false}
"""


@pytest.fixture
def velocity_task(tmp_path: Path) -> Path:
    """Demonstrations y(t) = sin(2 pi t / T) of different durations T, with their velocities."""
    folder = tmp_path / "demos"
    folder.mkdir()
    for k, T in enumerate((2.0, 2.5, 3.0)):
        t = np.linspace(0.0, T, 25)
        y = np.sin(2 * np.pi * t / T)
        dy = 2 * np.pi / T * np.cos(2 * np.pi * t / T)  # per second
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": y, "dy": dy}), folder / f"d{k}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def test_velocities_become_phase_derivatives(velocity_task: Path, tmp_path: Path) -> None:
    lfdkit.run(velocity_task, out=tmp_path / "out")
    policy = lfdkit.load_policy(tmp_path / "out" / "policy")
    s = np.linspace(0.05, 0.95, 7)[:, None]
    d = policy.predict_derivative(s)
    # dy/ds = dy/dt * T = 2 pi cos(2 pi s) for every duration T
    np.testing.assert_allclose(d.mean[:, 0], 2 * np.pi * np.cos(2 * np.pi * s[:, 0]), atol=0.05)


def test_policy_without_derivative_support(velocity_task: Path, tmp_path: Path) -> None:
    velocity_task.write_text(TASK.replace("type: gp_derivative", "type: gp"))
    with pytest.raises(LfdkitError, match="does not take derivative observations"):
        lfdkit.run(velocity_task, out=tmp_path / "out")


def test_derivative_output_must_be_an_output(velocity_task: Path) -> None:
    velocity_task.write_text(TASK.replace("{y: dy}", "{z: dz}"))
    with pytest.raises(LfdkitError, match="derivatives.channels.z: 'z' is not one of the outputs"):
        lfdkit.load_task(velocity_task)


def test_holdout_is_never_learnt_from(velocity_task: Path, tmp_path: Path) -> None:
    text = TASK.replace("derivatives: {channels: {y: dy}}\n", "").replace("gp_derivative", "gp")
    text = text.replace("evaluate: {protocol: none}", "evaluate: {protocol: leave_one_out, holdout: {demo: [9]}}")
    velocity_task.write_text(text)
    with pytest.raises(LfdkitError, match="evaluate.holdout: no demonstration matches"):
        lfdkit.run(velocity_task, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_product_with_a_saved_policy_from_the_task_file(velocity_task: Path, tmp_path: Path) -> None:
    """adapt: [{type: product, with_policies: [...]}] combines the learnt policy with a saved one."""
    plain = TASK.replace("derivatives: {channels: {y: dy}}\n", "").replace("gp_derivative", "gp")
    velocity_task.write_text(plain)
    lfdkit.run(velocity_task, out=tmp_path / "first")
    velocity_task.write_text(plain.replace("evaluate:", "adapt: [{type: product, with_policies: [first/policy]}]\nevaluate:"))
    assert lfdkit.run(velocity_task, out=tmp_path / "second")["task"] == "velocities"
    task = lfdkit.load_task(velocity_task)
    single = lfdkit.load_policy(tmp_path / "first" / "policy")
    combined = task.adapt[0].build().apply(single, context=SimpleNamespace(task=task))
    s = np.linspace(0, 1, 5)[:, None]
    a, b = single.predict(s), combined.predict(s)
    # the product of a Gaussian with itself: same mean, half the variance (thesis 6.94-6.96)
    np.testing.assert_allclose(b.mean, a.mean, atol=1e-9)
    np.testing.assert_allclose(b.var, a.var / 2, rtol=1e-6)


def test_component_value_error_becomes_one_line(velocity_task: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    from lfdkit import cli
    from lfdkit.policies.derivative import DerivativeGPPolicy

    def broken_fit(self, X, Y, dY=None, dX=None, derivative_dim=0, **kwargs):
        raise ValueError("the noise list has 3 values for 2 outputs")

    monkeypatch.setattr(DerivativeGPPolicy, "fit", broken_fit)
    # a ValueError is a setting that does not fit (lfdkit.contracts): stage, component and package named
    with pytest.raises(LfdkitError, match=r"^learn: policy 'gp_derivative' \(lfdkit [\w.]+\): the noise list has "
                                          "3 values for 2 outputs$"):
        lfdkit.run(velocity_task, out=tmp_path / "out")
    assert cli.main(["run", str(velocity_task), "--out", str(tmp_path / "out2")]) == 2
    err = capsys.readouterr().err
    assert "lfdkit: error: learn: policy 'gp_derivative' (lfdkit " in err and "): the noise list has 3 values" in err
    assert "Traceback" not in err


def test_kernel_without_derivatives_is_a_validation_error(velocity_task: Path) -> None:
    from lfdkit.errors import SpecError
    from lfdkit.spec.validate import load_task_file

    velocity_task.write_text(TASK.replace("kernel: {type: se,", "kernel: {type: matern, nu: 1.5,"))
    with pytest.raises(SpecError) as info:
        load_task_file(velocity_task)
    (line,) = info.value.problems
    assert ":7:11: policy.kernel: gp_derivative policy setting 'kernel': derivatives with respect to input column 0" in line
    assert "Matérn" in line or "nu" in line


def test_derivative_column_follows_the_wrt_input(tmp_path: Path) -> None:
    """The phase is column 1 here; a categorical kernel on column 0 must not be refused."""
    folder = tmp_path / "demos"
    folder.mkdir()
    for k, T in enumerate((2.0, 2.5, 3.0)):
        t = np.linspace(0.0, T, 25)
        d = Demonstration(name=f"d{k}", t=t, channels={"y": np.sin(2 * np.pi * t / T),
                                                       "dy": 2 * np.pi / T * np.cos(2 * np.pi * t / T)},
                          attrs={"hand": "left" if k % 2 else "right"})
        write_npz(d, folder / f"d{k}.npz")
    task = tmp_path / "task.yaml"
    task.write_text(TASK.replace("derivatives: {channels: {y: dy}}",
                                 "inputs:\n  - {name: hand, type: categorical, levels: [left, right]}\n  - {name: phase}\n"
                                 "derivatives: {channels: {y: dy}, wrt: phase}")
                    .replace("kernel: {type: se, lengthscale: 0.3, variance: 1.0}",
                             "kernel: {type: product, kernels: [{type: compound_symmetry, active_dims: [hand]}, "
                             "{type: se, lengthscale: 0.3, active_dims: [phase]}]}"))
    lfdkit.run(task, out=tmp_path / "out")
    policy = lfdkit.load_policy(tmp_path / "out" / "policy")
    assert policy.derivative_dim == 1
    s = np.linspace(0.05, 0.95, 7)
    d = policy.predict_derivative({"hand": ["right"] * 7, "phase": s})
    np.testing.assert_allclose(d.mean[:, 0], 2 * np.pi * np.cos(2 * np.pi * s), atol=0.1)


def test_resample_never_invents_samples(task_file: Path, tmp_path: Path) -> None:
    """``resample: n`` cuts demonstrations longer than n and keeps shorter ones as recorded
    (the 60-sample demonstrations of the fixture are not upsampled to 500)."""
    import lfdkit
    from tests.conftest import VALID_TASK

    for n, per_demo in ((30, 30), (500, 60)):
        task_file.write_text(VALID_TASK.replace("seed: 1\n", f"seed: 1\nresample: {n}\n"))
        report = lfdkit.run(task_file, out=tmp_path / f"out{n}", progress=False)
        assert report["details"]["fit"]["N"] == 4 * per_demo
