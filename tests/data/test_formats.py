"""Tests of lfdkit.data.formats: round trips and malformed files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lfdkit.data import Demonstration
from lfdkit.data.formats import expand, read, read_csv, read_many, read_npz, write, write_csv
from lfdkit.errors import DataError


@pytest.fixture
def demo() -> Demonstration:
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.01, 0.02, 50))
    return Demonstration("rec 1", t, {"x": rng.normal(size=50), "dx": rng.normal(size=50) * 1e-7},
                         attrs={"shape": "GShape", "size": 3, "radius": 0.8, "code": "3"},
                         units={"t": "s", "x": "mm"})


def same(a: Demonstration, b: Demonstration) -> None:
    assert a.name == b.name and a.attrs == b.attrs and a.units == b.units
    assert {k: type(v) for k, v in a.attrs.items()} == {k: type(v) for k, v in b.attrs.items()}
    np.testing.assert_array_equal(a.t, b.t)
    assert list(a.channels) == list(b.channels)
    for k in a.channels:
        np.testing.assert_array_equal(a.channels[k], b.channels[k])  # bit-exact


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_round_trip_exact(tmp_path, demo, suffix):
    path = write(demo, tmp_path / f"d{suffix}")
    same(demo, read(path))


def test_csv_sidecar_round_trip(tmp_path, demo):
    path = write_csv(demo, tmp_path / "d.csv", sidecar=True)
    assert (tmp_path / "d.json").exists()
    assert not path.read_text().startswith("#")
    same(demo, read_csv(path))


def test_npz_has_no_pickle(tmp_path, demo):
    path = write(demo, tmp_path / "d.npz")
    with np.load(path, allow_pickle=False) as z:
        assert json.loads(str(z["__attrs__"]))["shape"] == "GShape"


def test_csv_hand_written(tmp_path):
    p = tmp_path / "door_a.csv"
    p.write_text("# radius: 0.8\n# teacher: anna\n\nt, x ,z\n0,1,2\n0.5,1.5,2.5\n# end\n1,2,3\n")
    d = read(p)
    assert d.name == "door_a" and d.attrs == {"radius": 0.8, "teacher": "anna"}
    np.testing.assert_array_equal(d["z"], [2, 2.5, 3])


def w(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, match", [
    ("t,x\n0,1\n1,abc\n", r"bad\.csv:3:3: column 'x': cannot read 'abc'"),
    ("t,x\n0,1\n1,nan\n", r"bad\.csv:3:3: column 'x': non-finite value 'nan'"),
    ("t,x\n0,1\n1,inf\n", r"bad\.csv:3:3: column 'x': non-finite"),
    ("t,x\n0,1\n1\n", r"bad\.csv:3:1: expected 2 columns"),
    ("t,x\n0,1\n0,2\n", r"bad\.csv:3:1: time 't' is not strictly increasing"),
    ("x,y\n0,1\n1,2\n", r"bad\.csv:1:1: the header has no 't' column"),
    ("t,x,x\n0,1,1\n1,2,2\n", r"bad\.csv:1:5: column 'x' appears twice"),
    ("t,,x\n0,1,1\n1,2,2\n", r"bad\.csv:1:3: empty column name"),
    ("# just a comment without colon\nt,x\n0,1\n1,2\n", r"bad\.csv:1:1: metadata lines"),
    ("# a: 1\n# a: 2\nt,x\n0,1\n1,2\n", r"bad\.csv:2:1: metadata key 'a' given twice"),
    ("t,x\n0,1\n", r"bad\.csv:1:1: needs at least 2 data rows"),
    ("# only: meta\n", r"bad\.csv: no header row"),
    ("# units: mm\nt,x\n0,1\n1,2\n", r"bad\.csv:1:1: '# units:' must be a JSON object"),
    ("t\n0\n1\n", r"bad\.csv: demonstration 'bad': has no channels"),
])
def test_malformed_csv(tmp_path, text, match):
    with pytest.raises(DataError, match=match):
        read(w(tmp_path, text))


def test_bad_sidecar(tmp_path):
    p = w(tmp_path, "# a: 1\nt,x\n0,1\n1,2\n")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DataError, match=r"bad\.json:1:2: invalid JSON"):
        read(p)
    (tmp_path / "bad.json").write_text('{"attrs": {"a": 2}}')
    with pytest.raises(DataError, match=r"attr 'a' is also given"):
        read(p)


def test_malformed_npz(tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(DataError, match=r"x\.npz: not a readable"):
        read(p)
    np.savez(p, x=np.arange(3.0))
    with pytest.raises(DataError, match=r"x\.npz: no array 't'"):
        read(p)
    np.savez(p, t=np.arange(3.0), x=np.array([0, np.nan, 1]))
    with pytest.raises(DataError, match=r"x\.npz: demonstration 'x': channel 'x'.*sample 1"):
        read(p)
    np.savez(p, t=np.arange(3.0), x=np.array([1, {}, 2], dtype=object))
    with pytest.raises(DataError, match=r"x\.npz: array 'x': has dtype object \(Python objects"):
        read(p)
    np.savez(p, t=np.arange(3.0), x=np.arange(3.0), __attrs__=np.array("{oops"))
    with pytest.raises(DataError, match=r"x\.npz: entry '__attrs__': invalid JSON"):
        read_npz(p)
    np.savez(p, t=np.arange(3.0), x=np.array(["a", "b", "c"]))
    with pytest.raises(DataError, match=r"array 'x' has dtype"):
        read_npz(p)
    with pytest.raises(DataError, match="no such file"):
        read(tmp_path / "missing.npz")
    with pytest.raises(DataError, match="suffix"):
        read(tmp_path / "data.txt")


def test_expand_and_read_many(tmp_path, demo):
    sub = tmp_path / "demos"
    sub.mkdir()
    for i in range(3):
        write(demo.replace(name=f"d{i}"), sub / f"d{i}.npz")
    write_csv(demo.replace(name="c"), sub / "c.csv", sidecar=True)
    paths = expand(["demos/*.npz", "demos/*"], base_dir=tmp_path)
    assert [p.name for p in paths] == ["d0.npz", "d1.npz", "d2.npz", "c.csv"]
    assert [d.name for d in read_many(["demos/*"], base_dir=tmp_path)] == ["c", "d0", "d1", "d2"]
    with pytest.raises(DataError, match="no demonstration files match 'nothing/\\*'"):
        expand(["nothing/*"], base_dir=tmp_path)
    write(demo.replace(name="d0"), sub / "e.npz")
    with pytest.raises(DataError, match="e.npz: demonstration name 'd0'"):
        read_many(["demos/*.npz"], base_dir=tmp_path)


def test_write_many_round_trip_and_no_overwrite(tmp_path, demo):
    from lfdkit.data.formats import write_many

    demos = [demo.replace(name="GShape/0"), demo.replace(name="GShape-1")]
    paths = write_many(demos, tmp_path / "out", "csv")
    assert [p.name for p in paths] == ["GShape_0.csv", "GShape-1.csv"]
    assert [d.name for d in read_many(["out/*.csv"], base_dir=tmp_path)] == ["GShape-1", "GShape/0"]
    with pytest.raises(DataError, match="exists; not overwritten"):
        write_many(demos, tmp_path / "out", "csv")
    write_many(demos, tmp_path / "out", "csv", overwrite=True)


def test_messages_print_plain_numbers(tmp_path):
    import numpy as np
    import pytest

    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import read
    from lfdkit.errors import DataError

    with pytest.raises(DataError, match=r"channel 'x': non-finite value nan at sample 1$"):
        Demonstration(name="d", t=np.array([0.0, 1.0, 2.0]), channels={"x": np.array([0.0, np.nan, 1.0])}).validate()
    path = tmp_path / "d.csv"
    path.write_text("t,x\n0.0,1\n0.08,2\n0.08,3\n")
    with pytest.raises(DataError, match=r"d.csv:4:1: time 't' is not strictly increasing \(0.08 then 0.08\)"):
        read(path)


def _npz(tmp_path, **extra):
    p = tmp_path / "x.npz"
    np.savez(p, t=np.arange(3.0), x=np.arange(3.0), **extra)
    return p


@pytest.mark.parametrize("extra, match", [
    ({"__format__": np.array([1, 2])}, r"x\.npz: entry '__format__' must be a 0-d integer.*shape \(2,\)"),
    ({"__format__": np.array("abc")}, r"x\.npz: entry '__format__' must be a 0-d integer"),
    ({"__name__": np.array(["a", "b"])}, r"x\.npz: entry '__name__' must be a 0-d string"),
    ({"__name__": np.array(3)}, r"x\.npz: entry '__name__' must be a 0-d string"),
])
def test_malformed_npz_metadata_entries(tmp_path, extra, match):
    with pytest.raises(DataError, match=match):
        read_npz(_npz(tmp_path, **extra))


def test_garbage_npz_is_not_a_zip_archive(tmp_path):
    p = tmp_path / "g.npz"
    p.write_bytes(b"garbage garbage garbage")  # np.load would call it "pickled (object) data"
    with pytest.raises(DataError, match=r"g\.npz: not a readable lfdkit \.npz file \(not a zip archive") as err:
        read(p)
    assert "pickle" not in str(err.value)


def test_huge_channel_values_are_refused_with_file_channel_and_sample(tmp_path):
    p = tmp_path / "h.npz"
    np.savez(p, t=np.arange(4.0), x=np.array([0.0, 1.0, -3e300, 2.0]))
    with pytest.raises(DataError, match=r"h\.npz: demonstration 'h': channel 'x': value -3e\+300 at sample 2 "
                                        r"is too large"):
        read(p)
    np.savez(p, t=np.arange(4.0), x=np.array([0.0, 1.0, 1e140, 2.0]))
    assert read(p)["x"][2] == 1e140


@pytest.mark.parametrize("sidecar, match", [
    ({"units": [1, 2]}, r"bad\.json: units must be a JSON object .*got \[1, 2\]"),
    ({"units": "mm"}, r"bad\.json: units must be a JSON object .*got \"mm\""),
    ({"units": {"x": 3}}, r"bad\.json: units: the unit of 'x' must be a string"),
    ({"units": {"x": "m"}}, r"bad\.json: the unit of 'x' is also given in bad\.csv"),
])
def test_bad_sidecar_units(tmp_path, sidecar, match):
    p = w(tmp_path, '# units: {"x": "mm"}\nt,x\n0,1\n1,2\n')
    (tmp_path / "bad.json").write_text(json.dumps(sidecar))
    with pytest.raises(DataError, match=match):
        read(p)


@pytest.mark.parametrize("units", ["[1]", '"mm"', '{"x": 1}'])
def test_bad_units_line_with_or_without_sidecar(tmp_path, units):
    p = w(tmp_path, f"# a: 1\n# units: {units}\nt,x\n0,1\n1,2\n")
    with pytest.raises(DataError, match=r"bad\.csv:2:1: '# units:'"):
        read(p)
    (tmp_path / "bad.json").write_text('{"name": "q"}')
    with pytest.raises(DataError, match=r"bad\.csv:2:1: '# units:'"):
        read(p)


def test_units_from_line_and_sidecar_merge(tmp_path):
    p = w(tmp_path, '# units: {"x": "mm"}\nt,x\n0,1\n1,2\n')
    (tmp_path / "bad.json").write_text('{"units": {"t": "s", "x": "mm"}}')
    assert read(p).units == {"x": "mm", "t": "s"}


@pytest.mark.parametrize("meta", ["", "# lfdkit-format: 1\n# units: {\"x\": \"mm\"}\n"])
def test_csv_with_a_byte_order_mark(tmp_path, meta):
    p = tmp_path / "bom.csv"
    p.write_bytes(("\ufeff" + meta + "t,x\n0,1\n1,2\n").encode("utf-8"))
    d = read(p)
    np.testing.assert_array_equal(d.t, [0, 1])
    assert d.units == ({"x": "mm"} if meta else {})


@pytest.mark.parametrize("field, col", [("1_000", 3), ("1_0.5", 3), ("_1", 3)])
def test_csv_digit_separators_are_not_numbers(tmp_path, field, col):
    with pytest.raises(DataError, match=rf"bad\.csv:3:{col}: column 'x': cannot read '{field}' as a number"):
        read(w(tmp_path, f"t,x\n0,1\n1,{field}\n"))


# ---------------------------------------------------------------- untrusted files (issue 12)
def test_oversized_csv_metadata_value_names_the_file(tmp_path):
    p = w(tmp_path, "# a: 1\n# n: " + "1" * 5000 + "\nt,x\n0,1\n1,2\n")
    with pytest.raises(DataError, match=r"bad\.csv:2:1: metadata value is an integer of more than 400 digits$"):
        read_csv(p)
    deep = w(tmp_path, "# n: " + "[" * 5000 + "]" * 5000 + "\nt,x\n0,1\n1,2\n", "deep.csv")
    assert read_csv(deep).attrs["n"] == "[" * 5000 + "]" * 5000  # not a scalar: kept as text


def test_deep_or_huge_units_line_names_the_file(tmp_path):
    p = w(tmp_path, '# units: {"x": ' + "[" * 5000 + "]" * 5000 + "}\nt,x\n0,1\n1,2\n")
    with pytest.raises(DataError, match=r"bad\.csv:1:1: '# units:' must be a JSON object .*nests arrays"):
        read_csv(p)
    p = w(tmp_path, '# units: {"x": ' + "1" * 5000 + "}\nt,x\n0,1\n1,2\n")
    with pytest.raises(DataError, match=r"bad\.csv:1:1: '# units:': an integer of more than 400 digits"):
        read_csv(p)


def test_sidecar_not_utf8_or_deep_names_the_sidecar(tmp_path):
    p = w(tmp_path, "t,x\n0,1\n1,2\n")
    (tmp_path / "bad.json").write_bytes(b'{"name": "caf\xe9"}')
    with pytest.raises(DataError, match=r"bad\.json:1:14: byte 0xe9 is not UTF-8; a JSON sidecar"):
        read_csv(p)
    (tmp_path / "bad.json").write_text('{"attrs": ' + "[" * 5000 + "]" * 5000 + "}")
    with pytest.raises(DataError, match=r"bad\.json:1:\d+: nested deeper than 64 levels; expected a JSON sidecar"):
        read_csv(p)
    (tmp_path / "bad.json").unlink()
    (tmp_path / "bad.json").mkdir()
    with pytest.raises(DataError, match=r"bad\.json: is a folder; expected a JSON sidecar"):
        read_csv(p)


def test_csv_that_is_a_fifo_is_refused(tmp_path):
    import os
    import threading

    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs here")
    os.mkfifo(tmp_path / "pipe.csv")
    box = {}

    def target():
        try:
            read_csv(tmp_path / "pipe.csv")
        except DataError as exc:
            box["error"] = str(exc)

    thread = threading.Thread(target=target, daemon=True)  # the old code waited for a writer for ever
    thread.start()
    thread.join(10)
    assert not thread.is_alive(), "read_csv waits on a FIFO"
    assert box["error"] == f"{tmp_path / 'pipe.csv'}: is a FIFO (named pipe); expected an lfdkit demonstration CSV file (a regular file)"


@pytest.mark.parametrize("text", [
    "root:$6$SECRETHASH$xyz:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n",
    "#!/bin/sh SECRETHASH\necho hi\n",
    "# SECRETHASH: 1\n# SECRETHASH: 2\nt,x\n",
    "SECRETHASH\n",
    "t,x\n0,SECRETHASH\n",
    "t,x,x\n0,1,1\n",
    "t,SECRETHASH\n0,1,2\n",
])
def test_errors_do_not_echo_files_that_are_not_csv(tmp_path, text):
    p = w(tmp_path, text, name="shadow")  # e.g. a glob into /etc with format: csv
    with pytest.raises(DataError) as info:
        read(p, format="csv")
    msg = str(info.value)
    assert msg.startswith(f"{p}:") and "SECRETHASH" not in msg and "19000" not in msg, msg


def test_csv_named_files_still_quote_plain_names(tmp_path):
    with pytest.raises(DataError, match=r"the header has no 't' column .*; columns: \['time', 'x'\]"):
        read_csv(w(tmp_path, "time,x\n0,1\n1,2\n"))
    with pytest.raises(DataError, match=r"bad\.csv:1:1: the header has no 't' column \(sample times in s; the "
                                        r"header is the first line that is not '#' metadata\); expected an lfdkit"):
        read_csv(w(tmp_path, "root:$6$x:1:2,b\n0,1\n"))


def test_many_header_columns_are_checked_in_linear_time(tmp_path):
    import time

    names = ",".join(f"c{i}" for i in range(100_000))
    p = w(tmp_path, f"t,{names},c5\n")
    start = time.perf_counter()
    with pytest.raises(DataError, match=r"bad\.csv:1:\d+: column 'c5' appears twice \(also column 7\)"):
        read_csv(p)
    assert time.perf_counter() - start < 5  # header.index per column was quadratic (minutes)
