"""The code of docs/plugins.md works: every ``python`` block is run in order as one module (as a
plugin author would paste them), its components registered as if the package were installed,
and every ``test_*`` function the blocks define passes."""

from __future__ import annotations

import inspect
import re
import sys
import types
from pathlib import Path
from typing import Any

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "plugins.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
#: kinds whose components must be in the registry for their test (load_policy, evaluate.protocol)
REGISTERED = {"lfdkit_register_adaptations": "adaptation", "lfdkit_register_protocols": "protocol"}


def test_the_doc_imports_only_the_public_api() -> None:
    assert len(BLOCKS) >= 14
    for block in BLOCKS:
        for module in re.findall(r"^\s*(?:from|import)\s+(lfdkit[\w.]*)", block, flags=re.M):
            assert module in ("lfdkit.plugin", "lfdkit.testing"), module


def test_every_kind_is_walked_through() -> None:
    text = "\n".join(BLOCKS)
    for hook in ("kernels", "interfaces", "aligners", "adaptations", "metrics", "protocols", "backends"):
        assert f"def lfdkit_register_{hook}()" in text, hook


@pytest.fixture
def doc_module() -> Any:
    from lfdkit.registry import Entry, get_registry

    module = types.ModuleType("lfdkit_plugins_doc")
    sys.modules[module.__name__] = module
    added: list[tuple[str, str]] = []
    tests: list[Any] = []
    try:
        for block in BLOCKS:
            before = set(module.__dict__)
            exec(compile(block, f"{DOC}:block", "exec"), module.__dict__)  # noqa: S102
            new = set(module.__dict__) - before
            for hook, kind in REGISTERED.items():
                if hook in new:
                    for item in module.__dict__[hook]():
                        name = item.type_name() if isinstance(item, type) else item.name
                        spec_class = item if isinstance(item, type) else type(item)
                        component = None if isinstance(item, type) else item
                        get_registry().add(Entry(kind, name, spec_class, "doc", "lfdkit-plugins-doc", "0",
                                                 component=component))
                        added.append((kind, name))
            tests += [module.__dict__[n] for n in sorted(new) if n.startswith("test_")]
        yield tests
    finally:
        for kind, name in added:
            get_registry().entries[kind].pop(name, None)
        sys.modules.pop(module.__name__, None)


@pytest.mark.slow
def test_the_doc_examples_pass_their_tests(doc_module: list[Any], tmp_path: Path) -> None:
    names = [t.__name__ for t in doc_module]
    assert len(names) >= 7, names
    for k, test in enumerate(doc_module):
        args = [tmp_path / str(k)] if inspect.signature(test).parameters else []
        for a in args:
            a.mkdir()
        test(*args)
