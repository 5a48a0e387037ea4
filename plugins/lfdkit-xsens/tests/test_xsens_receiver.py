"""Sample reassembly and drop counting (lfdkit_xsens.receiver)."""

from __future__ import annotations

import numpy as np

from lfdkit_xsens.mxtp import encode_datagram, encode_sample
from lfdkit_xsens.receiver import Reassembler


def _samples(n: int, per: int = 8, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for c in range(n):
        pos = rng.normal(0, 80, (23, 3)).astype(np.float32)
        q = rng.normal(size=(23, 4))
        q = (q / np.linalg.norm(q, axis=1, keepdims=True)).astype(np.float32)
        out.append((pos, q, encode_sample(c, 1000 + 10 * c, pos, q, per)))
    return out


def _feed(rx: Reassembler, datagrams):
    kept = []
    for d in datagrams:
        kept.extend(rx.feed(d))
    return kept


def test_in_order_stream_keeps_everything_bit_exact():
    data = _samples(5)
    rx = Reassembler()
    kept = _feed(rx, [d for *_, dgs in data for d in dgs])
    assert [s.counter for s in kept] == [0, 1, 2, 3, 4]
    for s, (pos, q, _) in zip(kept, data):
        assert np.array_equal(s.positions.view(np.uint32), pos.view(np.uint32))
        assert np.array_equal(s.quaternions.view(np.uint32), q.view(np.uint32))
        assert s.time_code == 1000 + 10 * s.counter
    assert rx.drops.datagrams == 0 and rx.drops.lost_samples == 0


def test_datagrams_swapped_within_a_sample_are_kept():
    (p0, q0, d0), = _samples(1)
    rx = Reassembler()
    kept = _feed(rx, [d0[2], d0[0], d0[1]])
    assert len(kept) == 1 and np.array_equal(kept[0].positions, p0)
    assert rx.drops.datagrams == 0


def test_duplicates_late_and_lost_are_counted_by_cause():
    data = _samples(6)
    dg = [dgs for *_, dgs in data]
    seq = (dg[0] + [dg[0][1]]                      # duplicate of a kept sample's datagram
           + dg[1][1:]                             # sample 1 misses its first datagram ...
           + dg[2] + [dg[1][0]]                    # ... which comes after sample 2: late
           + dg[4]                                 # sample 3 never arrives: lost
           + dg[5][:1] + dg[5][:1] + dg[5][1:])    # duplicate inside an open sample
    rx = Reassembler()
    kept = _feed(rx, seq)
    assert [s.counter for s in kept] == [0, 2, 4, 5]
    d = rx.drops
    assert (d.duplicate, d.reordered, d.incomplete, d.incomplete_samples, d.lost_samples) == (2, 1, 2, 1, 1)
    assert d.truncated == d.malformed == 0


def test_datagram_contradicting_its_sample_drops_the_sample_as_malformed():
    (pos, q, dgs), (p1, q1, d1) = _samples(2)
    other_time = encode_datagram(0, 1, False, 999, np.arange(9, 17), pos[8:16], q[8:16])
    rx = Reassembler()
    kept = _feed(rx, [dgs[0], other_time, dgs[2]] + d1)
    assert [s.counter for s in kept] == [1]
    # the bad datagram and the sample's first one are malformed; the third arrives for a closed sample
    assert rx.drops.malformed == 2 and rx.drops.reordered == 1


def test_sample_missing_a_body_segment_is_not_kept():
    pos, q, _ = _samples(1)[0]
    ids = np.arange(1, 23)  # segment 23 missing
    rx = Reassembler()
    kept = rx.feed(encode_datagram(0, 0, True, 0, ids, pos[:22], q[:22]))
    assert kept == [] and rx.drops.malformed == 1


def test_time_code_must_increase():
    data = _samples(2, per=23)
    pos, q, _ = data[1]
    rx = Reassembler()
    kept = _feed(rx, data[0][2] + encode_sample(1, 1000, pos, q))  # same time code as sample 0
    assert [s.counter for s in kept] == [0] and rx.drops.malformed == 1


def test_fuzzed_stream_never_crashes_and_never_keeps_a_wrong_sample():
    rng = np.random.default_rng(7)
    data = _samples(60, per=6, seed=3)
    truth = {c: (pos, q) for c, (pos, q, _) in enumerate(data)}
    seq = [d for *_, dgs in data for d in dgs]
    mutated = []
    for d in seq:
        r = rng.random()
        if r < 0.1:
            b = bytearray(d)
            b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
            mutated.append(bytes(b))
        elif r < 0.15:
            mutated.append(d[: int(rng.integers(0, len(d)))])
        elif r < 0.2:
            continue
        else:
            mutated.append(d)
        if rng.random() < 0.05:
            mutated.append(rng.integers(0, 256, int(rng.integers(0, 400)), dtype=np.uint8).tobytes())
    i = 0
    while i < len(mutated) - 3:  # occasional local reordering
        if rng.random() < 0.05:
            mutated[i], mutated[i + 3] = mutated[i + 3], mutated[i]
        i += 1
    rx = Reassembler()
    kept = _feed(rx, mutated)
    rx.finish()
    assert kept, "some samples survive"
    for s in kept:
        pos, q = truth[s.counter]
        # a byte flip inside a value that still decodes to a finite, unit quaternion would go
        # unnoticed (MXTP02 has no checksum); compare only samples whose datagrams were intact
        intact = all(d in seq for d in mutated if d[:6] == b"MXTP02" and len(d) > 10
                     and int.from_bytes(d[6:10], "big") == s.counter)
        if intact:
            assert np.array_equal(s.positions, pos) and np.array_equal(s.quaternions, q)
    counters = [s.counter for s in kept]
    assert counters == sorted(set(counters))
