"""The example plugin packages (examples/plugins/*) install and work as an outside user's would:
each is pip-installed into a temporary target (``--no-deps --no-build-isolation``, so the
shared environment is untouched), its own tests (which call lfdkit.testing's contract suites)
pass with that target on ``PYTHONPATH``, and a task file using all of them runs."""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "plugins"
PACKAGES = sorted(p.name for p in EXAMPLES.iterdir() if (p / "pyproject.toml").is_file())

TASK = """\
name: example-plugins
seed: 0
demonstrations:
  type: files
  paths: ["demos/*.npz"]
align: {type: uniform_phase, n_samples: 40}
outputs: [x, y]
policy:
  type: gp
  kernel: {type: laplace, lengthscale: 0.3}
  optimize: false
execute: {type: point_mass, steps: 200}
evaluate:
  protocol: leave_one_out
  metrics: [rmse]
report:
  plots: false
"""


def _env(target: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(target), env.get("PYTHONPATH", "")])
    return env


@pytest.fixture(scope="module")
def copies(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example packages copied out of the checkout (pip and pytest then write nothing there)."""
    root = tmp_path_factory.mktemp("example-sources")
    for name in PACKAGES:
        shutil.copytree(EXAMPLES / name, root / name,
                        ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    return root


@pytest.fixture(scope="module")
def target(copies: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("examples") / "site"
    for name in PACKAGES:
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                        "--target", str(site), str(copies / name)], check=True, capture_output=True, text=True)
    return site


def test_examples_import_only_the_public_api() -> None:
    """Plugin packages import lfdkit.plugin and lfdkit.testing only, never lfdkit internals."""
    assert len(PACKAGES) >= 2
    for path in EXAMPLES.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for name in names:
                if name == "lfdkit" or name.startswith("lfdkit."):
                    assert name in ("lfdkit.plugin", "lfdkit.testing"), f"{path}: imports {name}"


@pytest.mark.slow
@pytest.mark.parametrize("name", PACKAGES)
def test_example_package_tests_pass_installed(name: str, copies: Path, target: Path, tmp_path: Path) -> None:
    pkg = copies / name
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(pkg),
                        str(pkg / "tests")], capture_output=True, text=True, env=_env(target), cwd=tmp_path,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]


@pytest.mark.slow
def test_a_task_uses_the_installed_examples(target: Path, tmp_path: Path) -> None:
    from lfdkit.data.formats import write_npz
    from lfdkit.testing import example_demonstrations

    (tmp_path / "demos").mkdir()
    for d in example_demonstrations(n_demos=3, n=30):
        write_npz(d, tmp_path / "demos" / f"{d.name}.npz")
    (tmp_path / "task.yaml").write_text(TASK)
    listed = subprocess.run([sys.executable, "-m", "lfdkit", "plugins"], capture_output=True, text=True,
                            env=_env(target), timeout=600)
    assert listed.returncode == 0, listed.stderr
    for line in ("laplace", "uniform_phase", "point_mass", "lfdkit-example-kernel"):
        assert line in listed.stdout, listed.stdout
    r = subprocess.run([sys.executable, "-m", "lfdkit", "run", str(tmp_path / "task.yaml"), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, env=_env(target), timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    # the point mass lags the learnt motion (amplitude 1) a little: finite, well below its size
    assert 0.0 <= report["metrics"]["point_mass_final_error"] < 1.0
    assert 0.0 < report["metrics"]["point_mass_rmse"] < 0.5
    assert report["metrics"]["rmse"] > 0
    assert "point_mass.csv" in report["artifacts"] and (tmp_path / "out" / "point_mass.csv").is_file()
