"""UDP plumbing of the MVN network stream: record a stream, replay a motion as MXTP02.

:class:`Recorder` binds a UDP socket (``127.0.0.1`` unless told otherwise) and feeds what
arrives to a :class:`lfdkit_xsens.receiver.Reassembler`; :func:`replay` sends a
:class:`lfdkit_xsens.recording.Motion` to ``127.0.0.1`` paced at ``speed`` times real time.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from lfdkit.plugin import DataError

from lfdkit_xsens.mxtp import DEFAULT_PORT, encode_sample
from lfdkit_xsens.receiver import DropCounts, Reassembler, Sample
from lfdkit_xsens.recording import UNIT_SCALE, Motion, Unit, detect_unit, samples_to_motion

#: receive buffer asked of the kernel, bytes (bursts at replay speed must not overflow it)
RCVBUF_BYTES: int = 4 << 20


@dataclass
class RecordResult:
    """What a recording received: the kept samples, the drops, the unit used."""

    samples: list[Sample] = field(default_factory=list)
    drops: DropCounts = field(default_factory=DropCounts)
    datagrams: int = 0
    unit: Unit | None = None

    def motion(self) -> Motion:
        """The kept samples as a :class:`Motion` in metres (DataError if fewer than 2)."""
        if len(self.samples) < 2:
            raise DataError(f"recorded {len(self.samples)} complete sample(s) from {self.datagrams} "
                            f"datagram(s); a demonstration needs at least 2")
        assert self.unit is not None
        return samples_to_motion([s.time_code for s in self.samples], [s.positions for s in self.samples],
                                 [s.quaternions for s in self.samples], self.unit)

    def summary(self) -> str:
        d = self.drops
        return (f"kept {len(self.samples)} samples ({self.datagrams} datagrams received, unit "
                f"{self.unit or '?'}); lost samples {d.lost_samples}, incomplete samples "
                f"{d.incomplete_samples}; dropped datagrams: incomplete {d.incomplete}, reordered "
                f"{d.reordered}, duplicate {d.duplicate}, truncated {d.truncated}, malformed {d.malformed}")


class Recorder:
    """A bound UDP receiver of MXTP02 datagrams."""

    def __init__(self, port: int = DEFAULT_PORT, host: str = "127.0.0.1", unit: str = "auto") -> None:
        if unit not in ("auto", "cm", "m"):
            raise DataError(f"unit must be auto, cm or m, got {unit!r}")
        self.unit = unit
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
            self.sock.bind((host, port))
        except OSError as exc:
            self.sock.close()
            raise DataError(f"cannot listen on UDP {host}:{port}: {exc.strerror or exc}") from None

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def run(self, seconds: float, max_samples: int | None = None, idle_stop_s: float | None = None) -> RecordResult:
        """Receive for ``seconds`` (or until ``max_samples`` kept, or ``idle_stop_s`` without a
        datagram after the first one)."""
        result = RecordResult(unit=None if self.unit == "auto" else self.unit)  # type: ignore[arg-type]
        rx = Reassembler()
        result.drops = rx.drops
        end = time.monotonic() + seconds
        last_rx: float | None = None
        while True:
            now = time.monotonic()
            if now >= end or (idle_stop_s is not None and last_rx is not None and now - last_rx > idle_stop_s):
                break
            self.sock.settimeout(min(0.05, end - now))
            try:
                data = self.sock.recv(65535)
            except (socket.timeout, BlockingIOError):
                continue
            last_rx = time.monotonic()
            result.datagrams += 1
            for s in rx.feed(data):
                if result.unit is None:
                    result.unit = detect_unit(s.positions)
                    if result.unit is None:  # all segments at one point: no body to judge by
                        continue
                result.samples.append(s)
            if max_samples is not None and len(result.samples) >= max_samples:
                break
        rx.finish()
        return result


def motion_datagrams(motion: Motion, unit: Unit = "cm", items_per_datagram: int = 23,
                     first_counter: int = 0, first_time_code: int = 0) -> list[list[bytes]]:
    """The MXTP02 datagrams of every sample of ``motion`` (positions converted to ``unit``,
    time codes ``first_time_code + round(1000 t)`` ms)."""
    pos = (motion.positions * UNIT_SCALE[unit]).astype(np.float32)
    quat = motion.quaternions.astype(np.float32)
    codes = first_time_code + np.round(motion.t * 1000.0).astype(np.int64)
    if np.any(np.diff(codes) <= 0):
        raise DataError("two samples of the motion fall on the same millisecond time code")
    return [encode_sample(first_counter + k, int(codes[k]), pos[k], quat[k], items_per_datagram)
            for k in range(motion.t.shape[0])]


def send(datagrams: Iterable[tuple[float, bytes]], port: int, host: str = "127.0.0.1",
         speed: float = 1.0) -> int:
    """Send ``(time s, datagram)`` pairs to ``host:port``, datagram at ``time / speed`` after
    the start; returns the number sent."""
    if not speed > 0 or not np.isfinite(speed):
        raise DataError(f"speed must be a positive number, got {speed}")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    n = 0
    try:
        t0 = time.monotonic()
        for t, data in datagrams:
            delay = t0 + t / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            sock.sendto(data, (host, port))
            n += 1
    finally:
        sock.close()
    return n


def replay(motion: Motion, port: int = DEFAULT_PORT, speed: float = 1.0, unit: Unit = "cm",
           items_per_datagram: int = 23, plan: dict[int, str] | None = None, seed: int = 0) -> int:
    """Stream ``motion`` as MXTP02 to 127.0.0.1:``port``; with a fault ``plan``
    (:mod:`lfdkit_xsens.faults`) applied. Returns the number of datagrams sent."""
    from lfdkit_xsens.faults import inject

    per_sample = motion_datagrams(motion, unit, items_per_datagram)
    if not plan:
        timed = [(float(motion.t[k]), d) for k, dgs in enumerate(per_sample) for d in dgs]
    else:
        # faults reorder datagrams across samples: pace by position in the sequence instead
        flat = inject(per_sample, plan, np.random.default_rng(seed))
        dt = float(motion.t[-1] - motion.t[0]) / max(len(flat) - 1, 1)
        timed = [(k * dt, d) for k, d in enumerate(flat)]
    return send(timed, port, "127.0.0.1", speed)
