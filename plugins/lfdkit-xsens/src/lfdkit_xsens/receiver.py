"""Reassembly of MXTP02 samples from datagrams, with every dropped datagram counted by cause.

:class:`Reassembler` takes datagrams in arrival order (:meth:`Reassembler.feed`) and returns
complete samples in increasing sample-counter order. Rules (each received datagram that does
not end up in a kept sample gets exactly one cause):

* ``malformed`` - not a valid MXTP02 datagram (:func:`lfdkit_xsens.mxtp.decode`), or it
  contradicts the other datagrams of its sample (header fields, a segment ID twice, two
  different "last" datagrams, a completed sample without all 23 body segments, a time code
  that does not increase): the whole sample is then dropped as malformed;
* ``truncated`` - shorter than its header (or the header) says;
* ``duplicate`` - a datagram index its sample has already received (the first copy is kept);
* ``reordered`` - arrives for a sample that is already closed (kept or given up): too late;
* ``incomplete`` - belongs to a sample that was given up because a later sample completed
  first (a datagram of it was lost or is late).

and per sample: ``lost_samples`` counts counter values never seen between the first and last
kept sample; ``incomplete_samples`` the samples given up. A kept sample is assembled only from
datagrams that passed every check, so its values are the transmitted float32 bits.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass, field

import numpy as np

from lfdkit_xsens.mxtp import Datagram, ProtocolError, decode
from lfdkit_xsens.segments import N_SEGMENTS

#: closed samples remembered to tell duplicates from late datagrams
RECENT_CLOSED: int = 1024
#: open (incomplete) samples kept waiting at most
MAX_PENDING: int = 64


@dataclass
class DropCounts:
    """Counts of dropped datagrams by cause and of lost / incomplete samples."""

    malformed: int = 0
    truncated: int = 0
    duplicate: int = 0
    reordered: int = 0
    incomplete: int = 0
    lost_samples: int = 0
    incomplete_samples: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    @property
    def datagrams(self) -> int:
        """Dropped datagrams, all causes."""
        return self.malformed + self.truncated + self.duplicate + self.reordered + self.incomplete


@dataclass(frozen=True, eq=False)
class Sample:
    """One complete sample: ``positions`` ``(23, 3)`` float32 (stream units) and
    ``quaternions`` ``(23, 4)`` float32 (w, x, y, z) of segments 1-23; time code in ms."""

    counter: int
    time_code: int
    positions: np.ndarray
    quaternions: np.ndarray


@dataclass
class _Open:
    key: tuple[int, int, int, int, int]
    datagrams: dict[int, Datagram] = field(default_factory=dict)
    ids: set[int] = field(default_factory=set)
    last_index: int | None = None


class Reassembler:
    """Stateful MXTP02 sample reassembly (see the module docstring for the drop rules)."""

    def __init__(self) -> None:
        self.drops = DropCounts()
        self.kept = 0
        self._open: dict[int, _Open] = {}
        self._closed: OrderedDict[int, frozenset[int]] = OrderedDict()
        self._last_counter: int | None = None
        self._last_time: int | None = None

    # ------------------------------------------------------------------ helpers
    def _close(self, counter: int, indices: frozenset[int]) -> None:
        self._closed[counter] = indices
        while len(self._closed) > RECENT_CLOSED:
            self._closed.popitem(last=False)

    def _give_up(self, counter: int, cause: str = "incomplete") -> None:
        sample = self._open.pop(counter)
        n = len(sample.datagrams)
        if cause == "incomplete":
            self.drops.incomplete += n
            self.drops.incomplete_samples += 1
        else:
            self.drops.malformed += n
        self._close(counter, frozenset(sample.datagrams))

    # ------------------------------------------------------------------ public
    def feed(self, data: bytes) -> list[Sample]:
        """Take one datagram; return the samples it completes (zero or one)."""
        try:
            dg = decode(data)
        except ProtocolError as exc:
            setattr(self.drops, exc.cause, getattr(self.drops, exc.cause) + 1)
            return []
        c = dg.sample_counter
        if c in self._closed:
            if dg.index in self._closed[c]:
                self.drops.duplicate += 1
            else:
                self.drops.reordered += 1
            return []
        if self._last_counter is not None and c <= self._last_counter:
            self.drops.reordered += 1
            return []
        sample = self._open.get(c)
        if sample is None:
            sample = self._open[c] = _Open(key=dg.header_key())
            while len(self._open) > MAX_PENDING:
                self._give_up(min(self._open))
        if dg.index in sample.datagrams:
            self.drops.duplicate += 1
            return []
        body_ids = {int(i) for i in dg.ids}
        if (dg.header_key() != sample.key or body_ids & sample.ids
                or (dg.last and sample.last_index is not None)
                or (dg.last and any(i > dg.index for i in sample.datagrams))
                or (sample.last_index is not None and dg.index > sample.last_index)):
            self.drops.malformed += 1
            self._give_up(c, "malformed")
            return []
        sample.datagrams[dg.index] = dg
        sample.ids |= body_ids
        if dg.last:
            sample.last_index = dg.index
        if sample.last_index is None or len(sample.datagrams) != sample.last_index + 1:
            return []
        # every datagram 0..last is here
        if not all(i in sample.ids for i in range(1, N_SEGMENTS + 1)) or (
                self._last_time is not None and dg.time_code <= self._last_time):
            self._give_up(c, "malformed")
            return []
        return [self._emit(c)]

    def _emit(self, c: int) -> Sample:
        sample = self._open.pop(c)
        older = sorted(k for k in self._open if k < c)
        low = self._last_counter if self._last_counter is not None else (older[0] - 1 if older else c - 1)
        self.drops.lost_samples += (c - low - 1) - len(older)
        for k in older:
            self._give_up(k)
        positions = np.empty((N_SEGMENTS, 3), dtype=np.float32)
        quaternions = np.empty((N_SEGMENTS, 4), dtype=np.float32)
        for dg in sample.datagrams.values():
            body = dg.ids <= N_SEGMENTS
            positions[dg.ids[body] - 1] = dg.positions[body]
            quaternions[dg.ids[body] - 1] = dg.quaternions[body]
        self._close(c, frozenset(sample.datagrams))
        self._last_counter = c
        self._last_time = sample.key[0]
        self.kept += 1
        return Sample(counter=c, time_code=sample.key[0], positions=positions, quaternions=quaternions)

    def finish(self) -> None:
        """End of the stream: samples still open are given up as incomplete."""
        for k in sorted(self._open):
            self._give_up(k)
