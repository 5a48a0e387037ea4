"""YAML loading that keeps line and column of every node (``yaml.safe_load`` semantics).

The document is composed into a node tree once; the plain data is constructed
from that tree with the safe constructor, and the tree is kept so that a
validation error's location (a tuple of keys and indices) can be mapped back
to ``FILE:LINE:COL``.

A task file may come from anyone, so loading is bounded while the tree is composed,
before anything is expanded: the file size (:data:`MAX_BYTES`), the nesting depth
(:data:`MAX_DEPTH`) and the number of values (:data:`MAX_NODES`, counting every value an
alias stands for, so a "billion laughs" file of a few hundred bytes is refused at the
alias that crosses the limit). An alias inside the collection it names (``a: &a [*a]``)
would make recursive data and is refused. Events come from libyaml when PyYAML has it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer, ComposerError
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.resolver import Resolver

from lfdkit.errors import DataError, SpecError
from lfdkit.safeio import MAX_INT_DIGITS
from lfdkit.safeio import position as _text_position
from lfdkit.safeio import read_bytes

#: Largest task file read, in bytes.
MAX_BYTES = 2 * 1024 * 1024
#: Deepest nesting of mappings and lists (counted through aliases and ``<<`` merges).
MAX_DEPTH = 100
#: Most values (keys, values, list items; an alias counts as everything it stands for).
MAX_NODES = 200_000
#: Longest integer literal: :data:`lfdkit.safeio.MAX_INT_DIGITS`, one limit for YAML and JSON.

try:  # libyaml scans and parses in C; the composer below stays in Python to bound it
    from yaml._yaml import CParser

    _EVENTS: tuple[type, ...] = (CParser,)
except ImportError:  # pragma: no cover - PyYAML without libyaml
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    _EVENTS = (Reader, Scanner, Parser)


class _BoundedComposer(Composer):
    """PyYAML's composer, refusing too deep, too large and recursive documents as it goes.

    ``_height[id(node)]`` is the nesting height of each finished collection (0 for scalars,
    which are not stored); a collection whose anchor is known but which has no height yet is
    still being composed, so an alias to it is recursive. ``_own`` keeps each mapping's own
    (key, value) pairs, before ``<<`` merges are flattened into it by the constructor.
    """

    def __init__(self) -> None:
        Composer.__init__(self)
        self._depth = 0
        self._nodes = 0
        self._height: dict[int, int] = {}
        self._sizes: dict[int, int] = {}
        self._own: dict[int, list[tuple[yaml.Node, yaml.Node]]] = {}

    def _count(self, n: int, mark: Any, alias: str | None = None) -> None:
        self._nodes += n
        if self._nodes > MAX_NODES:
            how = f" (alias *{alias} stands for {n} values)" if alias is not None else ""
            raise ComposerError(None, None, f"more than {MAX_NODES} values{how}; a task file is "
                                "limited to that many, counting what aliases repeat", mark)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            target = self.anchors.get(event.anchor)
            if target is not None:
                if isinstance(target, yaml.CollectionNode) and id(target) not in self._height:
                    raise ComposerError(None, None, f"alias *{event.anchor} is inside the collection "
                                        "it names, which would make recursive data; a task file "
                                        "cannot hold that", event.start_mark)
                height = self._height.get(id(target), 0)
                if self._depth + height > MAX_DEPTH:
                    raise ComposerError(None, None, f"alias *{event.anchor} nests values deeper than "
                                        f"{MAX_DEPTH} levels", event.start_mark)
                self._count(self._size(target), event.start_mark, event.anchor)
            return Composer.compose_node(self, parent, index)  # undefined aliases: PyYAML's error
        self._count(1, event.start_mark)
        if isinstance(event, yaml.CollectionStartEvent):
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels of mappings "
                                    "and lists", event.start_mark)
            start = self._nodes
            node = Composer.compose_node(self, parent, index)
            self._depth -= 1
            children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                        else node.value)
            self._height[id(node)] = 1 + max((self._height.get(id(c), 0) for c in children), default=0)
            self._sizes[id(node)] = 1 + self._nodes - start
            if isinstance(node, yaml.MappingNode):
                self._own[id(node)] = list(node.value)
            return node
        return Composer.compose_node(self, parent, index)

    def _size(self, node: yaml.Node) -> int:
        return self._sizes.get(id(node), 1)


class _Loader(*_EVENTS, _BoundedComposer, SafeConstructor, Resolver):  # type: ignore[misc]
    """Safe loading (``yaml.safe_load``'s constructor and resolver) with a bounded composer;
    also reads ``1e-3`` as a number (YAML 1.2), not as a string."""

    def __init__(self, text: str) -> None:
        if len(_EVENTS) == 1:
            _EVENTS[0].__init__(self, text)
        else:  # pragma: no cover - pure-Python reader, scanner, parser
            _EVENTS[0].__init__(self, text)
            _EVENTS[1].__init__(self)
            _EVENTS[2].__init__(self)
        _BoundedComposer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        """PyYAML's integer, refused beyond :data:`MAX_INT_DIGITS` digits (at the node)."""
        if isinstance(node.value, str) and len(node.value.replace("_", "")) > MAX_INT_DIGITS + 1:
            raise ConstructorError(None, None, f"an integer of more than {MAX_INT_DIGITS} digits",
                                   node.start_mark)
        return SafeConstructor.construct_yaml_int(self, node)

    def get_single_node(self) -> Any:
        """The document's root node, composed by :class:`_BoundedComposer` (libyaml's parser
        has its own, unbounded composer under this name)."""
        return _BoundedComposer.get_single_node(self)


_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_yaml_int)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


@dataclass
class YamlSource:
    """A parsed YAML document and its node tree.

    ``own`` maps ``id(node)`` of each mapping to its own (key, value) node pairs, as written
    (the constructor flattens ``<<`` merges into the node itself); without it (a tree not made
    by :func:`parse_yaml`) the node's pairs are used.
    """

    path: str
    data: Any
    root: yaml.Node | None
    own: dict[int, list[tuple[yaml.Node, yaml.Node]]] = field(default_factory=dict, repr=False)
    _index: dict[int, dict[str, tuple[yaml.Node, yaml.Node]]] = field(default_factory=dict, repr=False)
    _merge: dict[int, yaml.Node | None] = field(default_factory=dict, repr=False)

    def _item(self, node: yaml.Node | None, key: Any) -> tuple[yaml.Node | None, yaml.Node | None, bool]:
        """Key and value node of ``key`` in the mapping ``node``, and whether the key came in
        through a ``<<`` merge (then both nodes are the ``<<`` key of ``node``). Each mapping's
        keys are indexed once, so locating many errors stays linear."""
        if not isinstance(node, yaml.MappingNode):
            return None, None, False
        index = self._index.get(id(node))
        if index is None:
            index = {}
            merge = None
            for knode, vnode in self.own.get(id(node), node.value):
                if isinstance(knode, yaml.ScalarNode):
                    if knode.tag == "tag:yaml.org,2002:merge":
                        merge = merge or knode
                    else:
                        index.setdefault(knode.value, (knode, vnode))
            self._index[id(node)] = index
            self._merge[id(node)] = merge
        hit = index.get(str(key))
        if hit is not None:
            return hit[0], hit[1], False
        merge = self._merge.get(id(node))
        return merge, merge, merge is not None

    def position(self, loc: tuple[Any, ...], key: bool = False) -> tuple[int, int, str]:
        """Line, column (1-based) and dotted path of ``loc``.

        ``loc`` may contain discriminator tags inserted by pydantic between a
        field and its content (``("kernel", "se", "lengthscale")``); they are
        recognised because the mapping at that point has that ``type`` and
        not that key, and are dropped from the path. With ``key=True`` the
        position of the last key itself is returned (for unknown keys). A
        value that came in through a ``<<`` merge is located at the ``<<``
        key of the mapping that merges it, not at the anchored mapping.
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
                knode, vnode, merged = self._item(node, elem)
                parts.append(str(elem))
                data = data[elem]
                if merged:  # stay at the merging mapping's '<<' key
                    best, lost = knode, True
                    continue
                node = knode if (key and last) else vnode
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


#: a mapping key echoed as it is in error messages: printable word characters, spaces, '.', '+', '-'
_ECHOED_KEY = re.compile(r"[\w .+\-\[\]]{1,64}")


def shown_key(key: str) -> str:
    """``key`` as error messages show it: as it is when it is a short plain name, else
    ``<key>``. A key with line breaks or control characters would split the one error line (or
    send terminal escapes), and a long or odd one is likely content of some other file."""
    return key if _ECHOED_KEY.fullmatch(key) and key.isprintable() else "<key>"


def _dotted(parts: list[str]) -> str:
    out = ""
    for p in parts:
        p = shown_key(p)
        out += p if p.startswith("[") or not out else f".{p}"
    return out or "(top level)"


def _check_duplicate_keys(path: str, root: yaml.Node) -> list[str]:
    """``FILE:LINE:COL`` lines for keys given twice in one mapping. Each node is visited once
    (an aliased collection is not walked again), without recursion."""
    problems: list[tuple[int, int, str]] = []
    seen_nodes: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if id(node) in seen_nodes:
            continue
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, yaml.Node] = {}
            for knode, vnode in node.value:
                if isinstance(knode, yaml.ScalarNode):
                    if knode.value in seen:
                        first = seen[knode.value].start_mark.line + 1
                        m = knode.start_mark
                        problems.append(
                            (m.line, m.column, f"{path}:{m.line + 1}:{m.column + 1}: {knode.value}: "
                             f"duplicate key (first given on line {first})"))
                    seen[knode.value] = knode
                stack.append(vnode)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    return [text for *_, text in sorted(problems)]  # in file order


def load_yaml(path: str | Path) -> YamlSource:
    """Parse ``path`` safely; a syntax error, duplicate key, a file that is not UTF-8 text or
    one over the limits (:data:`MAX_BYTES`, :data:`MAX_DEPTH`, :data:`MAX_NODES`) is a
    :class:`SpecError`. Only a regular file is read (a FIFO or ``/dev/zero`` is refused)."""
    p = str(path)
    try:
        raw = read_bytes(path, MAX_BYTES, "a task file (YAML)")
    except FileNotFoundError:
        raise SpecError([f"{p}: no such task file"]) from None
    except DataError as exc:
        raise SpecError([str(exc)]) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bom = 3 if raw.startswith(b"\xef\xbb\xbf") else 0
        line, col = _text_position(raw, exc.start + bom)
        raise SpecError([f"{p}:{line}:{col}: (yaml): byte 0x{raw[exc.start + bom]:02x} is not UTF-8; a task "
                         "file is UTF-8 text (save it as UTF-8)"]) from None
    return parse_yaml(text, p)


def parse_yaml(text: str, path: str = "<string>") -> YamlSource:
    """Parse YAML ``text``; ``path`` is only used in messages."""
    if len(text) > MAX_BYTES:
        raise SpecError([f"{path}:1:1: (yaml): more than {MAX_BYTES} characters; a task file is at most "
                         f"{MAX_BYTES} bytes"])
    try:
        loader = _Loader(text)  # a reader may check every character here (NUL, control characters)
    except yaml.reader.ReaderError as exc:
        raise SpecError([_reader_problem(text, path, exc)]) from None
    try:
        root = loader.get_single_node()
        problems = _check_duplicate_keys(path, root) if root is not None else []
        if problems:
            raise SpecError(problems)
        data = loader.construct_document(root) if root is not None else None
        own = loader._own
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
    return YamlSource(path, data, root, own)


def _reader_problem(text: str, path: str, exc: yaml.reader.ReaderError) -> str:
    """``FILE:LINE:COL: (yaml): ...`` for a character YAML does not allow (NUL, control characters)."""
    pos = exc.position if isinstance(exc.position, int) and 0 <= exc.position <= len(text) else 0
    line, col = _text_position(text, pos)
    char = exc.character
    code = f"#x{ord(char) if isinstance(char, str) else char:04x}"
    return (f"{path}:{line}:{col}: (yaml): unacceptable character {code}: a task file is text; NUL and "
            "control characters other than tab and line breaks are not allowed")
