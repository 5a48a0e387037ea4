"""Validation of task files and component mappings, with readable error messages.

Every problem becomes one line ``FILE:LINE:COL: dotted.field.path: message``
(without ``FILE:LINE:COL`` when the mapping came from Python). A task file's problems are all
reported in one pass, sorted by position (:func:`load_task_file`); ``lfdkit validate --data``
adds the checks against the demonstrations (:mod:`lfdkit.spec.datacheck`).
"""

from __future__ import annotations

import re

import functools
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pydantic import TypeAdapter, ValidationError

from lfdkit.errors import LfdkitError, SpecError
from lfdkit.registry import get_registry, unknown_type_message
from lfdkit.spec.base import Component, ComponentSpec
from lfdkit.spec.yamlsource import YamlSource, load_yaml


@functools.lru_cache(maxsize=None)
def _adapter(kind: str) -> TypeAdapter:
    return TypeAdapter(Component(kind))


def _show(value: Any, limit: int = 80) -> str:
    """``repr(value)``, shortened in the middle when longer than ``limit`` characters (a value
    in a task file may be a 4000-digit number or a long text; one line must stay readable)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit // 2]}...{text[-10:]} ({len(text)} characters)"


def _message(err: dict[str, Any]) -> str:
    """A user-facing message for one pydantic error."""
    etype: str = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if etype.startswith("lfdkit_component_"):
        kind = ctx.get("kind", etype.removeprefix("lfdkit_component_"))
        names = get_registry().names(kind)
        if not isinstance(value, dict):
            return f"expected a {kind} mapping with a 'type' key (one of: {', '.join(names)}), got {_show(value)}"
        if "type" not in value:
            return f"missing 'type' of this {kind}; installed {kind} types: {', '.join(names)}"
        clash = get_registry().conflict_message(kind, value["type"])  # two packages claim it
        return clash or unknown_type_message(kind, value["type"], names)
    if etype == "int_parsing" and isinstance(value, str) and "active_dims" in [str(x) for x in err["loc"]]:
        from lfdkit.spec.input_names import OutOfScopeName

        if isinstance(value, OutOfScopeName):
            return f"{str(value)!r} {value.problem}: a nested kernel's active_dims index its parent's columns"
        return f"{_show(value)} is neither a column number nor the name of a task input (see 'inputs')"
    if etype == "extra_forbidden":
        return "unknown key"
    if etype == "missing":
        return "required field is missing"
    if etype == "finite_number":
        return f"must be a finite number, got {_show(value)}"
    msg = err["msg"]
    if etype in ("value_error", "assertion_error"):  # a validator's own message, without pydantic's
        error = ctx.get("error")  # "Value error, " / "Assertion failed, " prefix
        text = str(error).strip() if error is not None else ""
        return text or msg.removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if etype in ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "literal_error"):
        return f"{msg}, got {_show(value)}"
    if (etype.endswith("_type") or etype.endswith("_parsing")) and not isinstance(value, (dict, list)):
        return f"{msg}, got {_show(value)}"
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
    if isinstance(mapping, ComponentSpec) and mapping.kind == kind:
        return mapping  # already a spec
    try:
        with validation_errors():
            return _adapter(kind).validate_python(mapping)
    except ValidationError as exc:
        raise SpecError(format_errors(exc, mapping)) from None


@contextmanager
def validation_errors() -> Iterator[None]:
    """An exception other than ``ValueError``/``AssertionError`` (which pydantic turns into a
    problem line) escaping a component spec's validators during validation, attributed to that
    spec (``validate: kernel 'x' (package version) raised KeyError: ...``,
    :mod:`lfdkit.attribution`); one raised outside any component's code passes unchanged."""
    from lfdkit.attribution import component_in_traceback, component_errors

    try:
        yield
    except ValidationError:
        raise
    except Exception as exc:
        found = component_in_traceback(exc.__traceback__)
        if found is None or (isinstance(exc, LfdkitError) and exc.attribution is not None):
            raise
        with component_errors("validate", *found):
            raise


class TaskFileError(SpecError):
    """The problems of a task file (:func:`load_task_file`), with what could still be checked:
    ``task``, the task validated without the values set aside (``None`` when a required section
    had to go), and ``aside``, where those values were (locations in the file's data). ``lfdkit
    validate --data`` runs the data checks that do not depend on them
    (:func:`lfdkit.spec.datacheck.data_problems`)."""

    def __init__(self, problems: list[str], task: Any = None, aside: list[tuple[Any, ...]] | None = None,
                 source: YamlSource | None = None):
        super().__init__(problems)
        self.task = task
        self.aside = list(aside or [])
        self.source = source  #: the parsed file (positions), so that nothing reads it again


def load_task_file(path: str | Path) -> Any:
    """Load and validate a task file; a :class:`TaskFileError` (a :class:`SpecError`) lists every
    problem, sorted by position.

    Everything knowable is reported in one pass: the schema errors of every field, and the
    task-level checks (metric and protocol names, protocol settings and options, kernels
    against the inputs, via-point widths, components' ``task_problems``) on the parts of the
    task that are valid. Where schema errors were found, the offending values are set aside
    (:func:`_set_aside`) and the checks run on the rest; a check that depends on a part set
    aside is skipped (:data:`_DEPENDS`), since its verdict would be about a value the file does
    not hold. A component of an unknown type (or without one) is replaced by a placeholder of its
    kind (:func:`_stand_in`) rather than removed, so that a required field holding it (e.g.
    ``policy.kernel``) does not take its whole section with it: only the checks that depend on
    that component are skipped. A YAML syntax error or a duplicate key stops at the YAML stage
    (the structure, or which value was meant, is unknown); so does a missing or unusable required
    section (``name``, ``outputs``, ``demonstrations``, ``policy``) for the task-level checks.
    """
    from lfdkit.spec.task import TaskSpec

    source = load_yaml(path)
    if not isinstance(source.data, dict):
        raise SpecError([f"{source.path}:1:1: (top level): a task file must be a mapping of keys to values"])
    if source.data and not set(map(str, source.data)) & set(TaskSpec.model_fields):
        # not a task file at all (e.g. a path pointing at some other file): its keys are not echoed
        raise SpecError([f"{source.path}:1:1: (top level): not an lfdkit task file: none of its "
                         f"{len(source.data)} top-level key(s) is a task-file field (name, demonstrations, "
                         "inputs, outputs, policy, ...)"])
    found: list[tuple[int, int, str]] = []
    try:
        with validation_errors():
            task = TaskSpec.model_validate(source.data)
        aside: list[tuple[Any, ...]] = []
    except ValidationError as exc:
        found += _positioned_errors(exc, source.data, source)
        with validation_errors():
            task, aside = _set_aside(TaskSpec, source.data, exc)
    if task is not None:
        task._source_path = Path(path).resolve()
        task._source = source
        with validation_errors():  # the task-level checks call components' own (task_problems, ...)
            checked = task.check()
        problems = [(loc, msg) for loc, msg in checked if not _depends_on(loc, aside)]
        found += [(*source.position(loc)[:2], _locate_problem(source, loc, msg)) for loc, msg in problems]
    if found:
        raise TaskFileError([text for *_, text in sorted(found, key=lambda f: (f[0], f[1]))], task, aside, source)
    # valid, but probably not what was meant: ``lfdkit validate`` / ``run`` print these lines
    task._warning_lines = [_locate_problem(source, loc, f"warning: {msg}") for loc, msg in task.warnings()]
    return task


def _positioned_errors(exc: ValidationError, data: Any, source: YamlSource) -> list[tuple[int, int, str]]:
    """(line, column, line of :func:`format_errors`) per problem in ``exc``."""
    out = []
    for err in _select_errors(data, exc.errors(include_url=False)):
        loc = tuple(err["loc"])
        line, col, dotted = source.position(loc, key=err["type"] == "extra_forbidden")
        out.append((line, col, f"{source.path}:{line}:{col}: {dotted}: {_message(err)}"))
    return out


#: Rounds of :func:`_set_aside` (each sets aside at least one more value).
_MAX_ROUNDS = 50


def _set_aside(model: Any, data: dict[str, Any], exc: ValidationError) -> tuple[Any, list[tuple[Any, ...]]]:
    """The task validated from ``data`` without the values that make it invalid, and where those were.

    An unknown key is dropped (the model never reads it, so nothing depends on it and it is not
    listed). Any other invalid value is removed at the nearest mapping key above it, so that its
    field takes its default; a value a required field then misses takes its enclosing mapping
    with it, and so on up. Returns ``(None, ...)`` when a required top-level section had to go
    (nothing task-wide can then be checked). The removed locations are returned (in the user's
    data) so that checks depending on them are skipped.
    """
    import copy

    data = copy.deepcopy(data)
    aside: list[tuple[Any, ...]] = []
    for _ in range(_MAX_ROUNDS):
        removed = False
        for err in _select_errors(data, exc.errors(include_url=False)):
            loc = tuple(err["loc"])
            if err["type"].startswith("lfdkit_component_") and _stand_in(data, loc, err):
                removed = True
                aside.append(loc)
                continue
            if err["type"] != "extra_forbidden":
                loc = _mapping_key(data, loc, err["type"] == "missing")
                if not loc:
                    return None, aside
            if _remove(data, loc):
                removed = True
                if err["type"] != "extra_forbidden":
                    aside.append(loc)
        if not removed:
            return None, aside
        try:
            return model.model_validate(data), aside
        except ValidationError as again:
            exc = again
    return None, aside


def _stand_in(data: Any, loc: tuple[Any, ...], err: dict[str, Any]) -> bool:
    """Put a placeholder component in place of the unusable one at ``loc`` (an unknown ``type``,
    no ``type``, not a mapping); whether one was put. The placeholder is the first installed type
    of that kind that validates from ``{type: NAME}`` alone, so that the field holding it (e.g. the
    required ``policy.kernel``, or one item of a list) stays valid and the rest of the task can be
    checked; it is never judged itself (``loc`` is set aside, see :func:`_depends_on`)."""
    kind = (err.get("ctx") or {}).get("kind", err["type"].removeprefix("lfdkit_component_"))
    stand_in = _placeholder(kind)
    if stand_in is None or not loc:
        return False
    node = data
    for elem in loc[:-1]:
        if isinstance(node, dict) and elem in node:
            node = node[elem]
        elif isinstance(node, list) and isinstance(elem, int) and 0 <= elem < len(node):
            node = node[elem]
        else:
            return False
    last = loc[-1]
    if (isinstance(node, dict) and last in node) or (isinstance(node, list) and isinstance(last, int)
                                                     and 0 <= last < len(node)):
        if node[last] == stand_in:
            return False
        node[last] = dict(stand_in)
        return True
    return False


@functools.lru_cache(maxsize=None)
def _placeholder_type(kind: str) -> str | None:
    try:
        names = get_registry().names(kind)
    except (KeyError, ValueError):
        return None
    for name in names:
        try:
            _adapter(kind).validate_python({"type": name})
        except (ValidationError, ValueError, TypeError):
            continue
        return name
    return None


def _placeholder(kind: str) -> dict[str, Any] | None:
    """``{type: NAME}`` of the first installed ``kind`` type that is valid with defaults alone."""
    name = _placeholder_type(kind)
    return None if name is None else {"type": name}


def _mapping_key(data: Any, loc: tuple[Any, ...], missing: bool) -> tuple[Any, ...]:
    """The longest prefix of ``loc`` that ends at a key present in a mapping of ``data`` (for a
    missing field: of the mapping that misses it, at its own key); ``()`` for the top level."""
    if missing:
        loc = loc[:-1]
    path: list[Any] = []
    best: tuple[Any, ...] = ()
    node = data
    for elem in loc:
        if isinstance(node, dict) and elem in node:
            path.append(elem)
            best = tuple(path)
            node = node[elem]
        elif isinstance(node, list) and isinstance(elem, int) and 0 <= elem < len(node):
            path.append(elem)
            node = node[elem]
        else:
            break
    return best


def _remove(data: Any, loc: tuple[Any, ...]) -> bool:
    """Delete the mapping key at ``loc`` from ``data``; whether it was there."""
    node = data
    for elem in loc[:-1]:
        try:
            node = node[elem]
        except (KeyError, IndexError, TypeError):
            return False
    if isinstance(node, dict) and loc and loc[-1] in node:
        del node[loc[-1]]
        return True
    return False


#: Which task-level checks depend on which sections: a problem located under a key (the longest
#: that matches) is reported only when nothing under the listed sections was set aside (nor
#: anything inside or above the problem's own location). ``()`` stands for any section: checks
#: of plugin components (``execute``, ``align``, ``demonstrations``) may read the whole task.
_DEPENDS: dict[tuple[Any, ...], tuple[tuple[Any, ...], ...]] = {
    ("name",): (),
    ("inputs",): (("inputs",),),
    ("outputs",): (("outputs",),),
    ("evaluate",): (("evaluate", "protocol"), ("align",)),
    ("evaluate", "variants"): (("evaluate", "protocol"), ("inputs",), ("outputs",)),
    ("orientation_outputs",): (("outputs",), ("align",), ("adapt",), ("derivatives",)),
    ("derivatives",): (("inputs",), ("outputs",), ("policy",)),
    ("policy",): (("inputs",), ("outputs",), ("derivatives",)),
    ("adapt",): (("inputs",), ("outputs",)),
}


def _depends_on(loc: tuple[Any, ...], aside: list[tuple[Any, ...]]) -> bool:
    """Whether the problem at ``loc`` depends on a value set aside (see :data:`_DEPENDS`)."""
    if not aside:
        return False
    for a in aside:
        n = min(len(a), len(loc))
        if tuple(a[:n]) == tuple(loc[:n]):
            return True
    keys = [k for k in _DEPENDS if tuple(loc[:len(k)]) == k]
    deps = _DEPENDS[max(keys, key=len)] if keys else ((),)
    return any(tuple(a[:len(d)]) == d for d in deps for a in aside)


def _locate_problem(source: YamlSource, loc: tuple[Any, ...], msg: str) -> str:
    line, col, dotted = source.position(loc)
    return f"{source.path}:{line}:{col}: {dotted}: {msg}"


_SETTING = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*): ")


def locate_message(path: str | Path, message: str) -> str:
    """``message`` of a run-time error that starts with a task setting (``evaluate.test_fraction:
    ...``) prefixed with that setting's ``FILE:LINE:COL`` in the task file ``path``; else as it is.
    The setting must be present in the file (a default that the file does not write is not
    located), and a message that is located already is left alone."""
    m = _SETTING.match(message)
    if m is None:
        return message
    loc: list[Any] = []
    for part in re.findall(r"[A-Za-z_]\w*|\[\d+\]", m.group(1)):
        loc.append(int(part[1:-1]) if part.startswith("[") else part)
    try:
        source = load_yaml(path)
    except (SpecError, OSError):
        return message
    data: Any = source.data
    for elem in loc:  # every part must be in the file
        if isinstance(data, dict) and elem in data:
            data = data[elem]
        elif isinstance(data, list) and isinstance(elem, int) and 0 <= elem < len(data):
            data = data[elem]
        else:
            return message
    line, col, _ = source.position(tuple(loc))
    return f"{source.path}:{line}:{col}: {message}"
