"""Checking the array headers of an untrusted ``.npz`` file before anything is allocated.

``numpy.load`` allocates an array of the shape its ``.npy`` header declares before it reads the
data, so a file of a few hundred bytes whose header claims shape ``(2**40,)`` asks for 8 TiB
(a ``MemoryError``, or the machine swapping). :func:`check_npz` reads only the header of each
member of the zip archive (``numpy.lib.format.read_magic`` and ``read_array_header_1_0`` /
``read_array_header_2_0``, at most :data:`MAX_HEADER_BYTES` each) and refuses the file, with
one :class:`~lfdkit.errors.DataError` line naming the file and the key, when

* a member is not a ``.npy`` array (``numpy.savez`` writes nothing else), or has a ``.npy``
  format version other than 1.0 / 2.0 (3.0 is only needed for structured dtypes with
  non-latin-1 field names, which lfdkit never writes);
* the header is malformed, or declares an object dtype (pickle);
* the declared data (``prod(shape) * itemsize`` bytes) is larger than what the member holds
  (its uncompressed size in the zip directory, less the header): a forged or truncated header;
* the declared data of one member, or of all members together, exceeds :data:`MAX_NPZ_BYTES`
  (the same limit holds for the uncompressed sizes the zip directory declares, so a
  compressed member cannot expand past it either);
* the archive has more than :data:`MAX_NPZ_MEMBERS` members.

Both readers of untrusted ``.npz`` files call it: demonstration files
(:func:`lfdkit.data.formats.read_npz`) and saved policies' ``arrays.npz``
(:func:`lfdkit.persist.read_policy_files`). Numerics-free plumbing; no pickle is ever loaded.
"""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path

import numpy as np
import numpy.lib.format as npy_format

from lfdkit.errors import DataError

#: Largest number of bytes the arrays of one ``.npz`` may declare, each and together (2 GiB).
MAX_NPZ_BYTES = 2 * 1024**3
#: Largest number of members (arrays) one ``.npz`` may hold.
MAX_NPZ_MEMBERS = 10_000
#: Largest ``.npy`` header read (numpy's own default for ``max_header_size``).
MAX_HEADER_BYTES = 10_000


def _size(n: int) -> str:
    """``n`` bytes in words (``8.0 TiB``)."""
    value = float(n)
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if value < 1024 or unit == "PiB":
            return f"{n} bytes" if unit == "bytes" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} bytes"  # pragma: no cover - the loop always returns


def _key(member: str) -> str:
    """The key ``numpy.load`` gives a member (its name without ``.npy``)."""
    return member[:-4] if member.endswith(".npy") else member


def check_npz(path: str | os.PathLike[str], max_bytes: int | None = None) -> dict[str, tuple[int, ...]]:
    """Check every array header of the ``.npz`` at ``path`` against its member and the limits.

    Args:
        path: a zip archive as written by ``numpy.savez`` / ``savez_compressed`` (the caller has
            checked that it is a zip archive).
        max_bytes: the limit on the declared bytes, each array and all together; ``None``:
            :data:`MAX_NPZ_BYTES` (read at call time).

    Returns:
        key -> declared shape of each array.

    Raises:
        DataError: ``"{path}: array {key!r}: ..."`` for the first member that fails a check
            (see the module docstring); ``zipfile.BadZipFile`` / ``OSError`` / ``EOFError`` /
            ``zlib.error`` of a corrupt archive propagate for the caller to word.
    """
    path = Path(path)
    limit = MAX_NPZ_BYTES if max_bytes is None else int(max_bytes)
    shapes: dict[str, tuple[int, ...]] = {}
    total = 0
    with zipfile.ZipFile(path) as archive:
        members = archive.infolist()
        if len(members) > MAX_NPZ_MEMBERS:
            raise DataError(f"{path}: holds {len(members)} arrays, more than the limit of "
                            f"{MAX_NPZ_MEMBERS} (lfdkit.data.npzcheck.MAX_NPZ_MEMBERS)")
        for info in members:
            key = _key(info.filename)
            where = f"{path}: array {key!r}"
            if info.is_dir():
                raise DataError(f"{where}: is a folder entry, not a .npy array")
            if info.file_size > limit:
                raise DataError(f"{where}: its entry in the archive declares {_size(info.file_size)}, "
                                f"more than the limit of {_size(limit)} (lfdkit.data.npzcheck.MAX_NPZ_BYTES)")
            try:
                fp = archive.open(info)
            except (NotImplementedError, RuntimeError) as exc:  # unknown compression, encryption
                raise DataError(f"{where}: cannot read it: {exc}") from None
            with fp:
                try:
                    version = npy_format.read_magic(fp)
                except ValueError:
                    raise DataError(f"{where}: not a .npy array (no numpy header; numpy.savez "
                                    f"writes only .npy arrays)") from None
                try:
                    if version == (1, 0):
                        shape, _fortran, dtype = npy_format.read_array_header_1_0(fp, MAX_HEADER_BYTES)
                    elif version == (2, 0):
                        shape, _fortran, dtype = npy_format.read_array_header_2_0(fp, MAX_HEADER_BYTES)
                    else:
                        raise DataError(f"{where}: .npy format version {version[0]}.{version[1]} is not "
                                        f"read (lfdkit reads 1.0 and 2.0)")
                except (ValueError, SyntaxError, TypeError) as exc:
                    detail = str(exc).splitlines()[0][:120] if str(exc) else type(exc).__name__
                    raise DataError(f"{where}: malformed .npy header: {detail}") from None
                header_end = fp.tell()
            if dtype.hasobject:
                raise DataError(f"{where}: has dtype {dtype} (Python objects, i.e. pickle), "
                                f"which lfdkit never loads")
            if any(int(s) < 0 for s in shape):
                raise DataError(f"{where}: malformed .npy header: negative shape {tuple(shape)}")
            nbytes = math.prod(int(s) for s in shape) * int(dtype.itemsize)
            held = info.file_size - header_end
            if nbytes > limit:
                raise DataError(f"{where}: declares shape {tuple(shape)} of {dtype} ({_size(nbytes)}), "
                                f"more than the limit of {_size(limit)} (lfdkit.data.npzcheck.MAX_NPZ_BYTES)")
            if nbytes > held:
                raise DataError(f"{where}: declares shape {tuple(shape)} of {dtype} ({_size(nbytes)}) but "
                                f"the file holds {_size(max(held, 0))} of data for it (forged or truncated header)")
            total += nbytes
            if total > limit:
                raise DataError(f"{path}: its arrays declare {_size(total)} together (up to {key!r}), "
                                f"more than the limit of {_size(limit)} (lfdkit.data.npzcheck.MAX_NPZ_BYTES)")
            shapes[key] = tuple(int(s) for s in shape)
    return shapes


def load_npz(path: str | os.PathLike[str], max_bytes: int | None = None) -> dict[str, np.ndarray]:
    """:func:`check_npz`, then every array of ``path`` (``numpy.load(allow_pickle=False)``)."""
    check_npz(path, max_bytes)
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


__all__ = ["MAX_HEADER_BYTES", "MAX_NPZ_BYTES", "MAX_NPZ_MEMBERS", "check_npz", "load_npz"]
