"""A stream replayed on loopback with injected faults (lfdkit_xsens.stream, faults)."""

from __future__ import annotations

import threading
from collections import Counter

import numpy as np
import pytest

from lfdkit_xsens.faults import FAULTS, inject, random_plan
from lfdkit_xsens.motion import spiral
from lfdkit_xsens.recording import samples_to_motion, to_demonstration
from lfdkit_xsens.segments import position_channels, quaternion_channels
from lfdkit_xsens.stream import Recorder, motion_datagrams, replay


@pytest.fixture(scope="module")
def motion():
    return spiral(duration=2.5, rate=60.0)


def _record_while(send, unit="auto"):
    with Recorder(port=0, unit=unit) as rec:
        box = {}
        th = threading.Thread(target=lambda: box.setdefault("r", rec.run(30.0, idle_stop_s=1.5)))
        th.start()
        send(rec.port)
        th.join()
    return box["r"]


def _expected(plan: dict[int, str], per_sample: int) -> dict[str, int]:
    """Drop counts the receiver must report for a plan (rules of lfdkit_xsens.receiver)."""
    e = Counter()
    for kind in plan.values():
        loses_first = kind in ("drop", "late", "truncate", "corrupt")
        if loses_first:
            if per_sample > 1:
                e["incomplete_samples"] += 1
                e["incomplete"] += per_sample - 1
            else:
                e["lost_samples"] += 1
        e["reordered"] += kind == "late"
        e["duplicate"] += kind == "duplicate"
        e["truncated"] += kind == "truncate"
        e["malformed"] += kind in ("corrupt", "garbage")
    return {k: e[k] for k in ("malformed", "truncated", "duplicate", "reordered", "incomplete",
                              "lost_samples", "incomplete_samples")}


@pytest.mark.parametrize("per", [23, 8])
def test_faulty_loopback_stream_counts_drops_by_cause_and_keeps_samples_bit_exact(motion, per):
    kinds = [k for k in FAULTS if per < 23 or k != "swap"]
    plan = {4 + 5 * j: kinds[j % len(kinds)] for j in range(2 * len(kinds))}
    assert max(plan) < motion.t.size - 3
    result = _record_while(lambda port: replay(motion, port, speed=4.0, unit="cm", items_per_datagram=per,
                                               plan=plan, seed=1))
    assert result.unit == "cm"
    assert result.drops.as_dict() == _expected(plan, -(-23 // per))
    lost = {i for i, k in plan.items() if k in ("drop", "late", "truncate", "corrupt")}
    assert [s.counter for s in result.samples] == [i for i in range(motion.t.size) if i not in lost]
    # kept samples are the transmitted float32 bits, also after the trip through metres / float64
    pos32 = (motion.positions * 100.0).astype(np.float32)
    quat32 = motion.quaternions.astype(np.float32)
    for s in result.samples:
        assert np.array_equal(s.positions.view(np.uint32), pos32[s.counter].view(np.uint32))
        assert np.array_equal(s.quaternions.view(np.uint32), quat32[s.counter].view(np.uint32))
    demo = to_demonstration(result.motion(), "rec")
    kept = [s.counter for s in result.samples]
    for i in (0, 10, 22):
        back = np.stack([demo.channels[c] for c in position_channels(i)], axis=1)
        assert np.array_equal((back * 100.0).astype(np.float32).view(np.uint32),
                              pos32[kept, i].view(np.uint32))
        q = np.stack([demo.channels[c] for c in quaternion_channels(i)], axis=1)
        assert np.array_equal(q.astype(np.float32).view(np.uint32), quat32[kept, i].view(np.uint32))
    # time codes are round(1000 t) ms
    assert np.allclose(demo.t, motion.t[kept] - motion.t[kept[0]], atol=5e-4)


@pytest.mark.parametrize("sent,option,expect", [("m", "auto", "m"), ("cm", "auto", "cm"), ("m", "m", "m")])
def test_unit_option_and_auto_detection(motion, sent, option, expect):
    result = _record_while(lambda port: replay(motion, port, speed=20.0, unit=sent), unit=option)
    assert result.unit == expect
    assert len(result.samples) == motion.t.size
    rec = result.motion()
    assert np.allclose(rec.positions, motion.positions, atol=1e-6)


def test_wrong_unit_option_is_the_users_choice(motion):
    result = _record_while(lambda port: replay(motion, port, speed=20.0, unit="cm"), unit="m")
    assert np.allclose(result.motion().positions, motion.positions * 100, rtol=1e-6)


def test_random_plan_is_spaced_and_uses_known_faults():
    plan = random_plan(1000, {"drop": 0.05, "garbage": 0.05}, np.random.default_rng(0), spacing=4)
    keys = sorted(plan)
    assert plan and set(plan.values()) <= {"drop", "garbage"}
    assert min(np.diff(keys)) >= 4 and keys[0] >= 1 and keys[-1] < 997
    with pytest.raises(ValueError, match="unknown fault"):
        random_plan(10, {"explode": 0.1}, np.random.default_rng(0))


def test_inject_late_sends_after_two_samples(motion):
    per = motion_datagrams(motion, "cm", 23)[:5]
    out = inject(per, {1: "late"}, np.random.default_rng(0))
    assert out == [per[0][0], per[2][0], per[3][0], per[1][0], per[4][0]]


def test_samples_to_motion_converts_cm_to_m():
    pos = np.full((2, 23, 3), 150.0, dtype=np.float32)
    q = np.tile(np.array([1, 0, 0, 0], dtype=np.float32), (2, 23, 1))
    m = samples_to_motion([100, 110], pos, q, "cm")
    assert np.allclose(m.positions, 1.5) and np.allclose(m.t, [0.0, 0.01])
