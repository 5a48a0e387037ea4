"""The MVN real-time network protocol, message ``MXTP02`` (segment positions and quaternions).

Wire format (all big-endian). Header, 24 bytes:

======  =====  ==================================================================
offset  type   field
======  =====  ==================================================================
0       6s     ID string ``b"MXTP02"``
6       uint32 sample counter
10      uint8  datagram counter; the top bit (0x80) marks the last datagram of a sample
11      uint8  number of items (segments) in this datagram
12      uint32 time code, ms
16      uint8  character ID
17      uint8  number of body segments (23)
18      uint8  number of props
19      uint8  number of finger segments
20      2x     reserved
22      uint16 payload size, bytes (``32 * number of items``)
======  =====  ==================================================================

Then one 32-byte record per item: segment ID (int32), position x, y, z (float32, the stream's
unit: cm by the specification, m in some streams), orientation quaternion w, x, y, z (float32).

This module is pure encoding/decoding: :func:`decode` checks one datagram and raises
:class:`ProtocolError` with a ``cause`` of ``"truncated"`` or ``"malformed"``; it never returns
a datagram whose values could corrupt a sample (non-finite numbers, non-unit quaternions,
unknown or repeated segment IDs are refused).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lfdkit_xsens.segments import N_SEGMENTS

MAGIC: bytes = b"MXTP02"
HEADER = struct.Struct(">6sIBBIBBBB2xH")
ITEM = struct.Struct(">i7f")
HEADER_SIZE: int = HEADER.size  # 24
ITEM_SIZE: int = ITEM.size  # 32
LAST_FLAG: int = 0x80
DEFAULT_PORT: int = 9763
#: largest |position| accepted (stream units): 1e5 cm = 1 km; beyond that a value is garbage
MAX_ABS_POSITION: float = 1e5
#: tolerance on ``| |q| - 1 |`` of a streamed float32 quaternion
QUAT_NORM_TOL: float = 1e-3
#: item records per datagram such that a datagram stays below a 1500-byte Ethernet MTU
MAX_ITEMS_PER_DATAGRAM: int = 40

_ITEM_DTYPE = np.dtype([("id", ">i4"), ("values", ">f4", (7,))])

Cause = Literal["truncated", "malformed"]


class ProtocolError(ValueError):
    """A datagram that is not a valid MXTP02 datagram; ``cause`` is truncated or malformed."""

    def __init__(self, cause: Cause, message: str) -> None:
        super().__init__(message)
        self.cause: Cause = cause


@dataclass(frozen=True, eq=False)
class Datagram:
    """One decoded MXTP02 datagram.

    Attributes:
        sample_counter: the sample this datagram belongs to.
        index: datagram counter within the sample (low 7 bits).
        last: whether this is the sample's last datagram (top bit of the datagram counter).
        time_code: ms.
        character_id, n_body, n_props, n_fingers: header fields.
        ids: ``(n,)`` int segment IDs (1-based).
        positions: ``(n, 3)`` float32, stream units.
        quaternions: ``(n, 4)`` float32 (w, x, y, z).
    """

    sample_counter: int
    index: int
    last: bool
    time_code: int
    character_id: int
    n_body: int
    n_props: int
    n_fingers: int
    ids: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray

    def header_key(self) -> tuple[int, int, int, int, int]:
        """Fields every datagram of one sample must share."""
        return (self.time_code, self.character_id, self.n_body, self.n_props, self.n_fingers)


def encode_datagram(sample_counter: int, index: int, last: bool, time_code: int,
                    ids: np.ndarray, positions: np.ndarray, quaternions: np.ndarray,
                    character_id: int = 0, n_body: int = N_SEGMENTS, n_props: int = 0,
                    n_fingers: int = 0) -> bytes:
    """One datagram of ``n`` items: ``ids`` ``(n,)``, ``positions`` ``(n, 3)`` and
    ``quaternions`` ``(n, 4)`` (cast to float32, stream units)."""
    ids = np.asarray(ids)
    n = int(ids.shape[0])
    if not 1 <= n <= 255 or not 0 <= index < LAST_FLAG:
        raise ValueError(f"a datagram holds 1-255 items and has index 0-127, got {n} items, index {index}")
    items = np.empty(n, dtype=_ITEM_DTYPE)
    items["id"] = ids
    items["values"][:, :3] = np.asarray(positions, dtype=np.float32).reshape(n, 3)
    items["values"][:, 3:] = np.asarray(quaternions, dtype=np.float32).reshape(n, 4)
    payload = items.tobytes()
    header = HEADER.pack(MAGIC, sample_counter & 0xFFFFFFFF, index | (LAST_FLAG if last else 0), n,
                         time_code & 0xFFFFFFFF, character_id, n_body, n_props, n_fingers, len(payload))
    return header + payload


def encode_sample(sample_counter: int, time_code: int, positions: np.ndarray, quaternions: np.ndarray,
                  items_per_datagram: int = N_SEGMENTS, character_id: int = 0) -> list[bytes]:
    """The datagrams of one sample: ``positions`` ``(23, 3)`` (stream units) and
    ``quaternions`` ``(23, 4)`` of segments 1-23, split into datagrams of at most
    ``items_per_datagram`` items; the last one has the top bit of its datagram counter set."""
    positions = np.asarray(positions, dtype=np.float32).reshape(N_SEGMENTS, 3)
    quaternions = np.asarray(quaternions, dtype=np.float32).reshape(N_SEGMENTS, 4)
    if not 1 <= items_per_datagram <= MAX_ITEMS_PER_DATAGRAM:
        raise ValueError(f"items_per_datagram must be 1-{MAX_ITEMS_PER_DATAGRAM}, got {items_per_datagram}")
    starts = list(range(0, N_SEGMENTS, items_per_datagram))
    out = []
    for k, a in enumerate(starts):
        b = min(a + items_per_datagram, N_SEGMENTS)
        ids = np.arange(a + 1, b + 1, dtype=np.int32)
        out.append(encode_datagram(sample_counter, k, k == len(starts) - 1, time_code, ids,
                                   positions[a:b], quaternions[a:b], character_id=character_id))
    return out


def decode(data: bytes) -> Datagram:
    """Decode and check one datagram; raise :class:`ProtocolError` (truncated / malformed)."""
    size = len(data)
    if size < len(MAGIC):
        if size and MAGIC.startswith(bytes(data)):
            raise ProtocolError("truncated", f"datagram of {size} bytes ends inside the ID string")
        raise ProtocolError("malformed", f"datagram of {size} bytes is not MXTP02")
    if bytes(data[:6]) != MAGIC:
        raise ProtocolError("malformed", f"ID string {bytes(data[:6])!r} is not {MAGIC!r}")
    if size < HEADER_SIZE:
        raise ProtocolError("truncated", f"datagram of {size} bytes is shorter than the 24-byte header")
    (_, counter, dg, n_items, time_code, character_id, n_body, n_props, n_fingers,
     payload_size) = HEADER.unpack_from(data, 0)
    actual = size - HEADER_SIZE
    if actual < payload_size:
        raise ProtocolError("truncated", f"payload of {actual} bytes, header says {payload_size}")
    if actual > payload_size:
        raise ProtocolError("malformed", f"{actual - payload_size} bytes after the {payload_size}-byte payload")
    if n_items == 0 or payload_size != n_items * ITEM_SIZE:
        raise ProtocolError("malformed", f"{n_items} items do not fill a payload of {payload_size} bytes")
    if n_body != N_SEGMENTS:
        raise ProtocolError("malformed", f"header gives {n_body} body segments, MVN has {N_SEGMENTS}")
    items = np.frombuffer(data, dtype=_ITEM_DTYPE, count=n_items, offset=HEADER_SIZE)
    ids = items["id"].astype(np.int64)
    n_known = n_body + n_props + n_fingers
    if ids.min() < 1 or ids.max() > n_known:
        raise ProtocolError("malformed", f"segment ID outside 1-{n_known}: {ids.tolist()}")
    if np.unique(ids).size != ids.size:
        raise ProtocolError("malformed", "a segment ID occurs twice in one datagram")
    values = items["values"].astype(np.float32)  # native byte order, same bits
    if not np.all(np.isfinite(values)):
        raise ProtocolError("malformed", "non-finite position or quaternion value")
    positions, quaternions = values[:, :3], values[:, 3:]
    if np.abs(positions).max() > MAX_ABS_POSITION:
        raise ProtocolError("malformed", f"position beyond {MAX_ABS_POSITION:g} stream units")
    norms = np.linalg.norm(quaternions.astype(np.float64), axis=1)
    if np.abs(norms - 1.0).max() > QUAT_NORM_TOL:
        raise ProtocolError("malformed", "orientation quaternion is not of unit norm")
    return Datagram(sample_counter=counter, index=dg & ~LAST_FLAG & 0xFF, last=bool(dg & LAST_FLAG),
                    time_code=time_code, character_id=character_id, n_body=n_body, n_props=n_props,
                    n_fingers=n_fingers, ids=ids, positions=positions.copy(),
                    quaternions=quaternions.copy())
