"""Deterministic fault injection into an MXTP02 datagram sequence (for tests and demos).

A *plan* maps a sample index to one fault, applied to the datagrams of that sample:

* ``drop``      - its first datagram is not sent;
* ``duplicate`` - its first datagram is sent twice in a row;
* ``swap``      - its first two datagrams are sent in the opposite order (no sample is lost);
* ``late``      - its first datagram is sent after the datagrams of the next two samples;
* ``truncate``  - its first datagram is cut to a shorter length (at least the 24-byte header);
* ``corrupt``   - one float of its first datagram is overwritten with NaN;
* ``garbage``   - a datagram of random bytes (not starting with ``M``) is sent after it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from lfdkit_xsens.mxtp import HEADER_SIZE

FAULTS: tuple[str, ...] = ("drop", "duplicate", "swap", "late", "truncate", "corrupt", "garbage")


def random_plan(n_samples: int, rates: Mapping[str, float], rng: np.random.Generator,
                spacing: int = 4) -> dict[int, str]:
    """A plan hitting each eligible sample with probability ``sum(rates)``, faults chosen in proportion to
    ``rates``; faulty samples are at least ``spacing`` apart and never the first or last 3."""
    unknown = set(rates) - set(FAULTS)
    if unknown:
        raise ValueError(f"unknown fault(s) {sorted(unknown)}; known: {', '.join(FAULTS)}")
    kinds = list(rates)
    p = np.array([rates[k] for k in kinds], dtype=np.float64)
    total = float(p.sum())
    if not 0 <= total <= 1:
        raise ValueError(f"fault rates must sum to at most 1, got {total}")
    plan: dict[int, str] = {}
    last = -spacing
    for i in range(1, n_samples - 3):
        if i - last >= spacing and total > 0 and rng.random() < total:
            plan[i] = kinds[int(rng.choice(len(kinds), p=p / total))]
            last = i
    return plan


def inject(samples: Sequence[Sequence[bytes]], plan: Mapping[int, str],
           rng: np.random.Generator) -> list[bytes]:
    """The datagrams of ``samples`` (one list per sample) in send order, with ``plan`` applied."""
    out: list[bytes] = []
    held: list[tuple[int, bytes]] = []  # (release after sample index, datagram)
    for i, dgs in enumerate(samples):
        dgs = list(dgs)
        fault = plan.get(i)
        extra: list[bytes] = []
        if fault == "drop":
            dgs = dgs[1:]
        elif fault == "duplicate":
            dgs = [dgs[0]] + dgs
        elif fault == "swap":
            if len(dgs) < 2:
                raise ValueError(f"sample {i}: 'swap' needs at least 2 datagrams per sample")
            dgs[0], dgs[1] = dgs[1], dgs[0]
        elif fault == "late":
            held.append((i + 2, dgs[0]))
            dgs = dgs[1:]
        elif fault == "truncate":
            dgs[0] = dgs[0][:int(rng.integers(HEADER_SIZE, len(dgs[0])))]
        elif fault == "corrupt":
            buf = bytearray(dgs[0])
            k = HEADER_SIZE + 4 + 4 * int(rng.integers(0, 7))  # a float of the first item
            buf[k:k + 4] = b"\x7f\xc0\x00\x00"  # float32 NaN, big-endian
            dgs[0] = bytes(buf)
        elif fault == "garbage":
            junk = bytearray(rng.integers(0, 256, size=int(rng.integers(1, 800)), dtype=np.uint8).tobytes())
            if junk[0] == ord("M"):
                junk[0] = 0
            extra.append(bytes(junk))
        elif fault is not None:
            raise ValueError(f"unknown fault {fault!r}; known: {', '.join(FAULTS)}")
        out.extend(dgs)
        out.extend(extra)
        out.extend(d for when, d in held if when == i)
        held = [(when, d) for when, d in held if when != i]
    out.extend(d for _, d in held)
    return out
