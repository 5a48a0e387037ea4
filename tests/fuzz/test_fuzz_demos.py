"""Fuzzing demonstration files through the CLI (issue 12): whatever the CSV and ``.npz`` files a
task reads hold, ``lfdkit run`` succeeds, or exits with status 2 and one line naming the file;
no traceback, no hang, no huge allocation, nothing written outside ``--out`` and nothing of the
user's deleted (the properties are in :mod:`clifuzz`).

Inputs: the three short demonstrations of the tiny task, one of them mutated: CSV headers,
cells, rows and ``# key: value`` metadata lines, JSON sidecars, broken bytes and encodings, the
wrong kind of file under the name; ``.npz`` arrays replaced, dropped, of the wrong dtype or
shape, forged headers declaring huge shapes, pickled objects, metadata entries, broken bytes.

Bounded: a few dozen derandomised examples per test; ``LFDKIT_FUZZ_EXAMPLES=N`` for a longer
randomised search.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import numpy.lib.format as npy_format
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clifuzz import (OUT_MODES, TINY_TASK, Call, check_output, demo_csv, fuzz_settings, make_world, outside,
                     run_and_check, sandbox_names, snapshot)

pytestmark = pytest.mark.slow  # hypothesis fuzzing: deselect with -m 'not slow'

NPZ_TASK = TINY_TASK.replace("demos/*.csv", "demos/*.npz")


@pytest.fixture(scope="module")
def template_out(tmp_path_factory: Any) -> Path:
    """An --out folder made by a successful lfdkit run of the tiny task (copied per example)."""
    from lfdkit.cli import main

    root = tmp_path_factory.mktemp("fuzz-demos-template") / "world"
    box = make_world(root)
    box.task.write_text(TINY_TASK)
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null), contextlib.redirect_stderr(null):
        assert main(["run", str(box.task), "--out", str(box.out), "--quiet"]) == 0
    return box.out


@contextlib.contextmanager
def world(template: Path | None, out_mode: str):
    with tempfile.TemporaryDirectory() as tmp:
        box = make_world(Path(tmp) / "world", template, out_mode)
        with contextlib.chdir(box.world):
            yield box


# ------------------------------------------------------------------ CSV

CELLS = st.one_of(
    st.sampled_from(["nan", "NaN", "inf", "-inf", "1e999", "-1e999", "1e-320", "5e-324", "1e308", "1e150",
                     "1e151", "-0", "0x10", "1_0", " 1 ", "\u22121", "１", "abc", "", " ", "1,2", "1;2", '"1"',
                     "9" * 400, "9" * 5000, "0." + "0" * 400 + "1", "\x00", "é", "1e", ".", "+", "1" * 20,
                     "0", "0.1", "-0.1", "1e-300", "1e300"]),
    st.floats().map(repr), st.integers(-10**30, 10**30).map(str), st.text(max_size=6),
)
HEADER_NAMES = st.one_of(
    st.sampled_from(["t", "x", "y", "phase", "", " ", "t ", "T", "x,y", "é", "\x00", "__attrs__", "size",
                     "n" * 300, "n" * 100000, "😀", "\x1b[31m", "#x", "x x", "-", "1", "nan"]),
    st.text(max_size=8),
)
META_LINES = st.one_of(
    st.sampled_from([
        '# name: "d0"', "# name: d1", '# name: ""', "# name: 3", "# name: [1]", "# name: null", '# name: "a/b"',
        '# name: "../x"', "# size: 1", "# size: 99999999999999999999", "# size: " + "9" * 401,
        "# size: " + "9" * 5000, "# size: 1e999", "# size: NaN", "# size: Infinity", "# size: true",
        "# size: [1, 2]", "# size: {}", '# size: "x"', "# x: 1", "# t: 1", "# phase: 1", "# lfdkit-format: 1",
        "# lfdkit-format: 2", "# lfdkit-format: -1", "# lfdkit-format: x", '# units: {"t": "s"}',
        "# units: {", '# units: {"t": 1}', "# units: []", '# units: {"t": {"a": "b"}}',
        "# units: " + "[" * 5000, "# units: " + '{"a":' * 100 + "1" + "}" * 100, "#", "#:", "# : x",
        "# nokey", "#size:1", "# size: 1", "# é: ü", "# \x00: \x00", "# " + "k" * 100000 + ": 1",
        "# big: " + "v" * 100000,
    ]),
    st.builds(lambda k, v: f"# {k}: {v}", st.text(max_size=6), st.text(max_size=10)),
)
SIDECARS = st.one_of(
    st.sampled_from([
        "{}", '{"name": "s"}', '{"name": 3}', '{"attrs": {"size": 1}}', '{"attrs": {"size": [1]}}',
        '{"attrs": []}', '{"units": {"t": "s"}}', '{"units": {"t": 1}}', '{"other": 1}', "[]", "null", "1",
        "", "{", '{"a": 1, "a": 2}', '{"attrs": {"x": 1}}', '{"attrs": {"t": 1}}', "[" * 100 + "]" * 100,
        "[" * 100000, '{"attrs": {"big": ' + "9" * 5000 + "}}", '{"attrs": {"n": NaN}}',
        '{"attrs": {"n": Infinity}}', '{"name": "' + "n" * 2_000_000 + '"}', '{"name": "\\ud800"}',
    ]),
    st.text(max_size=20),
)


@st.composite
def csv_edits(draw: Any) -> list[tuple[str, Any]]:
    op = st.sampled_from(["cell", "cell", "header", "meta", "row_len", "dup_row", "drop_rows", "sidecar",
                          "bytes", "encoding", "crlf", "kind", "extra_column"])
    out = []
    for kind in draw(st.lists(op, min_size=1, max_size=3)):
        if kind == "cell":
            arg: Any = (draw(st.integers(0, 50)), draw(st.integers(0, 5)), draw(CELLS))
        elif kind == "header":
            arg = (draw(st.integers(0, 5)), draw(HEADER_NAMES), draw(st.booleans()))
        elif kind == "meta":
            arg = (draw(META_LINES), draw(st.integers(0, 3)))
        elif kind in ("row_len", "dup_row", "drop_rows"):
            arg = (draw(st.integers(0, 50)), draw(st.integers(0, 8)))
        elif kind == "sidecar":
            arg = draw(SIDECARS)
        elif kind == "bytes":
            arg = (draw(st.sampled_from(["truncate", "flip", "nul", "bom", "garbage"])), draw(st.floats(0, 1)),
                   draw(st.binary(max_size=16)))
        elif kind == "encoding":
            arg = draw(st.sampled_from(["latin-1", "utf-16", "utf-32", "cp1252"]))
        elif kind == "kind":
            arg = draw(st.sampled_from(["empty", "folder", "link_out", "link_dev_zero", "fifo", "dangling",
                                        "sidecar_folder", "sidecar_fifo", "sidecar_dev_zero", "huge_sparse"]))
        else:
            arg = draw(st.integers(0, 5))
        out.append((kind, arg))
    return out


def apply_csv_edits(folder: Path, which: int, edits: list[tuple[str, Any]]) -> None:
    """Edit ``folder/d{which}.csv`` (and its sidecar) in place."""
    path = folder / f"d{which}.csv"
    side = path.with_suffix(".json")
    text = demo_csv(which)
    raw: bytes | None = None
    for kind, arg in edits:
        if raw is not None:
            text = raw.decode("utf-8", errors="surrogateescape")
            raw = None
        lines = text.splitlines()
        header_at = next(i for i, ln in enumerate(lines + [""]) if not ln.startswith("#"))
        if kind == "cell" and len(lines) > header_at + 1:
            r, c, cell = arg
            i = header_at + 1 + r % (len(lines) - header_at - 1)
            cells = lines[i].split(",")
            cells[c % len(cells)] = cell
            lines[i] = ",".join(cells)
        elif kind == "header" and header_at < len(lines):
            c, name, replace = arg
            cols = lines[header_at].split(",")
            if replace:
                cols[c % len(cols)] = name
            else:
                cols.insert(c % (len(cols) + 1), name)
            lines[header_at] = ",".join(cols)
        elif kind == "extra_column" and header_at < len(lines):
            for i in range(header_at, len(lines)):
                lines[i] += ",1" if i > header_at else f",c{arg}"
        elif kind == "meta":
            line, at = arg
            lines.insert(at % (header_at + 1), line)
        elif kind == "row_len" and len(lines) > header_at + 1:
            r, n = arg
            i = header_at + 1 + r % (len(lines) - header_at - 1)
            cells = lines[i].split(",")
            lines[i] = ",".join((cells * 3)[: n % 6])
        elif kind == "dup_row" and len(lines) > header_at + 1:
            r, _ = arg
            i = header_at + 1 + r % (len(lines) - header_at - 1)
            lines.insert(i, lines[i])
        elif kind == "drop_rows":
            r, n = arg
            del lines[header_at + 1 + r % 8: header_at + 1 + r % 8 + n]
        elif kind == "sidecar":
            side.write_text(arg, encoding="utf-8", errors="surrogatepass")
        elif kind == "encoding":
            raw = ("\n".join(lines) + "\n").replace('"d', '"dé').encode(arg, errors="replace")
            continue
        elif kind == "crlf":
            raw = ("\r\n".join(lines) + "\r\n").encode("utf-8", errors="surrogateescape")
            continue
        elif kind == "bytes":
            how, where, junk = arg
            data = bytearray(("\n".join(lines) + "\n").encode("utf-8", errors="surrogateescape"))
            i = min(int(where * len(data)), len(data) - 1)
            if how == "truncate":
                raw = bytes(data[:i])
            elif how == "flip":
                data[i] ^= 0xFF
                raw = bytes(data)
            elif how == "nul":
                raw = bytes(data[:i]) + b"\x00" + bytes(data[i:])
            elif how == "bom":
                raw = b"\xef\xbb\xbf" + bytes(data)
            else:
                raw = bytes(data[:i]) + junk + bytes(data[i:])
            continue
        text = "\n".join(lines) + "\n"
    final = raw if raw is not None else text.encode("utf-8", errors="surrogateescape")
    path.write_bytes(final)
    for kind, arg in edits:
        if kind == "kind":
            _replace_kind(path, side, arg)


def _replace_kind(path: Path, side: Path, how: str) -> None:
    """Put the wrong kind of file at ``path`` (or its sidecar)."""
    outside_file = path.parents[2] / "user-notes.txt"  # the user's file, outside the task folder
    if how.startswith("sidecar_"):
        target, how = side, how.removeprefix("sidecar_")
    else:
        target = path
    if target.exists() or target.is_symlink():
        target.unlink()
    if how == "empty":
        target.write_bytes(b"")
    elif how == "folder":
        target.mkdir()
    elif how == "link_out":
        target.symlink_to(outside_file)
    elif how == "link_dev_zero" or how == "dev_zero":
        target.symlink_to("/dev/zero")
    elif how == "fifo":
        os.mkfifo(target)
    elif how == "dangling":
        target.symlink_to(path.parent / "nowhere.csv")
    elif how == "huge_sparse":  # a sparse file bigger than the CSV limit (256 MiB)
        with open(target, "wb") as f:
            f.truncate(300 * 1024 * 1024)


@fuzz_settings(35)
@given(which=st.integers(0, 2), edits=csv_edits(), out_mode=st.sampled_from(OUT_MODES))
def test_edited_csv_demonstrations(template_out, capsys, which, edits, out_mode):
    with world(template_out, out_mode) as box:
        box.task.write_text(TINY_TASK)
        apply_csv_edits(box.proj / "demos", which, edits)
        run_and_check(capsys, box, out_mode)


# ------------------------------------------------------------------ npz

FLOATS = st.one_of(st.floats(), st.sampled_from([0.0, 1e-300, 1e300, 1e151, 5e-324, -1.0]))


@st.composite
def arrays(draw: Any) -> np.ndarray:
    """A small array of a random dtype and shape."""
    shape = tuple(draw(st.lists(st.integers(0, 9), max_size=3)))
    kind = draw(st.sampled_from(["f8", "f8", "f8", "i8", "f4", "b1", "U3", "c16", "u1", "f2"]))
    n = int(np.prod(shape)) if shape else 1
    if kind == "U3":
        values: list[Any] = draw(st.lists(st.text(max_size=3), min_size=n, max_size=n))
    elif kind == "b1":
        values = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    elif kind in ("i8", "u1"):
        values = draw(st.lists(st.integers(0, 255) if kind == "u1" else st.integers(-2**62, 2**62),
                               min_size=n, max_size=n))
    else:
        values = draw(st.lists(FLOATS, min_size=n, max_size=n))
    with np.errstate(all="ignore"):
        return np.array(values, dtype=kind).reshape(shape)


def _npy(a: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=allow_pickle)
    return buf.getvalue()


def _forged_npy(shape: tuple[int, ...], descr: str, data: bytes) -> bytes:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    buf.write(data)
    return buf.getvalue()


def valid_members(i: int, n: int = 8) -> dict[str, np.ndarray]:
    t = 0.1 * np.arange(n)
    return {"t": t, "x": np.sin(t + 0.1 * i), "y": np.cos(t) * (1 + 0.05 * i),
            "__attrs__": np.array(json.dumps({"size": i + 1})), "__name__": np.array(f"d{i}"),
            "__format__": np.array(1)}


META = st.sampled_from([
    '{"size": 1}', "{}", "[]", "null", "{", '{"size": [1]}', '{"x": 1}', '{"t": 1}', "[" * 5000, '{"a": NaN}',
    '{"n": ' + "9" * 5000 + "}", '{"s": "' + "v" * 100000 + '"}',
])


@st.composite
def npz_edits(draw: Any) -> list[tuple[str, Any]]:
    op = st.sampled_from(["replace", "replace", "drop", "add", "forge", "pickle", "meta", "name", "format",
                          "scale", "bytes", "kind", "compressed", "reverse_t"])
    out = []
    for kind in draw(st.lists(op, min_size=1, max_size=3)):
        key = draw(st.sampled_from(["t", "x", "y", "__attrs__", "__name__", "__format__", "__units__"]))
        if kind in ("replace", "add"):
            arg: Any = (key, draw(arrays()))
        elif kind == "forge":
            dims = draw(st.lists(st.sampled_from([0, 1, 8, 2**20, 2**31, 2**40, 2**62, 2**63 - 1]), min_size=1, max_size=3))
            descr = draw(st.sampled_from(["<f8", "<f8", "<i8", "|u1", "<U1000000", "|V1000000", "<c16"]))
            arg = (key, tuple(dims), descr, draw(st.binary(max_size=64)))
        elif kind == "meta":
            arg = ("__attrs__" if draw(st.booleans()) else "__units__", draw(META))
        elif kind == "name":
            arg = draw(st.sampled_from(["", "d0", "d1", "../x", "a/b", "\x00", "n" * 10000, "é", "\x1b[31m"]))
        elif kind == "format":
            arg = draw(st.sampled_from([0, 1, 2, -1, 2**62]))
        elif kind == "scale":
            arg = (key, draw(st.sampled_from([0.0, -1.0, 1e-300, 1e300, 1e-16, 1e16, np.nan, np.inf])))
        elif kind == "bytes":
            arg = (draw(st.sampled_from(["truncate", "flip", "garbage"])), draw(st.floats(0, 1)), draw(st.binary(max_size=300)))
        elif kind == "kind":
            arg = draw(st.sampled_from(["empty", "folder", "fifo", "link_dev_zero", "link_out", "dangling"]))
        else:
            arg = key
        out.append((kind, arg))
    return out


def apply_npz_edits(path: Path, i: int, edits: list[tuple[str, Any]]) -> None:
    arrs = valid_members(i)
    members = {f"{k}.npy": _npy(v) for k, v in arrs.items()}
    compress = False
    for kind, arg in edits:
        if kind == "replace":
            members[f"{arg[0]}.npy"] = _npy(arg[1])
        elif kind == "add":
            members[f"extra_{arg[0]}.npy"] = _npy(arg[1])
        elif kind == "drop":
            members.pop(f"{arg}.npy", None)
        elif kind == "forge":
            key, shape, descr, data = arg
            members[f"{key}.npy"] = _forged_npy(shape, descr, data)
        elif kind == "pickle":
            members[f"{arg}.npy"] = _npy(np.array([{"a": 1}, None], dtype=object), allow_pickle=True)
        elif kind == "meta":
            members[f"{arg[0]}.npy"] = _npy(np.array(arg[1]))
        elif kind == "name":
            members["__name__.npy"] = _npy(np.array(arg))
        elif kind == "format":
            members["__format__.npy"] = _npy(np.array(arg))
        elif kind == "scale" and arg[0] in ("t", "x", "y"):
            with np.errstate(all="ignore"):
                members[f"{arg[0]}.npy"] = _npy(arrs[arg[0]] * arg[1])
        elif kind == "reverse_t":
            members["t.npy"] = _npy(arrs["t"][::-1].copy())
        elif kind == "compressed":
            compress = True
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED) as z:
        for name, data in members.items():
            z.writestr(name, data)
    for kind, arg in sorted(edits, key=lambda e: e[0] == "kind"):  # the wrong kind of file last
        if kind == "bytes":
            how, where, junk = arg
            data = bytearray(path.read_bytes())
            j = min(int(where * len(data)), len(data) - 1)
            if how == "truncate":
                path.write_bytes(bytes(data[:j]))
            elif how == "flip":
                data[j] ^= 0xFF
                path.write_bytes(bytes(data))
            else:
                path.write_bytes(bytes(data[:j]) + junk + bytes(data[j:]))
        elif kind == "kind":
            _replace_kind(path, path.with_suffix(".json"), arg)


def write_npz_demos(folder: Path) -> None:
    for p in folder.glob("*.csv"):
        p.unlink()
    for i in range(3):
        apply_npz_edits(folder / f"d{i}.npz", i, [])


def test_the_npz_task_runs(template_out, capsys):
    """The unmutated .npz demonstrations run (the baseline that makes the fuzz test able to fail)."""
    with world(template_out, "lfdkit") as box:
        box.task.write_text(NPZ_TASK)
        write_npz_demos(box.proj / "demos")
        v, r = run_and_check(capsys, box, "lfdkit")
        assert v.rc == 0 and r is not None and r.rc == 0, r.err if r else v.out


@fuzz_settings(30)
@given(which=st.integers(0, 2), edits=npz_edits(), out_mode=st.sampled_from(OUT_MODES))
def test_edited_npz_demonstrations(template_out, capsys, which, edits, out_mode):
    with world(template_out, out_mode) as box:
        box.task.write_text(NPZ_TASK)
        write_npz_demos(box.proj / "demos")
        apply_npz_edits(box.proj / "demos" / f"d{which}.npz", which, edits)
        run_and_check(capsys, box, out_mode)


def test_the_installed_command_exits_2_on_a_forged_npz(template_out):
    """The same properties through a real ``python -m lfdkit run`` process (its exit status, the
    console-script path of the interrupt and error handling): a 300-byte demonstration that
    declares an array of 2**40 floats, in a folder an earlier run made."""
    with world(template_out, "lfdkit") as box:
        box.task.write_text(NPZ_TASK)
        write_npz_demos(box.proj / "demos")
        apply_npz_edits(box.proj / "demos" / "d1.npz", 1, [("forge", ("x", (2**40,), "<f8", b"\0" * 8))])
        before = snapshot(box.world)
        argv = ["run", str(box.task), "--out", str(box.out), "--quiet"]
        proc = subprocess.run([sys.executable, "-m", "lfdkit", *argv], cwd=box.world, capture_output=True,
                              text=True, timeout=300, env={**os.environ, "LFDKIT_THREADS": "1"})
        check_output(Call(argv, proc.returncode, proc.stdout, proc.stderr), sandbox_names(box))
        assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1, proc.stderr
        assert "d1.npz" in proc.stderr, proc.stderr
        assert outside(snapshot(box.world)) == outside(before)
        assert (box.out / "notes.txt").read_bytes() == b"mine\n"
        assert not (box.out / "report.json").exists(), "the failed rerun left the earlier report.json"
