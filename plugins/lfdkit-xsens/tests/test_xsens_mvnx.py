"""MVNX writer and streaming reader (lfdkit_xsens.mvnx)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from lfdkit.plugin import DataError
from lfdkit_xsens.mvnx import iter_frames, read_mvnx, write_mvnx
from lfdkit_xsens.motion import spiral
from lfdkit_xsens.recording import Motion
from lfdkit_xsens.segments import MVNX_LABELS


def _random_motion(n: int, seed: int = 0) -> Motion:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 23, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    return Motion(t=np.arange(n) / 60.0, positions=rng.normal(0, 1, (n, 23, 3)), quaternions=q)


def test_round_trip_is_exact(tmp_path):
    m = _random_motion(50)
    write_mvnx(m, tmp_path / "a.mvnx", label="subject 'A' <1>", comment="x & y")
    got = read_mvnx(tmp_path / "a.mvnx")
    assert got.label == "subject 'A' <1>"
    assert got.frame_rate == pytest.approx(60.0)
    assert np.array_equal(got.motion.positions, m.positions)
    assert np.array_equal(got.motion.quaternions, m.quaternions)
    assert np.allclose(got.motion.t, m.t, atol=5e-4)  # MVNX times are whole ms
    # a second trip gives the same file byte for byte
    write_mvnx(got.motion, tmp_path / "b.mvnx", label=got.label, frame_rate=got.frame_rate, comment="x & y")
    assert (tmp_path / "a.mvnx").read_bytes() == (tmp_path / "b.mvnx").read_bytes()


def test_never_overwrites(tmp_path):
    m = _random_motion(3)
    p = tmp_path / "a.mvnx"
    p.write_text("mine")
    with pytest.raises(DataError, match="exists"):
        write_mvnx(m, p)
    assert p.read_text() == "mine"


def _mvnx(frames: str, segments: list[str] | None = None, preamble: str = "") -> str:
    segs = "".join(f'<segment label="{s}" id="{i + 1}"><points/></segment>'
                   for i, s in enumerate(segments or MVNX_LABELS))
    return (f'<?xml version="1.0"?>{preamble}<mvnx version="4" xmlns="http://www.xsens.com/mvn/mvnx">'
            f'<subject label="s" frameRate="60" segmentCount="23"><segments>{segs}</segments>'
            f'<sensors/><joints/><frames>{frames}</frames></subject></mvnx>')


def _frame(time: int, kind: str = "normal", value: float = 0.0, n: int = 23) -> str:
    ori = " ".join(["1 0 0 0"] * n)
    pos = " ".join([f"{value} 0 0"] * n)
    return (f'<frame time="{time}" type="{kind}"><orientation>{ori}</orientation>'
            f'<position>{pos}</position><velocity>1 2 3</velocity></frame>')


def test_reads_a_hand_written_file_skipping_calibration_frames_and_other_elements(tmp_path):
    p = tmp_path / "h.mvnx"
    p.write_text(_mvnx(_frame(0, "identity", 9) + _frame(0, "tpose", 9) + _frame(0, value=1.0)
                       + _frame(17, value=2.0)))
    got = read_mvnx(p)
    assert got.motion.t.tolist() == [0.0, 0.017]
    assert got.motion.positions[:, :, 0].tolist() == [[1.0] * 23, [2.0] * 23]


def test_segments_in_another_order_are_put_in_stream_order(tmp_path):
    order = list(reversed(MVNX_LABELS))
    ori = " ".join(["1 0 0 0"] * 23)
    pos = " ".join(f"{i} 0 0" for i in range(23))  # file order: value i for file segment i
    frame = f'<frame time="{{t}}" type="normal"><orientation>{ori}</orientation><position>{pos}</position></frame>'
    p = tmp_path / "r.mvnx"
    p.write_text(_mvnx(frame.format(t=0) + frame.format(t=10), order))
    got = read_mvnx(p)
    assert got.motion.positions[0, :, 0].tolist() == list(range(22, -1, -1))


@pytest.mark.parametrize("text,message", [
    (_mvnx(_frame(0) + _frame(10, n=22)), "holds 88 numbers, expected 92"),
    (_mvnx(_frame(0) + _frame(0)), "does not increase"),
    (_mvnx(_frame(0)), "1 normal frame"),
    (_mvnx(_frame(0) + _frame(5), MVNX_LABELS[:-1] + ("Prop1",)), "lacks the MVN segment"),
    (_mvnx(_frame(0) + _frame(5).replace("0 0 0", "0 0 x", 1)), "not a number"),
    (_mvnx(_frame(0)).replace("</mvnx>", ""), "not a safe, well-formed"),
    (_mvnx(_frame(0) + _frame(5), preamble='<!DOCTYPE m [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;">]>'),
     "not a safe, well-formed"),
])
def test_bad_files_are_one_line_data_errors(tmp_path, text, message):
    p = tmp_path / "bad.mvnx"
    p.write_text(text)
    with pytest.raises(DataError, match=message) as exc:
        read_mvnx(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_external_entities_are_refused(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("1 0 0 0")
    p = tmp_path / "xxe.mvnx"
    p.write_text(_mvnx(_frame(0) + _frame(5),
                       preamble=f'<!DOCTYPE m [<!ENTITY x SYSTEM "file://{secret}">]>').replace("<comment/>", "&x;"))
    with pytest.raises(DataError, match="not a safe"):
        read_mvnx(p)


def test_large_files_stream_in_bounded_memory(tmp_path):
    m = _random_motion(3000, seed=1)
    p = write_mvnx(m, tmp_path / "big.mvnx")
    size = p.stat().st_size
    tracemalloc.start()
    n = 0
    for ms, pos, q in iter_frames(p):
        n += 1
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert n == 3000
    assert size > 8e6  # about 10 MB of XML
    assert peak < size / 10, (peak, size)


def test_generated_spiral_round_trips(tmp_path):
    m = spiral(duration=1.0)
    got = read_mvnx(write_mvnx(m, tmp_path / "s.mvnx")).motion
    assert np.array_equal(got.positions, m.positions) and np.array_equal(got.quaternions, m.quaternions)
