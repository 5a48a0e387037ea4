"""The core's layers: the task-file model, validation, registry and pipeline never import the
built-in components (they are plugins like any other, registered through the hooks)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

LFDKIT = Path(__file__).resolve().parents[2] / "lfdkit"
CORE = sorted([*(LFDKIT / "spec").glob("*.py"), LFDKIT / "registry.py", LFDKIT / "pipeline.py",
               LFDKIT / "evaluation.py", LFDKIT / "cli.py", LFDKIT / "runfolder.py", LFDKIT / "persist.py"])


def _imports(path: Path) -> list[str]:
    names: list[str] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


@pytest.mark.parametrize("path", CORE, ids=lambda p: p.relative_to(LFDKIT).as_posix())
def test_core_never_imports_the_builtins(path: Path) -> None:
    bad = [n for n in _imports(path) if n == "lfdkit.builtins" or n.startswith("lfdkit.builtins.")]
    assert not bad, f"{path.name} imports {bad}"
