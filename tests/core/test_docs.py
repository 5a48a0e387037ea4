"""Meta-tests: the documentation matches the code (hooks, generated task-file reference, links)."""

from __future__ import annotations

import re
from pathlib import Path

from lfdkit.hookspecs import KINDS, hook_name

REPO = Path(__file__).resolve().parents[2]


def test_every_hook_documented() -> None:
    text = (REPO / "docs" / "plugins.md").read_text()
    for kind in KINDS:
        assert hook_name(kind) in text, hook_name(kind)


def test_task_file_reference_up_to_date() -> None:
    from lfdkit.spec.docs import generate

    committed = (REPO / "docs" / "task-file.md").read_text()
    assert committed == generate(), "regenerate: python -m lfdkit.spec.docs > docs/task-file.md"


def test_every_registered_field_has_a_description() -> None:
    from lfdkit.registry import get_registry

    missing = []
    for entry in get_registry().all():
        if entry.component is not None:  # protocols and metrics: objects, documented by their docstring
            if not (entry.component.__doc__ or "").strip():
                missing.append(f"{entry.kind}:{entry.name} (docstring)")
            continue
        for name, info in entry.spec_class.model_fields.items():
            if name != "type" and not info.description:
                missing.append(f"{entry.kind}:{entry.name}.{name}")
    assert not missing, missing


def test_readme_links_exist() -> None:
    text = (REPO / "README.md").read_text()
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if not target.startswith("http"):
            assert (REPO / target).exists(), target
