"""Plugin loading (lfdkit.plugins, lfdkit.registry): built-ins, entry points, duplicates, tracing.

The third-party test creates a real package in a temporary folder, installs it
with pip (``--target``, so the shared environment is untouched) and runs the
``lfdkit`` command line with that folder on ``PYTHONPATH``, so the entry point
is discovered exactly as for a user's installed plugin.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from lfdkit.hookspecs import KINDS, hook_name
from lfdkit.plugins import BUILTIN_MODULES, collect, make_plugin_manager
from lfdkit.registry import Entry, Registry

PLUGIN_SRC = '''
"""A third-party lfdkit plugin: a rational-quadratic-like test kernel."""
from typing import ClassVar, Literal

from lfdkit import hookimpl
from lfdkit.gp.kernels.base import Kernel
from lfdkit.builtins.kernels import KernelSpec


class Cauchy(Kernel):
    """k(x, x') = variance / (1 + |x - x'|^2 / lengthscale^2)."""

    type_name = "cauchy"

    def __init__(self, lengthscale=1.0, variance=1.0, active_dims=None, **hp):
        super().__init__(active_dims=active_dims, **hp)
        self._add_parameter("lengthscale", lengthscale)
        self._add_parameter("variance", variance)

    def forward(self, X1, X2):
        d2 = ((X1[:, None, :] - X2[None, :, :]) ** 2).sum(-1)
        return self.variance.value / (1.0 + d2 / self.lengthscale.value**2)

    def forward_diag(self, X):
        return self.variance.value.expand(X.shape[0])


class CauchySpec(KernelSpec):
    hyperparameters: ClassVar[tuple[str, ...]] = ("lengthscale", "variance")
    type: Literal["cauchy"] = "cauchy"
    lengthscale: float = 1.0
    variance: float = 1.0

    def build(self):
        return Cauchy(self.lengthscale, self.variance, **self.common_kwargs())


@hookimpl
def lfdkit_register_kernels():
    return [CauchySpec]
'''

PYPROJECT = '''
[build-system]
requires = ["setuptools>=61"]
build-backend = "setuptools.build_meta"

[project]
name = "lfdkit-cauchy"
version = "0.3.1"

[project.entry-points.lfdkit]
cauchy = "lfdkit_cauchy"
'''


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A plugin package built and installed for real into a target folder."""
    root = tmp_path_factory.mktemp("plugin")
    pkg = root / "src"
    (pkg / "lfdkit_cauchy").mkdir(parents=True)
    (pkg / "lfdkit_cauchy" / "__init__.py").write_text(PLUGIN_SRC)
    (pkg / "pyproject.toml").write_text(PYPROJECT)
    target = root / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(pkg)],
        check=True, capture_output=True, text=True,
    )
    assert list(target.glob("lfdkit_cauchy-0.3.1.dist-info/entry_points.txt"))
    return target


def lfdkit_cli(*args: str, pythonpath: Path | None = None, cwd: Path | None = None,
               env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    full_env = dict(os.environ, **(env or {}))
    if pythonpath is not None:
        full_env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), full_env.get("PYTHONPATH", "")])
    return subprocess.run([sys.executable, "-m", "lfdkit", *args], capture_output=True, text=True,
                          env=full_env, cwd=cwd, timeout=600)


def test_every_kind_has_a_hook() -> None:
    pm = make_plugin_manager(autoload=False)
    for kind in KINDS:
        assert hasattr(pm.hook, hook_name(kind))
        assert getattr(pm.hook, hook_name(kind)).spec.function.__doc__


def test_builtins_register_through_hooks() -> None:
    pm = make_plugin_manager(autoload=False)
    names = {pm.get_name(p) for p in pm.get_plugins()}
    assert {"lfdkit.builtins.kernels", "lfdkit.builtins.policies"} <= names <= set(BUILTIN_MODULES)
    reg = collect(pm)
    assert {"se", "matern"} <= set(reg.names("kernel"))
    assert reg.get("kernel", "se").package == "lfdkit"


def test_duplicate_type_names_both_packages() -> None:
    """A name two packages register is left out (not an error for every command); using it names
    both (more in test_plugin_conflicts.py)."""
    from lfdkit.errors import SpecError

    reg = Registry()

    class A: ...

    class B: ...

    reg.add(Entry("kernel", "se", A, "lfdkit.builtins.kernels", "lfdkit", "0.1.0"))
    reg.add(Entry("kernel", "se", B, "other.plugin", "other-pkg", "2.0"))
    with pytest.raises(SpecError) as info:
        reg.get("kernel", "se")
    msg = str(info.value)
    assert "lfdkit 0.1.0" in msg and "other-pkg 2.0" in msg and "'se'" in msg


def test_third_party_plugin_listed(installed_plugin: Path) -> None:
    res = lfdkit_cli("plugins", pythonpath=installed_plugin)
    assert res.returncode == 0, res.stderr
    row = [line.split() for line in res.stdout.splitlines() if " cauchy " in f" {line} "]
    assert row and row[0][:4] == ["kernel", "cauchy", "lfdkit-cauchy", "0.3.1"]


def test_autoload_can_be_disabled(installed_plugin: Path) -> None:
    res = lfdkit_cli("plugins", pythonpath=installed_plugin, env={"LFDKIT_DISABLE_PLUGIN_AUTOLOAD": "1"})
    assert res.returncode == 0
    assert "cauchy" not in res.stdout and "se" in res.stdout


def test_hook_tracing(installed_plugin: Path) -> None:
    res = lfdkit_cli("--trace-hooks", "plugins", pythonpath=installed_plugin)
    assert res.returncode == 0
    assert "lfdkit_register_kernels" in res.stderr


def test_third_party_kernel_used_from_task_file(installed_plugin: Path, task_file: Path, tmp_path: Path) -> None:
    text = task_file.read_text().replace("type: se\n    lengthscale: 0.2\n    variance: 1.0", "type: cauchy\n    lengthscale: 0.3\n    active_dims: [phase]\n    fixed: [variance]")
    task_file.write_text(text)
    out = tmp_path / "out"
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet", pythonpath=installed_plugin)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["metrics"]["r2"] > 0.5
    saved = json.loads((out / "policy" / "policy.json").read_text())
    assert "cauchy" in json.dumps(saved)
    assert '"fixed": ["variance"]' in json.dumps(saved)  # the common keys of every kernel work in a plugin


def test_third_party_type_unknown_without_plugin(task_file: Path) -> None:
    task_file.write_text(task_file.read_text().replace("type: se\n", "type: cauchy\n"))
    res = lfdkit_cli("validate", str(task_file), env={"LFDKIT_DISABLE_PLUGIN_AUTOLOAD": "1"})
    assert res.returncode == 1
    assert "unknown kernel type 'cauchy'" in res.stdout and "Traceback" not in res.stdout + res.stderr


def test_broken_plugin_named_in_error(tmp_path: Path) -> None:
    pkg = tmp_path / "src"
    (pkg / "lfdkit_broken").mkdir(parents=True)
    (pkg / "lfdkit_broken" / "__init__.py").write_text("import does_not_exist_anywhere\n")
    (pkg / "pyproject.toml").write_text(
        PYPROJECT.replace("lfdkit-cauchy", "lfdkit-broken").replace('cauchy = "lfdkit_cauchy"', 'broken = "lfdkit_broken"')
    )
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(pkg)], check=True, capture_output=True)
    res = lfdkit_cli("plugins", pythonpath=target)
    assert res.returncode == 2
    assert "'broken'" in res.stderr and "lfdkit-broken 0.3.1" in res.stderr and "does_not_exist_anywhere" in res.stderr
    assert "Traceback" not in res.stderr


def _plugin_folder(root: Path, name: str, source: str) -> Path:
    """A plugin module with its distribution metadata (what pip would install), on a folder for PYTHONPATH."""
    root.mkdir()
    (root / f"plug_{name}.py").write_text(textwrap.dedent(source))
    info = root / f"lfdkit_{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: lfdkit-{name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[lfdkit]\n{name} = plug_{name}\n")
    return root


@pytest.mark.parametrize("name, body, message", [
    ("raisehook", 'raise RuntimeError("boom in plugin")',
     "the lfdkit plugin 'raisehook' of lfdkit-raisehook 0.1: lfdkit_register_kernels failed: RuntimeError: "
     "boom in plugin"),
    ("badreturn", "return 5",
     "the lfdkit plugin 'badreturn' of lfdkit-badreturn 0.1: lfdkit_register_kernels returned 5, not a list of "
     "ComponentSpec subclasses"),
    ("badclass", 'return ["se"]',
     "the lfdkit plugin 'badclass' of lfdkit-badclass 0.1: lfdkit_register_kernels returned 'se', not a "
     "ComponentSpec subclass"),
])
def test_broken_hook_named_in_error(tmp_path: Path, name: str, body: str, message: str) -> None:
    folder = _plugin_folder(tmp_path / "site", name, f"""
        import lfdkit

        @lfdkit.hookimpl
        def lfdkit_register_kernels():
            {body}
        """)
    res = lfdkit_cli("plugins", pythonpath=folder)
    assert res.returncode == 2
    assert message in res.stderr and "Traceback" not in res.stderr, res.stderr
