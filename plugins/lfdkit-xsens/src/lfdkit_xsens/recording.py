"""Xsens recordings as lfdkit demonstrations, and the stream-unit rule.

A :class:`Motion` is the plain array form: ``t`` ``(T,)`` s, ``positions`` ``(T, 23, 3)`` m and
``quaternions`` ``(T, 23, 4)`` (w, x, y, z) of the 23 MVN segments. :func:`to_demonstration`
and :func:`from_demonstration` convert it to and from a
:class:`lfdkit.plugin.Demonstration` with the channels of :mod:`lfdkit_xsens.segments`.

Units: MXTP02 positions are specified in cm, but streams in m occur. :func:`detect_unit`
decides from the segment origins of one sample: the diagonal of their bounding box (the body's
extent) is 0.3-3 m for a person in any posture, i.e. 30-300 in cm, so a diagonal of at least
:data:`UNIT_THRESHOLD` (10, a factor of 3 from either range) means cm, below it m.
Positions are stored in metres as float64; from a cm stream ``float32(x_m * 100)`` gives back
the transmitted float32 bits exactly (the float64 quotient is within 2 float64 ulps of
``x / 100``, far inside half a float32 ulp).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from lfdkit.plugin import DataError, Demonstration

from lfdkit_xsens.segments import N_SEGMENTS, position_channels, quaternion_channels

Unit = Literal["cm", "m"]
UNIT_SCALE: dict[str, float] = {"cm": 100.0, "m": 1.0}
UNIT_THRESHOLD: float = 10.0


@dataclass(frozen=True, eq=False)
class Motion:
    """Segment trajectories: ``t`` ``(T,)`` s, ``positions`` ``(T, 23, 3)`` m,
    ``quaternions`` ``(T, 23, 4)`` unit (w, x, y, z), all float64."""

    t: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self) -> None:
        T = self.t.shape[0]
        if self.t.shape != (T,) or self.positions.shape != (T, N_SEGMENTS, 3) or \
                self.quaternions.shape != (T, N_SEGMENTS, 4):
            raise DataError(f"motion arrays of shapes {self.t.shape}, {self.positions.shape}, "
                            f"{self.quaternions.shape}; expected (T,), (T, 23, 3), (T, 23, 4)")


def detect_unit(positions: np.ndarray) -> Unit | None:
    """``"cm"`` or ``"m"`` from one sample's ``(23, 3)`` positions; None if all coincide."""
    p = np.asarray(positions, dtype=np.float64)
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    if not diag > 0:
        return None
    return "cm" if diag >= UNIT_THRESHOLD else "m"


def samples_to_motion(time_codes: Sequence[int], positions: Sequence[np.ndarray],
                      quaternions: Sequence[np.ndarray], unit: Unit) -> Motion:
    """Stream samples (time codes ms, float32 positions in ``unit``, quaternions) as a
    :class:`Motion` in metres, time from the first sample."""
    tc = np.asarray(time_codes, dtype=np.float64)
    pos = np.asarray(positions, dtype=np.float32).astype(np.float64) / UNIT_SCALE[unit]
    quat = np.asarray(quaternions, dtype=np.float32).astype(np.float64)
    return Motion(t=(tc - tc[0]) / 1000.0, positions=pos, quaternions=quat)


def to_demonstration(motion: Motion, name: str,
                     attrs: dict[str, float | int | str] | None = None) -> Demonstration:
    """``motion`` as a demonstration with channels ``<segment>_{x,y,z}`` (m) and
    ``<segment>_{qw,qx,qy,qz}`` per segment."""
    channels: dict[str, np.ndarray] = {}
    units: dict[str, str] = {"t": "s"}
    for i in range(N_SEGMENTS):
        for j, ch in enumerate(position_channels(i)):
            channels[ch] = motion.positions[:, i, j]
            units[ch] = "m"
        for j, ch in enumerate(quaternion_channels(i)):
            channels[ch] = motion.quaternions[:, i, j]
            units[ch] = "1"
    return Demonstration(name=name, t=motion.t, channels=channels, attrs=dict(attrs or {}), units=units)


def from_demonstration(demo: Demonstration) -> Motion:
    """The :class:`Motion` of a demonstration holding the Xsens channels (DataError naming the
    first missing channel otherwise)."""
    T = demo.t.shape[0]
    pos = np.empty((T, N_SEGMENTS, 3))
    quat = np.empty((T, N_SEGMENTS, 4))
    for i in range(N_SEGMENTS):
        for j, ch in enumerate(position_channels(i) + quaternion_channels(i)):
            if ch not in demo.channels:
                raise DataError(f"demonstration {demo.name!r} has no channel {ch!r}: not an Xsens "
                                f"recording (see docs/xsens.md)")
            if j < 3:
                pos[:, i, j] = demo.channels[ch]
            else:
                quat[:, i, j - 3] = demo.channels[ch]
    unit = demo.units.get(position_channels(0)[0], "m")
    if unit != "m":
        raise DataError(f"demonstration {demo.name!r}: positions in {unit!r}, expected 'm'")
    return Motion(t=np.array(demo.t), positions=pos, quaternions=quat)
