"""MXTP02 encoding and decoding (lfdkit_xsens.mxtp)."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from lfdkit_xsens.mxtp import (HEADER_SIZE, ITEM_SIZE, LAST_FLAG, ProtocolError, decode, encode_datagram,
                               encode_sample)


def _sample(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    pos = rng.normal(0, 80, (23, 3)).astype(np.float32)
    q = rng.normal(size=(23, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return pos, q.astype(np.float32)


def test_header_layout_is_the_specified_big_endian_one():
    pos, q = _sample(np.random.default_rng(0))
    data = encode_datagram(0x01020304, 2, True, 0x0A0B0C0D, np.array([5, 6]), pos[:2], q[:2], character_id=7)
    assert len(data) == HEADER_SIZE + 2 * ITEM_SIZE == 24 + 64
    assert data[:6] == b"MXTP02"
    assert data[6:10] == bytes([1, 2, 3, 4])          # sample counter
    assert data[10] == 2 | 0x80                        # datagram counter, last flag
    assert data[11] == 2                               # items
    assert data[12:16] == bytes([0x0A, 0x0B, 0x0C, 0x0D])  # time code
    assert data[16] == 7 and data[17] == 23 and data[18] == 0 and data[19] == 0
    assert data[20:22] == b"\x00\x00"                  # reserved
    assert data[22:24] == (64).to_bytes(2, "big")      # payload size
    seg_id, *values = struct.unpack(">i7f", data[24:56])
    assert seg_id == 5
    assert np.array_equal(np.array(values, dtype=np.float32), np.concatenate([pos[0], q[0]]))


def test_sample_round_trip_is_bit_exact_and_split_with_last_flag():
    pos, q = _sample(np.random.default_rng(1))
    dgs = encode_sample(42, 1234, pos, q, items_per_datagram=8)
    assert len(dgs) == 3
    decoded = [decode(d) for d in dgs]
    assert [d.index for d in decoded] == [0, 1, 2]
    assert [d.last for d in decoded] == [False, False, True]
    assert all(d.sample_counter == 42 and d.time_code == 1234 for d in decoded)
    ids = np.concatenate([d.ids for d in decoded])
    assert ids.tolist() == list(range(1, 24))
    got_p = np.concatenate([d.positions for d in decoded])
    got_q = np.concatenate([d.quaternions for d in decoded])
    assert np.array_equal(got_p.view(np.uint32), pos.view(np.uint32))
    assert np.array_equal(got_q.view(np.uint32), q.view(np.uint32))


@pytest.fixture
def good() -> bytes:
    pos, q = _sample(np.random.default_rng(2))
    return encode_sample(1, 10, pos, q)[0]


@pytest.mark.parametrize("cut", [1, 3, 5, 6, 10, 23, 24, 25, 100, 759])
def test_cut_datagrams_are_truncated(good, cut):
    with pytest.raises(ProtocolError) as exc:
        decode(good[:cut])
    assert exc.value.cause == "truncated"


def _patch(data: bytes, offset: int, raw: bytes) -> bytes:
    return data[:offset] + raw + data[offset + len(raw):]


@pytest.mark.parametrize("mutate", [
    lambda d: b"",                                           # empty
    lambda d: b"XXTP02" + d[6:],                            # wrong ID
    lambda d: d + b"\x00",                                   # trailing byte
    lambda d: _patch(d, 11, bytes([22])),                    # items do not fill the payload
    lambda d: _patch(d, 17, bytes([22])),                    # not 23 body segments
    lambda d: _patch(d, 24, struct.pack(">i", 0)),           # segment ID 0
    lambda d: _patch(d, 24, struct.pack(">i", 24)),          # segment ID beyond 23 (no props)
    lambda d: _patch(d, 56, struct.pack(">i", 1)),           # segment 1 twice
    lambda d: _patch(d, 28, struct.pack(">f", np.nan)),      # NaN position
    lambda d: _patch(d, 28, struct.pack(">f", 1e6)),         # absurd position
    lambda d: _patch(d, 40, struct.pack(">f", 0.2)),         # quaternion not unit
])
def test_bad_datagrams_are_malformed(good, mutate):
    decode(good)  # the unmodified datagram is fine
    with pytest.raises(ProtocolError) as exc:
        decode(mutate(good))
    assert exc.value.cause == "malformed"


def test_random_bytes_never_raise_anything_but_protocol_errors():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        n = int(rng.integers(0, 900))
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        if rng.random() < 0.5:
            data = b"MXTP02" + data
        try:
            decode(data)
        except ProtocolError as exc:
            assert exc.cause in ("truncated", "malformed")


def test_last_flag_is_top_bit_of_datagram_counter():
    assert LAST_FLAG == 0x80
    pos, q = _sample(np.random.default_rng(4))
    d = decode(encode_datagram(0, 5, False, 0, np.arange(1, 24), pos, q))
    assert d.index == 5 and not d.last
