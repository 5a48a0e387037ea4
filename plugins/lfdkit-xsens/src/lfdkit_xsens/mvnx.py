"""MVNX files (the XML export of Xsens MVN Analyze): a writer and a streaming, safe reader.

Layout read and written (namespace ``http://www.xsens.com/mvn/mvnx``; other elements, such
as ``sensors``, ``joints``, ``velocity`` or ``jointAngle``, are skipped on reading)::

    <mvnx version="4">
      <mvn version="..." build="..."/>
      <comment>...</comment>
      <subject label="..." frameRate="60" segmentCount="23">
        <segments><segment label="Pelvis" id="1"/> ... </segments>
        <frames segmentCount="23">
          <frame time="0" index="0" tc="00:00:00:00" ms="0" type="normal">
            <orientation>q0 q1 q2 q3 (w x y z) per segment, in segment order</orientation>
            <position>x y z (m) per segment, in segment order</position>
          </frame> ...
        </frames>
      </subject>
    </mvnx>

``time`` is ms since the start of the recording (an integer, as MVN writes it); frames of
another ``type`` (``identity``, ``tpose``, ``tpose-isb``: calibration poses) are skipped.
Values are written with ``repr`` so that float64 values round-trip exactly.

The reader parses with :mod:`defusedxml` (no DTDs, entities or external references) through
``iterparse``, handles one ``frame`` at a time and clears it, so memory stays bounded by the
frames kept as arrays, never by the XML tree.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO
from xml.etree.ElementTree import ParseError
from xml.sax.saxutils import quoteattr, escape

import defusedxml
import defusedxml.ElementTree as DET
import numpy as np

from lfdkit.plugin import DataError

from lfdkit_xsens import __version__
from lfdkit_xsens.recording import Motion
from lfdkit_xsens.segments import MVNX_LABELS, N_SEGMENTS

NAMESPACE = "http://www.xsens.com/mvn/mvnx"


@dataclass(frozen=True, eq=False)
class MvnxFile:
    """What :func:`read_mvnx` returns: the subject label, frame rate (Hz, 0 if not given) and
    the segment motion (positions m, quaternions, ``t`` s from the first normal frame)."""

    label: str
    frame_rate: float
    motion: Motion


def _fmt(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values.ravel())


def _tc(ms: int) -> str:
    s, frac = divmod(ms, 1000)
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{frac * 60 // 1000:02d}"


def write_mvnx(motion: Motion, path: str | os.PathLike[str], label: str = "lfdkit",
               frame_rate: float | None = None, comment: str = "", overwrite: bool = False) -> Path:
    """Write ``motion`` as an MVNX file; refuses to replace an existing file unless
    ``overwrite``. ``frame_rate`` defaults to 1 / median time step. Times are written in whole
    ms (``round(1000 t)``), which must increase strictly."""
    path = Path(path)
    ms = np.round(motion.t * 1000.0).astype(np.int64)
    if np.any(np.diff(ms) <= 0):
        raise DataError(f"{path}: two frames fall on the same millisecond; MVNX times are whole ms")
    if frame_rate is None:
        frame_rate = float(1.0 / np.median(np.diff(motion.t))) if motion.t.size > 1 else 0.0
    try:
        fh: IO[str] = open(path, "w" if overwrite else "x", encoding="utf-8", newline="\n")
    except FileExistsError:
        raise DataError(f"{path} exists; not overwriting it") from None
    with fh:
        fh.write('<?xml version="1.0" encoding="UTF-8"?>\n')
        fh.write(f'<mvnx version="4" xmlns="{NAMESPACE}">\n')
        fh.write(f'<mvn version={quoteattr("lfdkit-xsens " + __version__)} build=""/>\n')
        fh.write(f"<comment>{escape(comment)}</comment>\n")
        fh.write(f'<subject label={quoteattr(label)} frameRate="{frame_rate:.6g}" '
                 f'segmentCount="{N_SEGMENTS}">\n<segments>\n')
        for i, name in enumerate(MVNX_LABELS):
            fh.write(f'<segment label="{name}" id="{i + 1}"/>\n')
        fh.write(f'</segments>\n<frames segmentCount="{N_SEGMENTS}">\n')
        for k in range(motion.t.size):
            fh.write(f'<frame time="{ms[k] - ms[0]}" index="{k}" tc="{_tc(int(ms[k] - ms[0]))}" '
                     f'ms="{ms[k]}" type="normal">\n'
                     f"<orientation>{_fmt(motion.quaternions[k])}</orientation>\n"
                     f"<position>{_fmt(motion.positions[k])}</position>\n</frame>\n")
        fh.write("</frames>\n</subject>\n</mvnx>\n")
    return path


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _numbers(path: Path, k: int, what: str, text: str | None, n: int) -> np.ndarray:
    try:
        values = np.array((text or "").split(), dtype=np.float64)
    except ValueError:
        raise DataError(f"{path}: frame {k}: <{what}> holds a value that is not a number") from None
    if values.size != n:
        raise DataError(f"{path}: frame {k}: <{what}> holds {values.size} numbers, expected {n}")
    if not np.all(np.isfinite(values)):
        raise DataError(f"{path}: frame {k}: <{what}> holds a non-finite value")
    return values


def iter_frames(path: str | os.PathLike[str], header: dict[str, str] | None = None
                ) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """Stream the normal frames of an MVNX file: ``(time ms, positions (23, 3) m,
    quaternions (23, 4))``, the 23 MVN segments in stream order whatever the file's order.
    ``header``, if given, receives the subject's ``label`` and ``frameRate``.
    Raises DataError (file, frame and what is wrong) on bad content or unsafe XML."""
    path = Path(path)
    order: list[int] | None = None
    labels: list[str] = []
    frames_elem = None
    k = 0
    try:
        for event, elem in DET.iterparse(str(path), events=("start", "end")):
            tag = _local(elem.tag)
            if event == "start":
                if tag == "frames":
                    frames_elem = elem
                elif tag == "subject" and header is not None:
                    header.update({"label": elem.get("label", ""), "frameRate": elem.get("frameRate", "0")})
                continue
            if tag == "segment" and frames_elem is None:
                labels.append(elem.get("label", ""))
            elif tag == "segments":
                missing = [name for name in MVNX_LABELS if name not in labels]
                if missing:
                    raise DataError(f"{path}: <segments> lacks the MVN segment(s) {', '.join(missing)}")
                order = [labels.index(name) for name in MVNX_LABELS]
            elif tag == "frame":
                if elem.get("type", "normal") == "normal":
                    if order is None:
                        raise DataError(f"{path}: a <frame> comes before the <segments> list")
                    n = len(labels)
                    ori = pos = None
                    for child in elem:
                        name = _local(child.tag)
                        if name == "orientation":
                            ori = _numbers(path, k, name, child.text, 4 * n).reshape(n, 4)
                        elif name == "position":
                            pos = _numbers(path, k, name, child.text, 3 * n).reshape(n, 3)
                    if ori is None or pos is None:
                        raise DataError(f"{path}: frame {k} lacks <orientation> or <position>")
                    try:
                        time_ms = int(elem.get("time", ""))
                    except ValueError:
                        raise DataError(f"{path}: frame {k}: time {elem.get('time')!r} is not whole ms") from None
                    yield time_ms, pos[order], ori[order]
                    k += 1
                if frames_elem is not None:
                    frames_elem.clear()  # drop the parsed frames from the tree
    except (ParseError, defusedxml.DefusedXmlException) as exc:
        raise DataError(f"{path}: not a safe, well-formed MVNX file: {exc}") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_mvnx(path: str | os.PathLike[str]) -> MvnxFile:
    """Read an MVNX file's normal frames into a :class:`MvnxFile` (streaming parse)."""
    header: dict[str, str] = {}
    times: list[int] = []
    pos: list[np.ndarray] = []
    quat: list[np.ndarray] = []
    for ms, p, q in iter_frames(path, header):
        times.append(ms)
        pos.append(p)
        quat.append(q)
    if len(times) < 2:
        raise DataError(f"{path}: {len(times)} normal frame(s); a demonstration needs at least 2")
    t = np.asarray(times, dtype=np.float64)
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise DataError(f"{path}: frame {i}: time {times[i]} ms does not increase")
    norms = np.linalg.norm(np.asarray(quat), axis=2)
    if np.abs(norms - 1).max() > 1e-3:
        i = int(np.argmax(np.abs(norms - 1).max(axis=1)))
        raise DataError(f"{path}: frame {i}: an orientation quaternion is not of unit norm")
    try:
        rate = float(header.get("frameRate", "0"))
    except ValueError:
        rate = 0.0
    motion = Motion(t=(t - t[0]) / 1000.0, positions=np.asarray(pos), quaternions=np.asarray(quat))
    return MvnxFile(label=header.get("label", ""), frame_rate=rate, motion=motion)
