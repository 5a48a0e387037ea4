"""Input names in a task file's ``active_dims``: resolved to design-matrix columns.

A kernel mapping may name task inputs (``active_dims: [phase, letter]``) instead of column
numbers. The columns are the task's ``inputs`` in order, one each, six for an ``se3`` input
(:data:`lfdkit.inputs.SE3_SUFFIXES`). Plumbing of the task file (no mathematics): used when the
task model is validated (:mod:`lfdkit.spec.task`) and by validation's messages.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from lfdkit.inputs import SE3_SUFFIXES
from lfdkit.spec.types import level_text


def _variables(inputs: Sequence[Any]) -> list[dict[str, Any]]:
    out = []
    for v in inputs:
        if isinstance(v, str):
            out.append({"name": v})
        elif isinstance(v, Mapping):
            out.append(dict(v))
        else:  # a VariableSpec
            out.append({"name": v.name, "type": getattr(v, "type", "real"), "levels": getattr(v, "levels", None)})
    return out


class OutOfScopeName(str):
    """An input name in a nested ``active_dims`` that its enclosing kernel does not see (left in
    place by ``resolve_input_names(strict=False)`` for validation to report with its position)."""

    def __new__(cls, name: str, scope: Sequence[Any]) -> "OutOfScopeName":
        obj = super().__new__(cls, name)
        obj.scope = list(scope)
        return obj

    @property
    def problem(self) -> str:
        return f"is not among the columns of the enclosing kernel ({', '.join(map(str, self.scope))})"


def resolve_input_names(mapping: Any, inputs: Sequence[Any], strict: bool = True) -> Any:
    """A copy of a (raw) kernel or policy mapping with input names in ``active_dims`` replaced by
    column numbers.

    Args:
        mapping: any nested dict/list structure, e.g. the task file's ``policy`` mapping.
        inputs: the task's input variables in order (names, ``{name, type, levels}`` mappings or
            ``VariableSpec`` objects); each is one column, except an ``se3`` variable, which is
            6 consecutive columns (axis-angle, translation); a name stands for all its columns.

    A ``compound_symmetry`` mapping without ``levels`` whose single column is a categorical
    input with levels gets ``levels`` from it. An unknown name raises ``ValueError`` naming the
    known ones (with ``strict=False`` it is left in place, for validation to report where it
    stands). Integers are left as they are.
    """
    variables = _variables(inputs)
    index: dict[str, list[int]] = {}
    by_column: dict[int, dict[str, Any]] = {}
    start = 0
    for v in variables:
        width = len(SE3_SUFFIXES) if v.get("type") == "se3" else 1
        index[v["name"]] = list(range(start, start + width))
        for c in index[v["name"]]:
            by_column[c] = v
        start += width

    def absolute(x: Any, scope: list[int] | None) -> list[Any]:
        """Absolute task columns of one ``active_dims`` entry (a name or a column of ``scope``)."""
        if isinstance(x, str):
            if x not in index:
                if not strict:
                    return [x]
                raise ValueError(f"active_dims: {x!r} is not a task input; inputs are {', '.join(index) or 'none'}")
            return index[x]
        if scope is not None and isinstance(x, int) and not isinstance(x, bool) and 0 <= x < len(scope):
            return [scope[x]]
        return [x]

    def relative(col: Any, scope: list[int] | None, name: Any) -> Any:
        """``col`` (absolute) as an index into the enclosing kernel's columns ``scope``."""
        if scope is None or not isinstance(col, int):
            return col
        if col not in scope:
            seen = [c for c in index if set(index[c]) <= set(scope)]
            if not strict:
                return OutOfScopeName(name, seen or scope)
            raise ValueError(f"active_dims: {name!r} {OutOfScopeName(name, seen or scope).problem}")
        return scope.index(col)

    def walk(obj: Any, scope: list[int] | None) -> Any:
        # ``scope``: the absolute task columns a kernel at this level sees (None: all of them).
        # A child's active_dims index its parent's selected columns, so names are resolved to
        # absolute columns and then made relative to the enclosing kernel's.
        if isinstance(obj, list):
            return [walk(x, scope) for x in obj]
        if not isinstance(obj, Mapping):
            return obj
        dims = obj.get("active_dims")
        inner = scope
        out = dict(obj)
        if isinstance(dims, list):
            resolved: list[Any] = []
            absolute_cols: list[Any] = []
            for x in dims:
                cols = absolute(x, scope if not isinstance(x, str) else None)
                absolute_cols += cols
                resolved += [relative(c, scope, x) if isinstance(x, str) else
                             (x if scope is not None else c) for c in cols]
            out["active_dims"] = resolved
            if all(isinstance(c, int) for c in absolute_cols):
                inner = list(absolute_cols)
            if (out.get("type") == "compound_symmetry" and out.get("levels") is None
                    and len(absolute_cols) == 1 and absolute_cols[0] in by_column):
                levels = by_column[absolute_cols[0]].get("levels")
                if levels:
                    out["levels"] = [level_text(v) for v in levels]
        return {k: (v if k == "active_dims" else walk(v, inner)) for k, v in out.items()}

    return walk(mapping, None)
