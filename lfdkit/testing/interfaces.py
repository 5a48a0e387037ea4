"""Interface (demonstration source) contract checks (:class:`lfdkit.contracts.Interface`),
reusable by any plugin package::

    from lfdkit.testing import check_interface

    def test_my_source(tmp_path):
        write_two_recordings(tmp_path)                      # the plugin's own example files
        check_interface({"type": "my_source", "file": "rec.bin"}, base_dir=tmp_path)

:func:`check_interface` (each failure an ``AssertionError`` saying which):

1. ``load(rng=..., base_dir=...)`` returns a non-empty list of valid ``Demonstration`` objects
   with unique names;
2. loading again with an equal generator gives the same demonstrations (names, times, channels);
3. no file under ``base_dir`` is created, changed or removed;
4. with the spec's file field pointing at a file that does not exist, ``load`` raises a
   :class:`~lfdkit.errors.DataError` (not a ``FileNotFoundError``, ``KeyError``, ...). The file
   field is ``file_field`` when given, else the spec class's ``file_fields``
   (:class:`lfdkit.plugin.InterfaceSpec`), else a field named ``path``, ``paths``, ``file`` or
   ``files``; a source without one (a simulator, a bundled dataset) skips this check.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.testing._common import as_spec, spec_label

#: field names taken as "the file" when the spec class declares no ``file_fields``
_FILE_NAMES = ("paths", "path", "files", "file")


def _tree(base: Path | None) -> dict[str, tuple[int, int]]:
    if base is None or not base.is_dir():
        return {}
    out = {}
    for root, _dirs, files in os.walk(base):
        for f in files:
            p = Path(root) / f
            st = p.stat()
            out[str(p.relative_to(base))] = (st.st_size, st.st_mtime_ns)
    return out


def file_fields(spec: Any, file_field: str | None = None) -> list[str]:
    """The fields of ``spec`` that name files (see the module docstring)."""
    if file_field is not None:
        assert file_field in type(spec).model_fields, f"{spec_label(spec)} has no field {file_field!r}"
        return [file_field]
    declared = tuple(getattr(type(spec), "file_fields", ()) or ())
    if declared:
        return list(declared)
    return [name for name in _FILE_NAMES if name in type(spec).model_fields]


def check_interface(spec: Any, base_dir: str | Path | None = None, file_field: str | None = None,
                    seed: int = 0, missing: str = "no-such-recording.npz") -> list[Any]:
    """Run the interface contract on the source ``spec`` builds (a spec object, class or
    mapping); relative paths are taken from ``base_dir``. Returns the loaded demonstrations."""
    from lfdkit.contracts import Interface
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.errors import DataError

    spec = as_spec("interface", spec)
    where = spec_label(spec)
    base = None if base_dir is None else Path(base_dir)
    source = spec.build()
    assert isinstance(source, Interface), f"{where}: build() returned a {type(source).__name__} without load()"
    before = _tree(base)
    demos = source.load(rng=np.random.default_rng(seed), base_dir=base)
    demos = list(demos)
    assert demos, f"{where}: load() returned no demonstrations"
    for d in demos:
        assert isinstance(d, Demonstration), f"{where}: load() returned a {type(d).__name__}, not a Demonstration"
        d.validate()
    names = [d.name for d in demos]
    assert len(set(names)) == len(names), f"{where}: load() returned duplicate names {names}"
    again = list(source.load(rng=np.random.default_rng(seed), base_dir=base))
    same = [d.name for d in again] == names and all(
        np.array_equal(a.t, b.t) and a.channels.keys() == b.channels.keys()
        and all(np.array_equal(v, b.channels[k]) for k, v in a.channels.items()) for a, b in zip(demos, again))
    assert same, f"{where}: loading twice with equal generators gave different demonstrations"
    assert _tree(base) == before, f"{where}: load() created, changed or removed files under {base}"
    for name in file_fields(spec, file_field):
        current = getattr(spec, name)
        value: Any = [missing] if isinstance(current, (list, tuple)) else missing
        broken = type(spec).model_validate({**spec.to_mapping(), name: value}).build()
        try:
            broken.load(rng=np.random.default_rng(seed), base_dir=base)
        except DataError:
            pass
        except Exception as exc:  # noqa: BLE001  (anything else breaks the contract)
            raise AssertionError(f"{where}: load() with {name}: {value!r} (a missing file) raised "
                                 f"{type(exc).__name__}: {exc}; expected a DataError naming the file") from exc
        else:
            raise AssertionError(f"{where}: load() with {name}: {value!r} (a missing file) raised nothing; "
                                 "expected a DataError naming the file")
    return demos
