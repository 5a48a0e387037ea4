"""lfdkit.spec.drykernel: the torch-free stand-ins report exactly what the real kernels do, and
``lfdkit validate`` of a task file with stationary kernels imports no heavy module."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import lfdkit.spec.kernelcheck as kernelcheck
from lfdkit.errors import SpecError
from lfdkit.gp import params
from lfdkit.spec import drykernel
from lfdkit.spec.validate import load_task_file

ROOT = Path(__file__).resolve().parents[2]

TASK = """\
name: check
demonstrations: {type: files, paths: [demos/*.npz]}
inputs:
  - {name: phase}
  - {name: speed}
outputs: [x, y]
policy:
  type: gp
  kernel: KERNEL
evaluate: {protocol: none}
"""

KERNELS = [
    "{type: se, lengthscale: 0.2}",
    "{type: matern, nu: 1.5, lengthscale: [0.2, 0.3]}",
    "{type: rq, lengthscale: 0.2, alpha: 2.0, active_dims: [speed]}",
    # broken: each fails in the real build or evaluation
    "{type: se, lengthscale: [0.2, 0.3, 0.4]}",
    "{type: matern, lengthscale: [0.2], active_dims: [phase, speed]}",
    "{type: se, active_dims: [3]}",
    "{type: se, lengthscale: 0.2, bounds: {lengthscale: [0.5, 1.0]}}",
    "{type: matern, variance: 2.0, bounds: {variance: [3.0, 1.0]}}",
    "{type: rq, alpha: 1.0e6}",
    "{type: se, transform: softplus, lengthscale: 1.0e-7}",
    "{type: sum, kernels: [{type: se, active_dims: [phase], lengthscale: [1, 2]}, {type: matern, active_dims: [5]}]}",
    "{type: product, kernels: [{type: se, active_dims: [phase]}, {type: rq, alpha: 1.0e6}]}",
]


def _problems(tmp_path: Path, kernel: str) -> list[str]:
    path = tmp_path / "task.yaml"
    path.write_text(TASK.replace("KERNEL", kernel))
    try:
        load_task_file(path)
    except SpecError as exc:
        return list(exc.problems)
    return []


@pytest.mark.parametrize("kernel", KERNELS)
def test_dry_kernel_reports_what_the_real_kernel_does(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      kernel: str) -> None:
    dry = _problems(tmp_path, kernel)
    monkeypatch.setattr(kernelcheck, "dry_kernel", lambda spec: None)  # always the real, torch kernel
    real = _problems(tmp_path, kernel)
    assert dry == real
    if KERNELS.index(kernel) >= 3:
        assert real, f"{kernel} should be reported"


def test_dry_kernel_is_used_for_stationary_specs_only() -> None:
    from lfdkit.builtins.kernels import LinearSpec, MaternSpec

    assert isinstance(drykernel.dry_kernel(MaternSpec(lengthscale=0.1)), drykernel.DryStationary)
    assert drykernel.dry_kernel(LinearSpec()) is None
    with_prior = MaternSpec.model_validate({"priors": {"lengthscale": {"type": "lognormal", "loc": 0.0, "scale": 1.0}}})
    assert drykernel.dry_kernel(with_prior) is None  # priors are built by torch


def test_constants_match_the_parameter_module() -> None:
    assert drykernel.TRANSFORMS == params.TRANSFORMS
    assert drykernel.DEFAULT_BOUNDS == params.DEFAULT_BOUNDS
    assert drykernel.BOUNDS_RTOL == params.BOUNDS_RTOL


HEAVY = ("torch", "scipy", "matplotlib", "pybullet", "sklearn", "cvxpy")


@pytest.mark.parametrize("task", ["tasks/door.yaml", "tasks/handwriting.yaml"])
def test_validate_imports_no_heavy_module(task: str) -> None:
    code = (
        "import json, sys\n"
        "from lfdkit.cli import main\n"
        f"status = main(['validate', {task!r}])\n"
        f"print(json.dumps([status, sorted(m for m in {HEAVY!r} if m in sys.modules)]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    status, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    assert status == 0, out.stdout + out.stderr
    assert heavy == [], f"lfdkit validate {task} imported {heavy}"
