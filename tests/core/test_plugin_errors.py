"""Errors raised inside a plugin's code are attributed (lfdkit.attribution, lfdkit.cli).

A real package (``lfdkit-faulty 1.2.3``) is built and pip-installed into a temporary target and
the ``lfdkit`` command line is run with it on ``PYTHONPATH``, exactly as a user's installed
plugin: each failure must be one line naming the stage, the kind and type, the package and its
version, and the exception, with no traceback (unless ``--debug``) and exit status 3.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lfdkit import cli

FAULTY_SRC = '''
"""A third-party plugin whose components fail in their own code."""
from typing import ClassVar, Literal

import numpy as np

from lfdkit.plugin import (AlignerSpec, ComponentSpec, DataError, InterfaceSpec, Kernel, KernelSpec,
                           Metric, Protocol, hookimpl)


class Fragile(Kernel):
    """A kernel with a bug that shows only on more than 10 rows (so validation passes)."""

    type_name = "fragile"

    def __init__(self, variance=1.0, active_dims=None, **hp):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("variance", variance)

    def forward(self, X1, X2):
        if X1.shape[0] > 10:
            raise RuntimeError("fragile forward bug")
        return self.variance.value * (1.0 + 0.0 * (X1[:, None, 0] - X2[None, :, 0]))

    def forward_diag(self, X):
        return self.variance.value.expand(X.shape[0])


class FragileSpec(KernelSpec):
    hyperparameters: ClassVar[tuple[str, ...]] = ("variance",)
    type: Literal["fragile"] = "fragile"
    variance: float = 1.0

    def build(self):
        return Fragile(self.variance, **self.common_kwargs())


class Crashy(Fragile):
    """A kernel whose forward always fails with a TypeError (a bug, not an input mismatch)."""

    type_name = "crashy"

    def forward(self, X1, X2):
        raise TypeError("crashy cannot add these")


class CrashySpec(FragileSpec):
    type: Literal["crashy"] = "crashy"

    def build(self):
        return Crashy(self.variance, **self.common_kwargs())


class BrokenSource:
    def load(self, rng=None, base_dir=None):
        record = {}
        return record["missing_key"]


class BrokenSourceSpec(InterfaceSpec):
    type: Literal["broken_source"] = "broken_source"

    def build(self):
        return BrokenSource()


class StrictSource:
    def load(self, rng=None, base_dir=None):
        raise DataError("strict.csv: no such file")


class StrictSourceSpec(InterfaceSpec):
    type: Literal["strict_source"] = "strict_source"

    def build(self):
        return StrictSource()


class ZeroAligner:
    def align(self, demos, channels=None):
        return [d for d in demos if len(d) / 0]


class ZeroAlignerSpec(AlignerSpec):
    type: Literal["zero_aligner"] = "zero_aligner"

    def build(self):
        return ZeroAligner()


@hookimpl
def lfdkit_register_kernels():
    return [FragileSpec, CrashySpec]


@hookimpl
def lfdkit_register_interfaces():
    return [BrokenSourceSpec, StrictSourceSpec]


@hookimpl
def lfdkit_register_aligners():
    return [ZeroAlignerSpec]
'''

PYPROJECT = '''
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "lfdkit-faulty"
version = "1.2.3"

[project.entry-points.lfdkit]
faulty = "lfdkit_faulty"
'''


def pip_install(root: Path, module: str, source: str, pyproject: str) -> Path:
    """Build the package ``module`` (one ``__init__.py``) and pip-install it into ``root/site``."""
    pkg = root / "src"
    (pkg / module).mkdir(parents=True)
    (pkg / module / "__init__.py").write_text(source)
    (pkg / "pyproject.toml").write_text(pyproject)
    target = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(pkg)], check=True, capture_output=True, text=True)
    return target


def run_cli(*args: str, site: Path | list[Path], env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m lfdkit ARGS`` with the installed plugin folder(s) on ``PYTHONPATH``."""
    sites = site if isinstance(site, list) else [site]
    full = dict(os.environ, **(env or {}))
    full["PYTHONPATH"] = os.pathsep.join([*map(str, sites), full.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "lfdkit", *args], capture_output=True, text=True, env=full,
                          timeout=600)


@pytest.fixture(scope="module")
def faulty(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return pip_install(tmp_path_factory.mktemp("faulty"), "lfdkit_faulty", FAULTY_SRC, PYPROJECT)


def error_lines(res: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in res.stderr.splitlines() if line.strip()]


def test_kernel_bug_inside_a_policy_fit_names_the_kernel_and_its_package(faulty: Path, task_file: Path,
                                                                          tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace(
        "type: se\n    lengthscale: 0.2\n    variance: 1.0", "type: fragile"))
    assert run_cli("validate", str(task_file), site=faulty).returncode == 0  # 3 rows: no bug yet
    res = run_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--quiet", site=faulty)
    assert res.returncode == cli.EXIT_PLUGIN_ERROR == 3
    assert error_lines(res) == ["lfdkit: error: learn: kernel 'fragile' (lfdkit-faulty 1.2.3) of policy 'gp' "
                                "raised RuntimeError: fragile forward bug"], res.stderr
    assert not (tmp_path / "out" / "report.json").exists()
    debug = run_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--quiet", "--debug", site=faulty)
    assert "Traceback" in debug.stderr and "fragile forward bug" in debug.stderr


def test_interface_load_bug_is_one_line(faulty: Path, task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace(
        'type: files\n  paths: ["demos/*.npz"]', "type: broken_source"))
    res = run_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--quiet", site=faulty)
    assert res.returncode == 3
    assert error_lines(res) == ["lfdkit: error: acquire: interface 'broken_source' (lfdkit-faulty 1.2.3) "
                                "raised KeyError: 'missing_key'"], res.stderr


def test_interface_data_error_keeps_its_message_with_the_prefix(faulty: Path, task_file: Path,
                                                               tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace(
        'type: files\n  paths: ["demos/*.npz"]', "type: strict_source"))
    res = run_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--quiet", site=faulty)
    assert res.returncode == cli.EXIT_USER_ERROR  # raised on purpose: a user error, not a bug
    assert error_lines(res) == ["lfdkit: error: acquire: interface 'strict_source' (lfdkit-faulty 1.2.3): "
                                "strict.csv: no such file"], res.stderr


def test_aligner_bug_is_one_line(faulty: Path, task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("outputs: [x, y]\n", "outputs: [x, y]\nalign: {type: zero_aligner}\n"))
    res = run_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--quiet", site=faulty)
    assert res.returncode == 3
    assert error_lines(res) == ["lfdkit: error: align: aligner 'zero_aligner' (lfdkit-faulty 1.2.3) "
                                "raised ZeroDivisionError: division by zero"], res.stderr


def test_validation_reports_a_kernel_exception_as_such(faulty: Path, task_file: Path) -> None:
    task_file.write_text(task_file.read_text().replace(
        "type: se\n    lengthscale: 0.2\n    variance: 1.0", "type: crashy"))
    res = run_cli("validate", str(task_file), site=faulty)
    assert res.returncode == 1 and "Traceback" not in res.stdout + res.stderr
    (line,) = res.stdout.splitlines()
    assert line.endswith("policy.kernel: validate: kernel 'crashy' (lfdkit-faulty 1.2.3) raised TypeError: "
                         "crashy cannot add these"), line
    assert "does not fit" not in line


def test_a_builtin_kernel_that_does_not_fit_is_still_a_mismatch(task_file: Path) -> None:
    """The old wording stays for what kernels raise, by contract, for inputs they cannot read."""
    task_file.write_text(task_file.read_text().replace("variance: 1.0\n", "variance: 1.0\n    active_dims: [3]\n", 1))
    res = run_cli("validate", str(task_file), site=[])
    assert res.returncode == 1
    assert "this kernel does not fit" in res.stdout and "raised" not in res.stdout


def test_pydantic_value_error_prefix_never_reaches_users(task_file: Path) -> None:
    """A validator's ValueError is shown with its own message (pydantic says 'Value error, ...')."""
    task_file.write_text(task_file.read_text().replace("variance: 1.0\n", "variance: 1.0\n    active_dims: []\n", 1))
    res = run_cli("validate", str(task_file), site=[])
    assert res.returncode == 1
    assert "active_dims is empty" in res.stdout and "Value error" not in res.stdout, res.stdout


def test_attribution_of_an_lfdkit_error_keeps_its_class_and_message() -> None:
    from lfdkit.attribution import component_errors
    from lfdkit.errors import ComponentError, DataError

    with pytest.raises(DataError) as info, component_errors("acquire", "interface", "files"):
        raise DataError("a.csv: no such file")
    assert str(info.value).startswith("acquire: interface 'files' (lfdkit ")
    assert info.value.message == "a.csv: no such file" and info.value.attribution.package == "lfdkit"
    with pytest.raises(ComponentError) as bug, component_errors("learn", "policy", "gp"):
        with component_errors("learn", "aligner", "dtw"):  # the innermost wrapper attributes
            {}["k"]
    assert str(bug.value).startswith("learn: aligner 'dtw' (lfdkit ") and "raised KeyError: 'k'" in str(bug.value)
    assert isinstance(bug.value.__cause__, KeyError)


def test_a_nested_stage_reports_the_outer_one() -> None:
    from lfdkit.attribution import component_errors
    from lfdkit.errors import ComponentError

    with pytest.raises(ComponentError) as info, component_errors("evaluate", "protocol", "leave_one_out"):
        with component_errors("learn", "policy", "gp"):
            raise ZeroDivisionError("x")
    assert str(info.value).startswith("evaluate: policy 'gp' (lfdkit ")


def test_a_saved_adapted_policy_is_restored_by_its_adaptation_spec(tmp_path: Path) -> None:
    """persist asks the registry: the saved ``adapted.type`` names the adaptation whose spec
    restores it (no closed table of adapted types)."""
    import numpy as np

    import lfdkit
    from lfdkit.persist import _adapted_types

    assert {"via_points", "product"} <= set(_adapted_types())
    X = np.linspace(0, 1, 12)[:, None]
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3},
                                     "optimize": False}).fit(X, np.sin(3 * X))
    adapted = lfdkit.build("adaptation", {"type": "via_points", "points": [{"input": 0.5, "output": [2.0]}]}
                           ).apply(policy=policy, context=None)
    adapted.save(tmp_path / "p")
    meta = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert meta["adapted"]["type"] == "via_points"
    again = lfdkit.load_policy(tmp_path / "p")
    assert np.array_equal(again.predict(X).mean, adapted.predict(X).mean)
    meta["adapted"]["type"] = "nonexistent"
    (tmp_path / "p" / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(lfdkit.errors.DataError, match="'type' one of"):
        lfdkit.load_policy(tmp_path / "p")


def test_a_validator_bug_is_attributed_to_its_spec() -> None:
    """pydantic passes anything but ValueError/AssertionError through: that is the spec's bug."""
    from typing import ClassVar, Literal

    from pydantic import model_validator

    from lfdkit.errors import ComponentError
    from lfdkit.spec.base import ComponentSpec
    from lfdkit.spec.validate import validation_errors

    class BadValidator(ComponentSpec):
        kind: ClassVar[str] = "kernel"
        type: Literal["bad_validator"] = "bad_validator"

        @model_validator(mode="after")
        def _check(self):
            return {}["setting"]

    with pytest.raises(ComponentError, match=r"^validate: kernel 'bad_validator' \(.*\) raised KeyError: 'setting'$"):
        with validation_errors():
            BadValidator.model_validate({})
    with pytest.raises(ZeroDivisionError), validation_errors():  # not inside a component: unchanged
        1 / 0
