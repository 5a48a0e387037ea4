"""A kernel whose forward returns the wrong shape is named (not the policy), and a plugin failure
met while validating makes ``lfdkit run`` exit with status 3 like any other plugin failure.

Each check runs the CLI in a fresh interpreter with the plugin module registered (task-file
schemas are built once per process, so a kernel added in-process after another test validated
a task would not be part of them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PLUGIN = '''
from typing import ClassVar, Literal

from lfdkit.plugin import Kernel, KernelSpec, hookimpl


class Misshapen(Kernel):
    type_name = "misshapen"

    def __init__(self, rows=0, active_dims=None, **hp):
        super().__init__(active_dims=active_dims, **hp)
        self.rows = rows
        self.add_hyperparameter("variance", 1.0)

    def forward(self, X1, X2):
        K = self.variance.value * (1.0 + 0.0 * (X1[:, None, 0] - X2[None, :, 0]))
        return K[:, :-1] if X1.shape[0] > self.rows else K  # a bug: one column short

    def forward_diag(self, X):
        return self.variance.value.expand(X.shape[0])


class MisshapenSpec(KernelSpec):
    hyperparameters: ClassVar[tuple[str, ...]] = ("variance",)
    type: Literal["misshapen"] = "misshapen"
    rows: int = 0

    def build(self):
        return Misshapen(self.rows, **self.common_kwargs())


@hookimpl
def lfdkit_register_kernels():
    return [MisshapenSpec]
'''

DRIVER = '''
import sys
sys.path.insert(0, sys.argv[1])
import lfdkit.plugins as plugins
plugins.BUILTIN_MODULES = plugins.BUILTIN_MODULES + ("misshapen_plugin",)
from lfdkit import cli
sys.exit(cli.main(sys.argv[2:]))
'''


def _cli(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    (tmp_path / "plug").mkdir(exist_ok=True)
    (tmp_path / "plug" / "misshapen_plugin.py").write_text(PLUGIN)
    return subprocess.run([sys.executable, "-c", DRIVER, str(tmp_path / "plug"), *args],
                          capture_output=True, text=True, timeout=600)


def _task(task_file: Path, rows: int) -> Path:
    text = task_file.read_text().replace("type: se\n    lengthscale: 0.2\n    variance: 1.0",
                                         f"type: misshapen\n    rows: {rows}")
    task_file.write_text(text)
    return task_file


def test_wrong_shape_in_fit_names_the_kernel(task_file, tmp_path):
    res = _cli(tmp_path, "run", str(_task(task_file, 30)), "--out", str(tmp_path / "run"), "--quiet")
    err = res.stderr.strip().splitlines()
    assert res.returncode == 3, res.stderr
    assert len(err) == 1 and "kernel 'misshapen'" in err[0] and "forward returned shape" in err[0], err


def test_plugin_failure_while_validating_is_exit_3_for_run(task_file, tmp_path):
    path = _task(task_file, 0)
    res = _cli(tmp_path, "validate", str(path))
    assert res.returncode == 1  # validate: a problem line
    assert "validate: kernel 'misshapen'" in res.stdout and "forward returned shape" in res.stdout
    res = _cli(tmp_path, "run", str(path), "--out", str(tmp_path / "run"), "--quiet")
    assert res.returncode == 3 and "kernel 'misshapen'" in res.stderr and "Traceback" not in res.stderr
