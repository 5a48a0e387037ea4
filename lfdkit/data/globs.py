"""Bounded glob expansion of the ``paths`` of a ``files`` interface.

A relative pattern is taken from the task file's folder and may not leave it (no ``..``
component); an absolute pattern (or one starting with ``~``) may point anywhere. Every
pattern, and so a recursive absolute one such as ``/**/x*.csv``, may look at no more than
:data:`MAX_GLOB_ENTRIES` directory entries; past that it is refused with one line instead of
walking the whole file system.

The matching follows :func:`glob.glob` with ``recursive=True``: ``*``, ``?`` and ``[...]``
match within one path component (case-sensitively), ``**`` matches zero or more folders,
names starting with ``.`` are matched only by a component that starts with ``.``, and
symlinked folders are followed.
"""

from __future__ import annotations

import fnmatch
import os
from pathlib import Path, PurePath

from lfdkit.errors import DataError

#: Most directory entries (files and folders) one pattern may look at.
MAX_GLOB_ENTRIES = 100_000

_MAGIC = frozenset("*?[")


def _has_magic(part: str) -> bool:
    return any(c in _MAGIC for c in part)


def pattern_problem(pattern: str) -> str | None:
    """Why ``pattern`` is not an allowed ``paths`` pattern (``None`` if it is): a relative
    pattern must stay inside the task file's folder. Knowable from the task file alone, so
    ``lfdkit validate`` reports it."""
    p = os.path.expanduser(pattern)
    if not os.path.isabs(p) and ".." in PurePath(p).parts:
        return ("a relative pattern stays inside the task file's folder, so '..' is not allowed; "
                "write an absolute path (or ~/...) for files elsewhere")
    return None


class _Walk:
    """Counts the directory entries looked at, and stops past the limit."""

    def __init__(self, pattern: str, limit: int) -> None:
        self.pattern, self.limit, self.seen = pattern, limit, 0

    def entries(self, folder: Path) -> list[os.DirEntry[str]]:
        try:
            with os.scandir(folder) as it:
                out = []
                for entry in it:
                    self.seen += 1
                    if self.seen > self.limit:
                        raise DataError(
                            f"paths pattern {self.pattern!r} looks at more than {self.limit} files and "
                            f"folders (stopped in {folder}); name the folder to search instead of a "
                            "wide or recursive pattern")
                    out.append(entry)
                return out
        except OSError:
            return []  # like glob: unreadable or vanished folders match nothing

    def below(self, folder: Path, files: bool = False) -> list[Path]:
        """``folder`` and every folder under it (``**``), hidden ones excluded; with ``files``
        also every non-hidden file (a trailing ``**``)."""
        out, stack = [], [folder]
        while stack:
            d = stack.pop()
            out.append(d)
            subs = []
            for e in self.entries(d):
                if e.name.startswith("."):
                    continue
                if _is_dir(e):
                    subs.append(Path(e.path))
                elif files:
                    out.append(Path(e.path))
            stack.extend(sorted(subs, reverse=True))
        return out


def _is_dir(entry: os.DirEntry[str]) -> bool:
    try:
        return entry.is_dir()  # follows symlinks, as glob does
    except OSError:
        return False


def glob_files(pattern: str, base: Path, limit: int | None = None) -> list[Path]:
    """The regular files matching ``pattern`` (relative ones from ``base``), sorted.

    A relative pattern with a ``..`` component, or one that looks at more than ``limit``
    (default :data:`MAX_GLOB_ENTRIES`) directory entries, is a :class:`DataError` naming the
    pattern.
    """
    problem = pattern_problem(pattern)
    if problem is not None:
        raise DataError(f"paths pattern {pattern!r}: {problem}")
    p = PurePath(os.path.expanduser(pattern))
    if p.is_absolute():
        start, parts = Path(p.anchor), list(p.parts[1:])
    else:
        start, parts = base, list(p.parts)
    walk = _Walk(pattern, MAX_GLOB_ENTRIES if limit is None else limit)
    current = [start]
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        found: list[Path] = []
        if part == "**":
            for d in current:
                found += walk.below(d, files=last)
        elif _has_magic(part):
            hidden = part.startswith(".")
            for d in current:
                for e in walk.entries(d):
                    if (hidden or not e.name.startswith(".")) and fnmatch.fnmatchcase(e.name, part):
                        if last or _is_dir(e):
                            found.append(Path(e.path))
        else:
            for d in current:
                q = d / part
                if (last and os.path.lexists(q)) or q.is_dir():
                    found.append(q)
        current = list(dict.fromkeys(found))
        if not current:
            return []
    odd = [m for m in current if not m.is_file() and not m.is_dir()]
    if odd:  # a FIFO, device, socket or broken link: never silently left out (nor read)
        what = "a broken link" if odd[0].is_symlink() and not odd[0].exists() else "not a regular file"
        raise DataError(f"paths pattern {pattern!r}: {odd[0]} is {what} (a demonstration file must be a "
                        "regular file); move it away or narrow the pattern")
    return sorted(m for m in current if m.is_file())


__all__ = ["MAX_GLOB_ENTRIES", "glob_files", "pattern_problem"]
