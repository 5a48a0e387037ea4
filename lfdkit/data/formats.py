"""Reading and writing recorded demonstrations in the lfdkit file format.

One file holds one demonstration; the format is documented in ``docs/data-format.md``.

* ``.npz`` (``numpy.savez``, read with ``allow_pickle=False``): an array ``t`` (``(T,)`` s), one
  ``(T,)`` array per channel, and the metadata entries ``__attrs__`` / ``__units__`` (0-d
  string arrays holding JSON objects) and ``__name__`` (0-d string). Keys starting with ``__``
  are never channels. Every array header is checked against the file and a size limit before
  numpy allocates anything (:func:`lfdkit.data.npzcheck.check_npz`).
* ``.csv``: optional ``# key: value`` metadata lines at the top (``name`` and ``units`` are
  reserved keys, every other key is an attr; values are parsed as JSON scalars when possible,
  otherwise kept as strings), then a header row of column names including ``t``, then one row
  of numbers per sample, comma-separated. A sidecar ``<file>.json`` beside ``<file>.csv``
  (``{"name": ..., "attrs": {...}, "units": {...}}``) may hold the metadata instead.

Every problem raises :class:`lfdkit.errors.DataError` whose message starts with the file, and
for CSV the line and column (``FILE:LINE:COL: message``, 1-based).
"""

from __future__ import annotations

import json
import math
import os
import re
import zipfile
import zlib
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lfdkit.data.demonstration import AttrValue, Demonstration
from lfdkit.data.globs import glob_files
from lfdkit.data.npzcheck import check_npz
from lfdkit.errors import DataError
from lfdkit.safeio import decode_utf8, json_depth, read_bytes, read_json

#: The file formats; ``auto`` chooses by suffix.
Format = Literal["auto", "npz", "csv"]

#: Largest demonstration CSV file read, and largest JSON sidecar (bytes).
MAX_CSV_BYTES = 256 * 1024 * 1024
MAX_SIDECAR_BYTES = 1024 * 1024
#: Longest integer a '# key: value' metadata value may be (float64 holds about 309 digits).
MAX_META_DIGITS = 400
_LONG_INT = re.compile(r"[-+]?[0-9]{%d,}" % (MAX_META_DIGITS + 1))
#: Text of a file that may be quoted in an error: a short plain name (column names, metadata
#: keys). Anything else is not echoed, since a path or glob may point at any file.
_PLAIN = re.compile(r"[\w .()\[\]+-]{1,64}")

#: Version of the format, written into every file.
FORMAT_VERSION = 1
_META_VERSION = "lfdkit-format"
_NPZ_ATTRS, _NPZ_UNITS, _NPZ_NAME, _NPZ_VERSION = "__attrs__", "__units__", "__name__", "__format__"


def _format_of(path: Path, fmt: Format) -> Literal["npz", "csv"]:
    if fmt != "auto":
        return fmt
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return "npz"
    if suffix == ".csv":
        return "csv"
    raise DataError(f"{path}: cannot tell the format from the suffix {suffix!r} "
                    f"(use .npz or .csv, or give format: npz | csv)")


def _wrap(path: Path, exc: DataError) -> DataError:
    return DataError(f"{path}: {exc}")


def _check_attrs_json(path: Path, where: str, obj: Any) -> dict[str, AttrValue]:
    if not isinstance(obj, dict):
        raise DataError(f"{path}: {where} must be a JSON object, got {type(obj).__name__}")
    for k, v in obj.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise DataError(f"{path}: {where}: attr {k!r} must be a number or a string, got {v!r}")
    return dict(obj)


# ---------------------------------------------------------------------- npz
def write_npz(demo: Demonstration, path: str | os.PathLike[str]) -> Path:
    """Write ``demo`` to ``path`` (``.npz``, uncompressed); returns the path written."""
    path = Path(path)
    arrays: dict[str, np.ndarray] = {"t": demo.t}
    for key, values in demo.channels.items():
        if key.startswith("__"):
            raise DataError(f"{path}: channel {key!r}: names starting with '__' are reserved")
        arrays[key] = values
    arrays[_NPZ_ATTRS] = np.array(json.dumps(demo.attrs))
    arrays[_NPZ_UNITS] = np.array(json.dumps(demo.units))
    arrays[_NPZ_NAME] = np.array(demo.name)
    arrays[_NPZ_VERSION] = np.array(FORMAT_VERSION)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)  # type: ignore[arg-type]
    return path


def _npz_json(path: Path, data: Any, key: str) -> Any:
    if key not in data:
        return {}
    raw = data[key]
    if raw.shape != () or raw.dtype.kind != "U":
        raise DataError(f"{path}: entry {key!r} must be a 0-d string holding JSON")
    try:
        return json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: entry {key!r}: invalid JSON: {exc}") from None


def _npz_version(path: Path, raw: np.ndarray) -> int:
    if raw.shape != () or raw.dtype.kind not in "iu":
        raise DataError(f"{path}: entry {_NPZ_VERSION!r} must be a 0-d integer (the format "
                        f"version), got {_describe(raw)}")
    return int(raw)


def _npz_name(path: Path, data: Any) -> str:
    raw = data[_NPZ_NAME]
    if raw.shape != () or raw.dtype.kind != "U":
        raise DataError(f"{path}: entry {_NPZ_NAME!r} must be a 0-d string (the demonstration "
                        f"name), got {_describe(raw)}")
    return str(raw)


def _describe(raw: np.ndarray) -> str:
    return f"an array of shape {raw.shape}" if raw.shape != () else f"dtype {raw.dtype}"


def read_npz(path: str | os.PathLike[str]) -> Demonstration:
    """Read one demonstration from an lfdkit ``.npz`` file (no pickle)."""
    path = Path(path)
    try:
        if path.exists() and not path.is_file():  # a FIFO would block, a device never end
            raise DataError(f"{path}: not a regular file (an lfdkit .npz file is written by numpy.savez)")
        if not zipfile.is_zipfile(path):
            # np.load would try other formats and report e.g. "pickled (object) data"
            if not path.exists():
                raise FileNotFoundError(path)
            raise DataError(f"{path}: not a readable lfdkit .npz file (not a zip archive as "
                            f"written by numpy.savez)")
        check_npz(path)  # every array header against the file and the limit, before np.load allocates
        with np.load(path, allow_pickle=False) as data:
            keys = list(data.keys())
            if "t" not in keys:
                raise DataError(f"{path}: no array 't' (sample times); found {keys}")
            attrs = _check_attrs_json(path, _NPZ_ATTRS, _npz_json(path, data, _NPZ_ATTRS))
            units = _npz_json(path, data, _NPZ_UNITS)
            if not isinstance(units, dict) or not all(isinstance(v, str) for v in units.values()):
                raise DataError(f"{path}: {_NPZ_UNITS} must be a JSON object of strings")
            name = _npz_name(path, data) if _NPZ_NAME in keys else path.stem
            if _NPZ_VERSION in keys:
                version = _npz_version(path, data[_NPZ_VERSION])
                if version > FORMAT_VERSION:
                    raise DataError(f"{path}: format version {version} is newer "
                                    f"than this lfdkit reads ({FORMAT_VERSION})")
            t = data["t"]
            channels = {k: data[k] for k in keys if k != "t" and not k.startswith("__")}
    except DataError:
        raise
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, zlib.error, NotImplementedError) as exc:
        # ValueError also covers object arrays refused by allow_pickle=False
        raise DataError(f"{path}: not a readable lfdkit .npz file: {exc}") from None
    for key, values in [("t", t), *channels.items()]:
        if values.dtype.kind not in "fiu":
            raise DataError(f"{path}: array {key!r} has dtype {values.dtype}, expected numbers")
    try:
        return Demonstration(name, t, channels, attrs=attrs, units=units)
    except DataError as exc:
        raise _wrap(path, exc) from None


# ---------------------------------------------------------------------- csv
def _plain(text: str) -> bool:
    return _PLAIN.fullmatch(text) is not None


def _quoted(text: str, fallback: str) -> str:
    """``repr(text)`` if ``text`` is a short plain name, else ``fallback`` (never echo content)."""
    return repr(text) if _plain(text) else fallback


def _scalar(text: str, where: str = "") -> AttrValue:
    """A metadata value: a JSON number or string if it parses as one, else the raw text.

    Arrays and objects stay text (they are not parsed, however deep); an integer of more than
    :data:`MAX_META_DIGITS` digits is a :class:`DataError` at ``where``."""
    text = text.strip()
    if text[:1] in ("[", "{"):
        return text
    if _LONG_INT.fullmatch(text):
        raise DataError(f"{where}: metadata value is an integer of more than {MAX_META_DIGITS} digits")
    try:
        value = json.loads(text)
    except ValueError:
        return text
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return text
    return value


def _fmt(v: float) -> str:
    return repr(float(v))  # shortest round-tripping representation


def write_csv(demo: Demonstration, path: str | os.PathLike[str], sidecar: bool = False) -> Path:
    """Write ``demo`` to ``path`` (``.csv``); metadata as ``#`` lines, or a ``.json`` sidecar.

    Numbers are written with ``repr`` so that reading gives back identical float64 values.
    """
    path = Path(path)
    names = ["t", *demo.channels]
    for key in names:
        if "," in key or key != key.strip() or key.startswith("#"):
            raise DataError(f"{path}: channel name {key!r} cannot be written to CSV")
    lines: list[str] = []
    meta = {"name": demo.name, "attrs": demo.attrs, "units": demo.units}
    if sidecar:
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    else:
        lines.append(f"# {_META_VERSION}: {FORMAT_VERSION}")
        lines.append(f"# name: {json.dumps(demo.name)}")
        for key, value in demo.attrs.items():
            if key in ("name", "units", _META_VERSION) or ":" in key or "\n" in str(value):
                raise DataError(f"{path}: attr {key!r} cannot be written as a '# key: value' "
                                f"line; use sidecar=True")
            lines.append(f"# {key}: {json.dumps(value)}")
        if demo.units:
            lines.append(f"# units: {json.dumps(demo.units)}")
    lines.append(",".join(names))
    cols = [demo.t, *demo.channels.values()]
    for row in zip(*cols):
        lines.append(",".join(_fmt(v) for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def read_csv(path: str | os.PathLike[str]) -> Demonstration:
    """Read one demonstration from an lfdkit ``.csv`` file (and its ``.json`` sidecar, if any)."""
    path = Path(path)
    what = "an lfdkit demonstration CSV file"
    try:  # a regular file of bounded size; UTF-8, a leading byte-order mark is dropped
        text = decode_utf8(read_bytes(path, MAX_CSV_BYTES, what), str(path), what)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    echo = path.suffix.lower() == ".csv"  # quote names only from a file that claims to be CSV
    meta: dict[str, AttrValue] = {}
    units: dict[str, str] | None = None
    header: list[str] | None = None
    names: list[str] | None = None  # the header, when it may be quoted in messages
    header_line = 0
    rows: list[list[float]] = []
    row_lines: list[int] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if header is not None:
                continue  # comments after the header carry no metadata
            body = line[1:].strip()
            if not body:
                continue
            key, sep, value = body.partition(":")
            key = key.strip()
            if not sep or not key:
                raise DataError(f"{path}:{lineno}:1: metadata lines (starting with '#', before the "
                                f"header) must read '# key: value'; expected {what}")
            if key in meta or (key == "units" and units is not None):
                shown = _quoted(key, "of this line") if echo else "of this line"
                raise DataError(f"{path}:{lineno}:1: metadata key {shown} given twice")
            if key == "units":
                units = _csv_units(f"{path}:{lineno}:1: '# units:'", value.strip())
            else:
                meta[key] = _scalar(value, f"{path}:{lineno}:1")
            continue
        fields = raw.split(",")
        starts = np.cumsum([0] + [len(f) + 1 for f in fields[:-1]]) + 1
        if header is None:
            header = [f.strip() for f in fields]
            header_line = lineno
            first: dict[str, int] = {}
            for j, name in enumerate(header):
                if not name:
                    raise DataError(f"{path}:{lineno}:{starts[j]}: empty column name "
                                    f"(column {j + 1})")
                if name in first:
                    shown = _quoted(name, f"{j + 1}") if echo else f"{j + 1}"
                    raise DataError(f"{path}:{lineno}:{starts[j]}: column {shown} appears twice "
                                    f"(also column {first[name] + 1}); column names must be unique")
                first[name] = j
            if "t" not in header:
                listed = (f"; columns: {header}" if echo and len(header) <= 50 and all(map(_plain, header))
                          else "")
                raise DataError(f"{path}:{lineno}:1: the header has no 't' column (sample times in s; "
                                f"the header is the first line that is not '#' metadata){listed}; "
                                f"expected {what}")
            names = header if echo and all(map(_plain, header)) else None
            continue
        if len(fields) != len(header):
            shown = f" ({','.join(names)})" if names is not None and len(names) <= 50 else ""
            raise DataError(f"{path}:{lineno}:1: expected {len(header)} columns{shown}, "
                            f"got {len(fields)}")
        row = []
        for j, f in enumerate(fields):
            try:
                if "_" in f:  # float() takes Python's digit separators: 1_000 -> 1000
                    raise ValueError(f)
                v = float(f)
            except ValueError:
                cell = f.strip()
                shown = f"{cell!r}" if names is not None and len(cell) <= 32 and cell.isprintable() \
                    else "the value"
                raise DataError(f"{path}:{lineno}:{starts[j]}: column {_column(names, j)}: cannot "
                                f"read {shown} as a number") from None
            if not math.isfinite(v):
                raise DataError(f"{path}:{lineno}:{starts[j]}: column {_column(names, j)}: "
                                f"non-finite value {f.strip()!r}")
            row.append(v)
        rows.append(row)
        row_lines.append(lineno)
    if header is None:
        raise DataError(f"{path}: no header row (a line of column names including 't')")
    if len(rows) < 2:
        raise DataError(f"{path}:{header_line}:1: needs at least 2 data rows, got {len(rows)}")
    data = np.array(rows, dtype=np.float64)
    ti = header.index("t")
    t = data[:, ti]
    bad = np.flatnonzero(~(np.diff(t) > 0))
    if bad.size:
        i = int(bad[0]) + 1
        raise DataError(f"{path}:{row_lines[i]}:1: time 't' is not strictly increasing "
                        f"({float(t[i - 1])} then {float(t[i])})")
    name, attrs, units = _csv_meta(path, meta, units or {})
    channels = {h: data[:, j] for j, h in enumerate(header) if j != ti}
    try:
        return Demonstration(name, t, channels, attrs=attrs, units=units)
    except DataError as exc:
        raise _wrap(path, exc) from None


def _column(names: list[str] | None, j: int) -> str:
    return repr(names[j]) if names is not None else str(j + 1)


def _check_units(where: str, units: Any) -> dict[str, str]:
    """``units`` if it is a JSON object mapping names to strings, else a :class:`DataError`."""
    if not isinstance(units, dict):
        raise DataError(f"{where} must be a JSON object mapping names to unit strings like "
                        f'{{"x": "mm"}}, got {json.dumps(units)}')
    for k, v in units.items():
        if not isinstance(v, str):
            raise DataError(f"{where}: the unit of {k!r} must be a string, got {json.dumps(v)}")
    return dict(units)


def _csv_units(where: str, text: str) -> dict[str, str]:
    if json_depth(text, 1)[1] >= 0:  # units are one flat object: never parse deeper JSON
        raise DataError(f'{where} must be a JSON object mapping names to unit strings like '
                        f'{{"x": "mm"}}; this one nests arrays or objects')
    if _LONG_INT.search(text):
        raise DataError(f"{where}: an integer of more than {MAX_META_DIGITS} digits")
    try:
        units = json.loads(text)
    except ValueError as exc:
        raise DataError(f'{where} must be a JSON object like {{"x": "mm"}}: {exc}') from None
    return _check_units(where, units)


def _csv_meta(path: Path, meta: dict[str, AttrValue], units: dict[str, str]
              ) -> tuple[str, dict[str, AttrValue], dict[str, str]]:
    """Name, attrs and units from ``#`` lines (``units`` already parsed) and the optional
    sidecar ``<stem>.json``."""
    version = meta.pop(_META_VERSION, FORMAT_VERSION)
    if isinstance(version, int) and version > FORMAT_VERSION:
        raise DataError(f"{path}: format version {version} is newer than this lfdkit reads")
    name = meta.pop("name", None)
    units = dict(units)
    attrs = dict(meta)
    side = path.with_suffix(".json")
    if side.exists():
        try:  # a regular UTF-8 file of bounded size and nesting (lfdkit.safeio)
            obj = read_json(side, "a JSON sidecar (an object with name, attrs, units)",
                            max_bytes=MAX_SIDECAR_BYTES)
        except FileNotFoundError:
            raise DataError(f"{side}: the JSON sidecar disappeared while reading") from None
        if not isinstance(obj, dict) or set(obj) - {"name", "attrs", "units"}:
            raise DataError(f"{side}: a sidecar is a JSON object with keys name, attrs, units")
        for k, v in _check_attrs_json(side, "attrs", obj.get("attrs", {})).items():
            if k in attrs:
                raise DataError(f"{side}: attr {k!r} is also given in {path.name}")
            attrs[k] = v
        if "name" in obj:
            if name is not None:
                raise DataError(f"{side}: name is also given in {path.name}")
            name = obj["name"]
        for k, v in _check_units(f"{side}: units", obj.get("units", {})).items():
            if k in units and units[k] != v:
                raise DataError(f"{side}: the unit of {k!r} is also given in {path.name} "
                                f"({units[k]!r})")
            units[k] = v
    return (str(name) if name is not None else path.stem), attrs, units


# ---------------------------------------------------------------------- dispatch
def read(path: str | os.PathLike[str], format: Format = "auto") -> Demonstration:  # noqa: A002
    """Read one demonstration; ``format="auto"`` chooses by suffix (``.npz`` / ``.csv``)."""
    path = Path(path)
    return read_npz(path) if _format_of(path, format) == "npz" else read_csv(path)


def write(demo: Demonstration, path: str | os.PathLike[str], format: Format = "auto") -> Path:  # noqa: A002
    """Write one demonstration; ``format="auto"`` chooses by suffix (``.npz`` / ``.csv``)."""
    path = Path(path)
    return write_npz(demo, path) if _format_of(path, format) == "npz" else write_csv(demo, path)


def safe_filename(name: str) -> str:
    """``name`` with every character other than letters, digits, ``.``, ``-``, ``_`` as ``_``."""
    out = "".join(c if c.isalnum() or c in "._-" else "_" for c in name).strip(".")
    return out or "demo"


def write_many(demos: Iterable[Demonstration], folder: str | os.PathLike[str],
               format: Literal["npz", "csv"] = "npz", overwrite: bool = False) -> list[Path]:  # noqa: A002
    """Write each demonstration to ``folder/<safe name>.<format>`` (the folder is created).

    The demonstration name is stored inside the file, so reading gives back the same names.
    Refuses to replace an existing file unless ``overwrite``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    used: set[str] = set()
    for d in demos:
        stem = safe_filename(d.name)
        if stem in used:
            raise DataError(f"write_many: names {d.name!r} and another map to the file {stem!r}")
        used.add(stem)
        path = folder / f"{stem}.{format}"
        if path.exists() and not overwrite:
            raise DataError(f"{path}: exists; not overwritten (pass overwrite=True)")
        paths.append(write(d, path, format))
    return paths


def expand(patterns: Sequence[str], base_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Files matching glob ``patterns`` (relative ones taken from ``base_dir``), sorted per pattern.

    Each pattern must match at least one file; a file matched twice is listed once. ``.json``
    sidecars are skipped. Relative patterns stay inside ``base_dir`` and every pattern looks at
    a bounded number of entries (:mod:`lfdkit.data.globs`).
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    out: list[Path] = []
    seen: set[Path] = set()
    for pattern in patterns:
        matches = [m for m in glob_files(pattern, base) if m.suffix.lower() != ".json"]
        if not matches:
            raise DataError(f"no demonstration files match {pattern!r} (looked in {base})")
        for m in matches:
            if m.resolve() not in seen:
                seen.add(m.resolve())
                out.append(m)
    return out


def read_many(patterns: Iterable[str], base_dir: str | os.PathLike[str] | None = None,
              format: Format = "auto") -> list[Demonstration]:  # noqa: A002
    """Read every file matching ``patterns`` (see :func:`expand`); names must be unique."""
    paths = expand(list(patterns), base_dir)
    demos = [read(p, format) for p in paths]
    seen: dict[str, Path] = {}
    for path, d in zip(paths, demos):
        if d.name in seen:
            raise DataError(f"{path}: demonstration name {d.name!r} is also the name in "
                            f"{seen[d.name]}; names must be unique (set 'name' in the metadata)")
        seen[d.name] = path
    return demos


__all__ = ["FORMAT_VERSION", "Format", "expand", "read", "read_csv", "read_many", "read_npz",
           "safe_filename", "write", "write_csv", "write_many", "write_npz"]
