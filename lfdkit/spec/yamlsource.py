"""YAML loading that keeps line and column of every node (``yaml.safe_load`` semantics).

The document is composed into a node tree once; the plain data is constructed
from that tree with the safe constructor, and the tree is kept so that a
validation error's location (a tuple of keys and indices) can be mapped back
to ``FILE:LINE:COL``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from lfdkit.errors import SpecError


class _Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``1e-3`` as a number (YAML 1.2), not as a string."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


@dataclass
class YamlSource:
    """A parsed YAML document and its node tree."""

    path: str
    data: Any
    root: yaml.Node | None

    def position(self, loc: tuple[Any, ...], key: bool = False) -> tuple[int, int, str]:
        """Line, column (1-based) and dotted path of ``loc``.

        ``loc`` may contain discriminator tags inserted by pydantic between a
        field and its content (``("kernel", "se", "lengthscale")``); they are
        recognised because the mapping at that point has that ``type`` and
        not that key, and are dropped from the path. With ``key=True`` the
        position of the last key itself is returned (for unknown keys).
        """
        node, data = self.root, self.data
        best = node
        parts: list[str] = []
        lost = False  # the location left the YAML tree (e.g. a missing field)
        for i, elem in enumerate(loc):
            last = i == len(loc) - 1
            if lost:
                parts.append(f"[{elem}]" if isinstance(elem, int) else str(elem))
                continue
            if isinstance(data, dict) and elem not in data and data.get("type") == elem:
                continue  # a union tag, not a key
            if isinstance(data, dict) and elem in data:
                knode, vnode = _mapping_item(node, elem)
                parts.append(str(elem))
                node = knode if (key and last) else vnode
                data = data[elem]
            elif isinstance(data, list) and isinstance(elem, int) and 0 <= elem < len(data):
                parts.append(f"[{elem}]")
                node = node.value[elem] if isinstance(node, yaml.SequenceNode) else None
                data = data[elem]
            else:
                parts.append(f"[{elem}]" if isinstance(elem, int) else str(elem))
                lost = True
                continue
            if node is None:
                lost = True
            else:
                best = node
        mark = best.start_mark if best is not None else None
        line, col = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
        return line, col, _dotted(parts)


def _dotted(parts: list[str]) -> str:
    out = ""
    for p in parts:
        out += p if p.startswith("[") or not out else f".{p}"
    return out or "(top level)"


def _mapping_item(node: yaml.Node | None, key: Any) -> tuple[yaml.Node | None, yaml.Node | None]:
    if not isinstance(node, yaml.MappingNode):
        return None, None
    for knode, vnode in node.value:
        if isinstance(knode, yaml.ScalarNode) and knode.value == str(key):
            return knode, vnode
    return None, None


def _check_duplicate_keys(path: str, node: yaml.Node) -> list[str]:
    problems: list[str] = []
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, yaml.Node] = {}
        for knode, vnode in node.value:
            if isinstance(knode, yaml.ScalarNode):
                if knode.value in seen:
                    first = seen[knode.value].start_mark.line + 1
                    m = knode.start_mark
                    problems.append(
                        f"{path}:{m.line + 1}:{m.column + 1}: {knode.value}: duplicate key "
                        f"(first given on line {first})"
                    )
                seen[knode.value] = knode
            problems += _check_duplicate_keys(path, vnode)
    elif isinstance(node, yaml.SequenceNode):
        for child in node.value:
            problems += _check_duplicate_keys(path, child)
    return problems


def load_yaml(path: str | Path) -> YamlSource:
    """Parse ``path`` safely; a syntax error or duplicate key is a :class:`SpecError`."""
    p = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError([f"{p}: no such task file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError([f"{p}: cannot read the task file: {exc}"]) from None
    return parse_yaml(text, p)


def parse_yaml(text: str, path: str = "<string>") -> YamlSource:
    """Parse YAML ``text``; ``path`` is only used in messages."""
    try:
        loader = _Loader(text)  # the reader checks every character here (NUL, control characters)
    except yaml.reader.ReaderError as exc:
        raise SpecError([_reader_problem(text, path, exc)]) from None
    try:
        root = loader.get_single_node()
        problems = _check_duplicate_keys(path, root) if root is not None else []
        if problems:
            raise SpecError(problems)
        data = loader.construct_document(root) if root is not None else None
    except yaml.reader.ReaderError as exc:
        raise SpecError([_reader_problem(text, path, exc)]) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        msg = " ".join(s for s in (exc.context, exc.problem) if s)
        raise SpecError([f"{path}:{line}:{col}: (yaml): {msg}"]) from None
    except yaml.YAMLError as exc:
        raise SpecError([f"{path}:1:1: (yaml): {exc}"]) from None
    finally:
        loader.dispose()
    return YamlSource(path, data, root)


def _reader_problem(text: str, path: str, exc: yaml.reader.ReaderError) -> str:
    """``FILE:LINE:COL: (yaml): ...`` for a character YAML does not allow (NUL, control characters)."""
    pos = exc.position if isinstance(exc.position, int) and 0 <= exc.position <= len(text) else 0
    line = text.count("\n", 0, pos) + 1
    col = pos - (text.rfind("\n", 0, pos) + 1) + 1
    char = exc.character
    code = f"#x{ord(char) if isinstance(char, str) else char:04x}"
    return (f"{path}:{line}:{col}: (yaml): unacceptable character {code}: a task file is text; NUL and "
            "control characters other than tab and line breaks are not allowed")
