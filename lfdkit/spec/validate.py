"""Validation of task files and component mappings, with readable error messages.

Every problem becomes one line ``FILE:LINE:COL: dotted.field.path: message``
(without ``FILE:LINE:COL`` when the mapping came from Python).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from lfdkit.errors import SpecError
from lfdkit.registry import get_registry, unknown_type_message
from lfdkit.spec.base import Component
from lfdkit.spec.yamlsource import YamlSource, load_yaml


@functools.lru_cache(maxsize=None)
def _adapter(kind: str) -> TypeAdapter:
    return TypeAdapter(Component(kind))


def _message(err: dict[str, Any]) -> str:
    """A user-facing message for one pydantic error."""
    etype: str = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if etype.startswith("lfdkit_component_"):
        kind = ctx.get("kind", etype.removeprefix("lfdkit_component_"))
        names = get_registry().names(kind)
        if not isinstance(value, dict):
            return f"expected a {kind} mapping with a 'type' key (one of: {', '.join(names)}), got {value!r}"
        if "type" not in value:
            return f"missing 'type' of this {kind}; installed {kind} types: {', '.join(names)}"
        return unknown_type_message(kind, value["type"], names)
    if etype == "int_parsing" and isinstance(value, str) and "active_dims" in [str(x) for x in err["loc"]]:
        from lfdkit.builtins.structured_kernels import OutOfScopeName

        if isinstance(value, OutOfScopeName):
            return f"{str(value)!r} {value.problem}: a nested kernel's active_dims index its parent's columns"
        return f"{value!r} is neither a column number nor the name of a task input (see 'inputs')"
    if etype == "extra_forbidden":
        return "unknown key"
    if etype == "missing":
        return "required field is missing"
    if etype == "finite_number":
        return f"must be a finite number, got {value!r}"
    msg = err["msg"]
    if etype in ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "literal_error"):
        return f"{msg}, got {value!r}"
    if (etype.endswith("_type") or etype.endswith("_parsing")) and not isinstance(value, (dict, list)):
        return f"{msg}, got {value!r}"
    return msg


def _clean_loc(data: Any, loc: tuple[Any, ...], etype: str) -> tuple[tuple[Any, ...], tuple[Any, ...] | None]:
    """Drop pydantic's union markers from ``loc`` by walking the input ``data``.

    Returns the location in the user's data and, when a union member marker
    (e.g. ``'constrained-float'``) was dropped, the location of that union.
    A discriminator tag (the ``type`` of the mapping at that point) is dropped
    without marking a union, since only the chosen member reports errors.
    """
    out: list[Any] = []
    union_at: tuple[Any, ...] | None = None
    for i, elem in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(data, dict):
            if elem in data:
                out.append(elem)
                data = data[elem]
                continue
            if data.get("type") == elem:
                continue
            if last and etype in ("missing", "extra_forbidden"):
                out.append(elem)
                continue
        elif isinstance(data, list) and isinstance(elem, int) and 0 <= elem < len(data):
            out.append(elem)
            data = data[elem]
            continue
        if isinstance(elem, str):
            if union_at is None:
                union_at = tuple(out)
            continue
        out.append(elem)
        data = None
    return tuple(out), union_at


def _select_errors(data: Any, errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Clean locations and keep, for each union, only the errors of the member the input meant.

    A union such as ``float | list[float]`` reports a type mismatch for every
    member it did not match; those are dropped when another member reported a
    real problem, and merged into one message when every member mismatched.
    """
    cleaned = []
    for e in errors:
        loc, union_at = _clean_loc(data, tuple(e["loc"]), e["type"])
        cleaned.append((dict(e, loc=loc), union_at))
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    out: list[dict[str, Any]] = []
    for e, union_at in cleaned:
        if union_at is None:
            out.append(e)
        else:
            groups.setdefault(union_at, []).append(e)
    for union_at, errs in groups.items():
        real = [e for e in errs if not (e["type"].endswith("_type") and tuple(e["loc"]) == union_at)]
        if real:
            seen = set()
            for e in real:
                key = (tuple(e["loc"]), e["type"])
                if key not in seen:
                    seen.add(key)
                    out.append(e)
        else:
            msgs = list(dict.fromkeys(e["msg"].removeprefix("Input should be ") for e in errs))
            merged = dict(errs[0], type="union_type", msg="Input should be " + " or ".join(msgs))
            out.append(merged)
    return out


def format_errors(exc: ValidationError, data: Any, source: YamlSource | None = None) -> list[str]:
    """One line per problem in ``exc`` (raised validating ``data``)."""
    lines = []
    for err in _select_errors(data, exc.errors(include_url=False)):
        loc = tuple(err["loc"])
        msg = _message(err)
        if source is not None:
            line, col, dotted = source.position(loc, key=err["type"] == "extra_forbidden")
            lines.append(f"{source.path}:{line}:{col}: {dotted}: {msg}")
        else:
            lines.append(f"{_dotted(loc)}: {msg}")
    return lines


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for p in loc:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def validate_component(kind: str, mapping: Any) -> Any:
    """Validate ``mapping`` as a component of ``kind``; returns its spec object."""
    registry = get_registry()
    if kind not in registry.entries:
        raise SpecError([f"unknown component kind {kind!r}; kinds are {', '.join(registry.entries)}"])
    if hasattr(mapping, "build") and getattr(mapping, "kind", None) == kind:
        return mapping  # already a spec
    try:
        return _adapter(kind).validate_python(mapping)
    except ValidationError as exc:
        raise SpecError(format_errors(exc, mapping)) from None


def load_task_file(path: str | Path) -> Any:
    """Load and validate a task file; a :class:`SpecError` lists every problem."""
    from lfdkit.spec.task import TaskSpec

    source = load_yaml(path)
    if not isinstance(source.data, dict):
        raise SpecError([f"{source.path}:1:1: (top level): a task file must be a mapping of keys to values"])
    try:
        task = TaskSpec.model_validate(source.data)
    except ValidationError as exc:
        raise SpecError(format_errors(exc, source.data, source)) from None
    task._source_path = Path(path).resolve()
    problems = task.check()
    if problems:
        raise SpecError([_locate_problem(source, loc, msg) for loc, msg in problems])
    return task


def _locate_problem(source: YamlSource, loc: tuple[Any, ...], msg: str) -> str:
    line, col, dotted = source.position(loc)
    return f"{source.path}:{line}:{col}: {dotted}: {msg}"
