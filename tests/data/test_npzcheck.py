"""lfdkit.data.npzcheck: the array headers of an untrusted .npz are checked against the member's
size and a limit before numpy allocates anything (issue 12, case 6)."""

from __future__ import annotations

import io
import resource
import zipfile
from pathlib import Path

import numpy as np
import numpy.lib.format as npy_format
import pytest

from lfdkit.data import npzcheck
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import read_many, read_npz, write_npz
from lfdkit.data.npzcheck import check_npz, load_npz
from lfdkit.errors import DataError


def npy_bytes(shape: tuple[int, ...], descr: str = "<f8", data: bytes = b"\0" * 16,
              version: tuple[int, int] = (1, 0)) -> bytes:
    """A .npy member whose header declares ``shape`` but which holds only ``data``."""
    buf = io.BytesIO()
    header = {"descr": descr, "fortran_order": False, "shape": shape}
    if version == (1, 0):
        npy_format.write_array_header_1_0(buf, header)
    else:
        npy_format.write_array_header_2_0(buf, header)
    buf.write(data)
    return buf.getvalue()


def forged_npz(path: Path, members: dict[str, bytes], compression: int = zipfile.ZIP_STORED) -> Path:
    with zipfile.ZipFile(path, "w", compression=compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def good_npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


@pytest.fixture
def low_memory():
    """Address space capped at 2 GiB above what the process maps now, while the test runs: an
    8 TiB allocation cannot hide (numpy may otherwise get it lazily from the kernel)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    status = Path("/proc/self/status").read_text()
    mapped = next(int(line.split()[1]) * 1024 for line in status.splitlines() if line.startswith("VmSize:"))
    cap = mapped + (2 << 30)
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def test_a_tiny_file_claiming_8_tib_is_refused_before_allocating(tmp_path, low_memory):
    path = forged_npz(tmp_path / "bomb.npz", {"t.npy": npy_bytes((2**40,))})
    assert path.stat().st_size < 400
    with pytest.raises(DataError) as err:
        read_npz(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: array 't': declares shape (1099511627776,) of float64 (8.0 TiB)")
    assert "limit" in msg and "\n" not in msg


def test_the_check_passes_numpy_savez_files(tmp_path):
    path = tmp_path / "ok.npz"
    np.savez(path, a=np.arange(5.0), b=np.zeros((3, 2), dtype=np.int32), s=np.array("x"))
    assert check_npz(path) == {"a": (5,), "b": (3, 2), "s": ()}
    np.savez_compressed(tmp_path / "c.npz", a=np.zeros(10_000))
    assert load_npz(tmp_path / "c.npz")["a"].shape == (10_000,)


def test_a_header_larger_than_its_data_is_refused_under_the_limit(tmp_path):
    # 8 MB declared (under the limit), 16 bytes held: a forged or truncated header
    path = forged_npz(tmp_path / "f.npz", {"t.npy": npy_bytes((10**6,), version=(2, 0))})
    with pytest.raises(DataError, match=r"f\.npz: array 't': declares shape \(1000000,\) of float64 "
                                         r"\(7\.6 MiB\) but the file holds 16 bytes of data for it"):
        check_npz(path)


def test_the_limit_is_on_each_array_and_on_all_together(tmp_path, monkeypatch):
    path = tmp_path / "two.npz"
    np.savez(path, a=np.zeros(100), b=np.zeros(100))  # 800 bytes each
    check_npz(path, max_bytes=1600)
    with pytest.raises(DataError, match=r"two\.npz: its arrays declare 1\.6 KiB together \(up to 'b'\)"):
        check_npz(path, max_bytes=1500)
    with pytest.raises(DataError, match=r"two\.npz: array 'a': its entry in the archive declares"):
        check_npz(path, max_bytes=700)
    monkeypatch.setattr(npzcheck, "MAX_NPZ_BYTES", 700)  # the default is read at call time
    with pytest.raises(DataError, match="more than the limit of 700 bytes"):
        check_npz(path)


@pytest.mark.parametrize("members, match", [
    ({"t.npy": b"not a numpy array"}, r"array 't': not a \.npy array"),
    ({"notes.txt": b"hello"}, r"array 'notes.txt': not a \.npy array"),
    ({"t.npy": npy_bytes((3,), descr="|O", data=b"\0" * 24)}, r"array 't': has dtype object"),
    ({"t.npy": b"\x93NUMPY\x01\x00\x10\x00{'descr': 'xyz'}  \n"}, r"array 't': malformed \.npy header"),
    ({"t.npy": b"\x93NUMPY\x03\x00" + b"\0" * 20}, r"array 't': \.npy format version 3\.0 is not read"),
    ({"t.npy": b"\x93NUMPY\x01\x00\xff\xff"}, r"array 't': malformed \.npy header"),
])
def test_malformed_members(tmp_path, members, match):
    path = forged_npz(tmp_path / "m.npz", members)
    with pytest.raises(DataError, match=match):
        read_npz(path)


def test_a_compressed_member_declaring_too_much_is_refused(tmp_path, monkeypatch):
    # a deflated stream of zeros: small on disk, large once expanded
    path = forged_npz(tmp_path / "z.npz", {"t.npy": good_npy(np.zeros(200_000))},
                      compression=zipfile.ZIP_DEFLATED)
    assert path.stat().st_size < 10_000
    monkeypatch.setattr(npzcheck, "MAX_NPZ_BYTES", 100_000)
    with pytest.raises(DataError, match=r"z\.npz: array 't': its entry in the archive declares 1\.5 MiB"):
        read_npz(path)


def test_too_many_members(tmp_path, monkeypatch):
    path = tmp_path / "many.npz"
    np.savez(path, **{f"c{i}": np.zeros(2) for i in range(5)}, t=np.arange(2.0))
    monkeypatch.setattr(npzcheck, "MAX_NPZ_MEMBERS", 4)
    with pytest.raises(DataError, match=r"many\.npz: holds 6 arrays, more than the limit of 4"):
        check_npz(path)


def test_a_forged_demonstration_among_good_ones_is_named(tmp_path, low_memory):
    t = np.linspace(0.0, 1.0, 5)
    write_npz(Demonstration("a", t, {"y": t}), tmp_path / "a.npz")
    forged_npz(tmp_path / "b.npz", {"t.npy": good_npy(t), "y.npy": npy_bytes((2**40,))})
    with pytest.raises(DataError, match=r"b\.npz: array 'y': declares shape \(1099511627776,\)"):
        read_many(["*.npz"], base_dir=tmp_path)


def test_a_fifo_or_a_device_is_not_read(tmp_path):
    """A FIFO named .npz would block zipfile.is_zipfile forever; a device never ends."""
    import os

    fifo = tmp_path / "f.npz"
    os.mkfifo(fifo)
    with pytest.raises(DataError, match=r"f\.npz: not a regular file"):
        read_npz(fifo)
    (tmp_path / "z.npz").symlink_to("/dev/zero")
    with pytest.raises(DataError, match=r"z\.npz: not a regular file"):
        read_npz(tmp_path / "z.npz")
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(DataError, match=r"d\.npz: not a regular file"):
        read_npz(tmp_path / "d.npz")
