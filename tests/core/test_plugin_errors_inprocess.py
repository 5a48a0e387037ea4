"""A kernel whose forward returns the wrong shape is named (not the policy), and a plugin failure
met while validating makes ``lfdkit run`` exit with status 3 like any other plugin failure."""

from __future__ import annotations

import sys
import types
from pathlib import Path
from typing import ClassVar, Literal

import pytest

from lfdkit import cli
from lfdkit.registry import reset_registry


def _module() -> types.ModuleType:
    from lfdkit.plugin import Kernel, KernelSpec, hookimpl

    class Misshapen(Kernel):
        type_name = "misshapen"

        def __init__(self, rows: int = 0, active_dims=None, **hp):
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

    mod = types.ModuleType("misshapen_plugin")

    @hookimpl
    def lfdkit_register_kernels():
        return [MisshapenSpec]

    mod.lfdkit_register_kernels = lfdkit_register_kernels  # type: ignore[attr-defined]
    return mod


@pytest.fixture
def plugin(monkeypatch):
    import lfdkit.plugins as plugins

    mod = _module()
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setattr(plugins, "BUILTIN_MODULES", plugins.BUILTIN_MODULES + (mod.__name__,))
    reset_registry()
    yield
    reset_registry()


def _task(task_file: Path, rows: int) -> Path:
    text = task_file.read_text().replace("type: se\n    lengthscale: 0.2\n    variance: 1.0",
                                         f"type: misshapen\n    rows: {rows}")
    task_file.write_text(text)
    return task_file


def test_wrong_shape_in_fit_names_the_kernel(plugin, task_file, tmp_path, capsys):
    status = cli.main(["run", str(_task(task_file, 30)), "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == cli.EXIT_PLUGIN_ERROR, err
    assert len(err) == 1 and "kernel 'misshapen'" in err[0] and "forward returned shape" in err[0], err


def test_plugin_failure_while_validating_is_exit_3_for_run(plugin, task_file, tmp_path, capsys):
    path = _task(task_file, 0)
    assert cli.main(["validate", str(path)]) == 1  # validate: a problem line
    out = capsys.readouterr().out
    assert "validate: kernel 'misshapen'" in out and "forward returned shape" in out
    status = cli.main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"])
    err = capsys.readouterr().err
    assert status == cli.EXIT_PLUGIN_ERROR and "kernel 'misshapen'" in err and "Traceback" not in err
