"""The layers of lfdkit (docs/architecture.md, "Layers"), checked over every module:

- the core (task-file model and validation, registry, plugin manager, pipeline, run context,
  evaluation, persistence, report, CLI) never imports the built-in components
  (``lfdkit.builtins``: they are plugins like any other, loaded by the plugin manager by name)
  nor a plugin package;
- the numerics (``lfdkit.gp``, ``lie``, ``policies``, ``alignment``, ``adaptation``,
  ``uncertainty``, ``metrics``, ``inputs``, ``data``) never import pydantic, pluggy, YAML or the
  plumbing (spec, registry, plugins, pipeline, evaluation, report, CLI).

Statically: every ``import`` in every module (module level, inside functions and under
``TYPE_CHECKING`` alike; relative imports resolved), and the transitive closure of the
module-level imports. Dynamically: importing each numerics package in a fresh interpreter
loads none of pydantic, pluggy, yaml or the plumbing.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LFDKIT = ROOT / "lfdkit"

CORE = ("lfdkit.spec", "lfdkit.registry", "lfdkit.plugins", "lfdkit.pipeline", "lfdkit.context", "lfdkit.runcontext",
        "lfdkit.evaluation", "lfdkit.persist", "lfdkit.runfolder", "lfdkit.report", "lfdkit.cli",
        "lfdkit.command", "lfdkit.hookspecs", "lfdkit.contracts", "lfdkit.inputs", "lfdkit.scaffold")
NUMERICS = ("lfdkit.gp", "lfdkit.lie", "lfdkit.policies", "lfdkit.alignment", "lfdkit.adaptation",
            "lfdkit.uncertainty", "lfdkit.metrics", "lfdkit.inputs", "lfdkit.data")
PLUMBING = ("pydantic", "pluggy", "yaml", "lfdkit.spec", "lfdkit.registry", "lfdkit.plugins",
            "lfdkit.plugin", "lfdkit.hookspecs", "lfdkit.command", "lfdkit.builtins", "lfdkit.pipeline",
            "lfdkit.context", "lfdkit.runcontext", "lfdkit.evaluation", "lfdkit.cli", "lfdkit.scaffold",
            # the report's figures and console (lfdkit.report.progress, a progress line on stderr
            # that imports only rich, is not plumbing)
            "lfdkit.report.plots", "lfdkit.report.console", "lfdkit.report.letters", "lfdkit.report.policy_plot")


def _plugin_packages() -> set[str]:
    """Top-level import names of the plugin distributions in this repository."""
    found = {p.name for p in ROOT.glob("plugins/*/src/*") if (p / "__init__.py").exists()}
    found |= {p.name for p in ROOT.glob("examples/plugins/*/src/*") if (p / "__init__.py").exists()}
    return found


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(LFDKIT.rglob("*.py"))}


def _under(name: str, prefixes: tuple[str, ...] | set[str]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


@lru_cache(maxsize=None)
def _imports(module: str) -> tuple[tuple[str, int, bool], ...]:
    """``(imported name, line, at module level)`` of every import in ``module``: ``from a import
    b`` gives ``a`` and ``a.b``; relative imports are resolved against the module's package."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    nested: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)) or (
                isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)):
            nested |= {id(n) for n in ast.walk(node) if n is not node} | (
                {id(n) for b in node.body for n in ast.walk(b)} if isinstance(node, ast.If) else set())
    found: list[tuple[str, int, bool]] = []
    for node in ast.walk(tree):
        top = id(node) not in nested
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno, top) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                stem = package[:len(package) - (node.level - 1)]
                base = ".".join(stem + ([node.module] if node.module else []))
            found.append((base, node.lineno, top))
            found += [(f"{base}.{a.name}", node.lineno, top) for a in node.names]
    return tuple(found)


def _known(name: str) -> str | None:
    """The lfdkit module ``name`` refers to (``lfdkit.gp.exact.ExactGP`` -> ``lfdkit.gp.exact``)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _closure(module: str) -> dict[str, list[str]]:
    """Every module imported when ``module`` is (module-level imports, transitively; a module
    also imports its packages), each with the chain that imports it."""
    chains: dict[str, list[str]] = {module: [module]}
    todo = [module]
    while todo:
        m = todo.pop()
        parents = [".".join(m.split(".")[:k]) for k in range(1, m.count(".") + 1)]
        names = [n for n, _, top in _imports(m) if top] + parents
        for name in names:
            target = _known(name) or name
            if target not in chains:
                chains[target] = chains[m] + [target]
                if target in MODULES:
                    todo.append(target)
    return chains


def _violations(prefixes: tuple[str, ...], forbidden: set[str] | tuple[str, ...]) -> list[str]:
    bad = []
    for module in MODULES:
        if not _under(module, prefixes):
            continue
        for name, line, _ in _imports(module):
            if _under(name, forbidden) and not _under(module, forbidden):
                where = MODULES[module]
                where = where.relative_to(ROOT) if where.is_relative_to(ROOT) else where
                bad.append(f"{where}:{line} imports {name}")
    return sorted(set(bad))


def test_the_checker_sees_relative_and_function_level_imports(tmp_path: Path) -> None:
    """The checker itself: ``from ..builtins import x`` inside a function is an import of
    ``lfdkit.builtins.x`` (the former test read only absolute module names)."""
    module = "lfdkit.spec.task"
    names = {n for n, _, _ in _imports(module)}
    assert any(_under(n, ("lfdkit",)) for n in names)
    source = "def f():\n    from ..builtins import kernels\n"
    tree_module = "lfdkit.spec.fake_for_test"
    MODULES[tree_module] = tmp_path / "fake_for_test.py"
    MODULES[tree_module].write_text(source, encoding="utf-8")
    try:
        got = _imports(tree_module)
        assert ("lfdkit.builtins.kernels", 2, False) in got
        assert _violations(("lfdkit.spec.fake_for_test",), ("lfdkit.builtins",))
    finally:
        del MODULES[tree_module]
        _imports.cache_clear()


def test_the_core_never_imports_the_builtins_or_a_plugin_package() -> None:
    bad = _violations(CORE, ("lfdkit.builtins", *sorted(_plugin_packages())))
    assert not bad, "the core imports the built-ins or a plugin package:\n" + "\n".join(bad)


def test_the_numerics_never_import_the_plumbing() -> None:
    bad = _violations(NUMERICS, PLUMBING)
    assert not bad, "numerics import pydantic, pluggy, yaml or the plumbing:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", NUMERICS)
def test_the_numerics_do_not_reach_the_plumbing_through_module_imports(package: str) -> None:
    bad = {m: chain for m, chain in _closure(package).items() if _under(m, PLUMBING)}
    assert not bad, "\n".join(" -> ".join(chain) for chain in bad.values())


def test_importing_the_numerics_loads_no_pydantic_pluggy_yaml_or_plumbing() -> None:
    code = (
        "import importlib, json, sys\n"
        f"pkgs = {list(NUMERICS)!r}; bad = {list(PLUMBING)!r}\n"
        "out = {}\n"
        "for p in pkgs:\n"
        "    importlib.import_module(p)\n"
        "    out[p] = sorted(m for m in sys.modules if any(m == b or m.startswith(b + '.') for b in bad))\n"
        "print(json.dumps(out))\n"
    )
    # one interpreter per package would be stricter but slow; the packages are imported one after
    # another, so a package is blamed for what it loads first
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    loaded = json.loads(result.stdout.strip().splitlines()[-1])
    first = {p: mods for p, mods in loaded.items() if mods}
    assert not first, f"importing the numerics loaded the plumbing: {first}"


def test_nothing_the_pipeline_calls_imports_it() -> None:
    """The evaluation protocols and the plots took ``RunContext`` from ``lfdkit.pipeline``, which
    imports them: the evaluation <-> pipeline <-> plots cycle. ``RunContext`` lives in
    ``lfdkit.runcontext`` now: no module the pipeline imports (directly or not, at any level;
    the package root's lazy API aside) imports the pipeline back. Only entry points do
    (``lfdkit.run``, the CLI and its commands)."""
    reached, todo = {"lfdkit.pipeline"}, ["lfdkit.pipeline"]
    while todo:
        for name, _, _ in _imports(todo.pop()):
            target = _known(name)
            if target and target != "lfdkit" and target not in reached:
                reached.add(target)
                todo.append(target)
    bad = [f"{module}:{line} imports {name}" for module in sorted(reached - {"lfdkit.pipeline"})
           for name, line, _ in _imports(module) if _under(name, ("lfdkit.pipeline",))]
    assert len(reached) > 20  # the walk itself works (evaluation, plots, spec, registry, ...)
    assert {"lfdkit.evaluation", "lfdkit.report.plots", "lfdkit.runcontext"} <= reached
    assert not bad, "\n".join(sorted(set(bad)))
