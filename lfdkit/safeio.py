"""Bounded reading of files lfdkit did not write: regular files only, size and depth limits.

Any path in a task file, a demonstration's JSON sidecar or a policy folder may point at
something that is not a small text file: a FIFO (reading blocks for ever), ``/dev/zero``
(never ends), a huge file, or JSON nested deeper than Python's recursion limit. These
helpers refuse such files with one :class:`~lfdkit.errors.DataError` line that names the
path and what kind of file was expected, and never echo the file's content (the path may
point at a file the user did not mean to show, e.g. ``/etc/shadow``).

* :func:`read_bytes` -- the bytes of a regular file of at most ``max_bytes`` bytes.
* :func:`read_text` -- the same, decoded as UTF-8 (a BOM is dropped); a bad byte is
  reported as ``FILE:LINE:COL``.
* :func:`loads_json` / :func:`read_json` -- JSON text / a JSON file, with a nesting limit
  checked before parsing and integers of at most :data:`MAX_INT_DIGITS` digits.
"""

from __future__ import annotations

import json
import os
import re
import stat
from typing import Any

from lfdkit.errors import DataError

#: Largest JSON file read (policy.json, inputs.json, sidecars hold metadata; arrays live in npz).
MAX_JSON_BYTES = 16 * 1024 * 1024
#: Deepest nesting of JSON arrays/objects accepted (lfdkit writes at most a few levels;
#: adapted policies nest their parts in folders, not in one JSON document).
MAX_JSON_DEPTH = 64
#: Longest integer literal accepted in JSON (float64 holds no more than about 309 digits).
MAX_INT_DIGITS = 400

PathLike = str | os.PathLike[str]

_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_BRACKETS = re.compile(r"[\[\]{}]")


def _kind_of(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_bytes(path: PathLike, max_bytes: int, what: str = "a file") -> bytes:
    """The bytes of the regular file ``path`` (symlinks followed), at most ``max_bytes`` long.

    The file is opened without blocking (a FIFO does not wait for a writer) and checked on
    the open descriptor, so it cannot be swapped between the check and the read. A missing
    file raises :class:`FileNotFoundError` (callers word that one themselves); anything else
    that is wrong is a :class:`DataError` naming ``path`` and ``what`` was expected.
    """
    p = os.fspath(path)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except FileNotFoundError:
        raise
    except IsADirectoryError:
        raise DataError(f"{p}: is a folder; expected {what}") from None
    except OSError as exc:
        raise DataError(f"{p}: cannot open {what}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise DataError(f"{p}: is {_kind_of(st.st_mode)}; expected {what} (a regular file)")
        if st.st_size > max_bytes:
            raise DataError(f"{p}: {st.st_size} bytes is too large for {what} (at most {max_bytes})")
        chunks: list[bytes] = []
        size = 0
        while True:  # read to the end, but never more than the limit (the file may grow)
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > max_bytes:
                raise DataError(f"{p}: more than {max_bytes} bytes is too large for {what}")
        return b"".join(chunks)
    except OSError as exc:
        raise DataError(f"{p}: cannot read {what}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def position(data: bytes | str, offset: int) -> tuple[int, int]:
    """1-based line and column (in characters) of ``offset`` (a byte offset into ``bytes``,
    a character offset into ``str``)."""
    offset = max(0, min(offset, len(data)))
    nl: Any = b"\n" if isinstance(data, bytes) else "\n"
    start = data.rfind(nl, 0, offset) + 1
    line = data.count(nl, 0, offset) + 1
    head = data[start:offset]
    col = len(head.decode("utf-8", errors="replace")) if isinstance(head, bytes) else len(head)
    return line, col + 1


def decode_utf8(data: bytes, where: str, what: str = "a file") -> str:
    """``data`` as UTF-8 text (a leading BOM dropped); a bad byte is ``WHERE:LINE:COL``."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        bom = 3 if data.startswith(b"\xef\xbb\xbf") else 0
        line, col = position(data, exc.start + bom)
        raise DataError(f"{where}:{line}:{col}: byte 0x{data[exc.start + bom]:02x} is not UTF-8; "
                        f"{what} must be UTF-8 text") from None


def read_text(path: PathLike, max_bytes: int, what: str = "a file") -> str:
    """:func:`read_bytes` decoded with :func:`decode_utf8`."""
    return decode_utf8(read_bytes(path, max_bytes, what), os.fspath(path), what)


def json_depth(text: str, max_depth: int = MAX_JSON_DEPTH) -> tuple[int, int]:
    """Nesting depth of the JSON ``text`` (arrays and objects; brackets inside strings are not
    counted), and the character offset where it first exceeds ``max_depth`` (-1 if never).

    Linear in the length of ``text``; the parser is not run, so nothing deep is allocated.
    """
    stripped = _STRINGS.sub(lambda m: " " * len(m.group()), text)  # keep offsets
    depth = deepest = 0
    for m in _BRACKETS.finditer(stripped):
        if m.group() in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if depth > max_depth:
                    return depth, m.start()
        else:
            depth -= 1
    return deepest, -1


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _IntTooLong(text)
    return int(text)


class _IntTooLong(ValueError):
    pass


def loads_json(text: str, where: str, what: str = "a JSON document", max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse JSON ``text``; ``where`` (a path) starts every message, ``what`` names the kind of
    document. Nesting deeper than ``max_depth``, integers longer than :data:`MAX_INT_DIGITS`
    digits and invalid JSON are :class:`DataError` lines with ``LINE:COL``; the text itself is
    never quoted."""
    _, at = json_depth(text, max_depth)
    if at >= 0:
        line, col = position(text, at)
        raise DataError(f"{where}:{line}:{col}: nested deeper than {max_depth} levels; expected {what}")
    try:
        return json.loads(text, parse_int=_bounded_int)
    except _IntTooLong as exc:
        at = text.find(str(exc))
        line, col = position(text, max(at, 0))
        raise DataError(f"{where}:{line}:{col}: an integer of more than {MAX_INT_DIGITS} digits; "
                        f"expected {what}") from None
    except json.JSONDecodeError as exc:
        raise DataError(f"{where}:{exc.lineno}:{exc.colno}: invalid JSON ({exc.msg}); expected "
                        f"{what}") from None
    except (ValueError, RecursionError) as exc:  # pragma: no cover - guarded above
        raise DataError(f"{where}: invalid JSON ({type(exc).__name__}); expected {what}") from None


def read_json(path: PathLike, what: str = "a JSON file", max_bytes: int = MAX_JSON_BYTES,
              max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The JSON document in the regular file ``path`` (UTF-8, at most ``max_bytes``, nested at
    most ``max_depth`` deep). A missing file raises :class:`FileNotFoundError`; everything else
    is a :class:`DataError` naming ``path`` and ``what`` was expected."""
    where = os.fspath(path)
    return loads_json(read_text(path, max_bytes, what), where, what, max_depth)


__all__ = ["MAX_INT_DIGITS", "MAX_JSON_BYTES", "MAX_JSON_DEPTH", "decode_utf8", "json_depth",
           "loads_json", "position", "read_bytes", "read_json", "read_text"]
