"""The ``mvnx`` demonstration interface: MVNX files and Xsens recordings as demonstrations.

Task file::

    interface:
      type: mvnx
      paths: [data/xsens/*.mvnx, data/xsens/*.npz]
      segments: [pelvis, right_upper_arm, right_forearm, right_hand]   # default: all 23

Each file is one demonstration named after the file (stem). ``.mvnx`` files are read with
:func:`lfdkit_xsens.mvnx.read_mvnx`; ``.npz`` files are lfdkit demonstrations as written by
``lfdkit xsens record`` / ``lfdkit xsens generate --out X.npz``. Channels: see
:mod:`lfdkit_xsens.segments`; attrs ``source`` (``mvnx`` or the recording's) and, for MVNX,
``label`` and ``frame_rate``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, field_validator

from lfdkit.plugin import ComponentSpec, DataError, Demonstration, PositiveInt, read_npz

from lfdkit_xsens.segments import KEYS, position_channels, quaternion_channels, segment_index

#: at most this many files and folders looked at per pattern
MAX_GLOB: int = 100_000


class MvnxSpec(ComponentSpec):
    """Xsens MVN motion: ``.mvnx`` files (MVN Analyze export) and ``.npz`` recordings.

    Fields:
        paths: glob patterns relative to the task file's folder (no ``..``); each must match.
        segments: segment keys to keep (e.g. ``right_hand``); default all 23.
        subsample: keep every k-th frame (default 1).
    """

    kind: ClassVar[str] = "interface"
    type: Literal["mvnx"] = "mvnx"
    paths: list[str] = Field(min_length=1, description="glob patterns of .mvnx / .npz files, relative "
                             "to the task file's folder (no '..')")
    segments: list[str] | None = Field(None, description="segment keys to keep (snake case, e.g. "
                                       "right_hand); default all 23")
    subsample: PositiveInt = Field(1, description="keep every k-th frame")

    @field_validator("paths")
    @classmethod
    def _no_parent(cls, paths: list[str]) -> list[str]:
        for p in paths:
            if ".." in Path(p).parts:
                raise ValueError(f"pattern {p!r} leaves the task folder ('..')")
        return paths

    @field_validator("segments")
    @classmethod
    def _known(cls, segments: list[str] | None) -> list[str] | None:
        if segments is not None:
            if not segments:
                raise ValueError("give at least one segment, or leave 'segments' out")
            bad = [s for s in segments if s not in KEYS]
            if bad:
                raise ValueError(f"unknown segment(s) {', '.join(bad)}; known: {', '.join(KEYS)}")
            if len(set(segments)) != len(segments):
                raise ValueError("a segment is listed twice")
        return segments

    def build(self) -> MvnxSource:
        return MvnxSource(tuple(self.paths), None if self.segments is None else tuple(self.segments),
                          self.subsample)


class MvnxSource:
    """Runtime object of :class:`MvnxSpec`: ``load(rng=None, base_dir=None)``."""

    def __init__(self, paths: tuple[str, ...], segments: tuple[str, ...] | None, subsample: int = 1) -> None:
        self.paths, self.segments, self.subsample = paths, segments, subsample

    def files(self, base_dir: str | os.PathLike[str] | None = None) -> list[Path]:
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        out: list[Path] = []
        for pattern in self.paths:
            p = Path(pattern)
            root, rel = (Path(p.anchor), str(p.relative_to(p.anchor))) if p.is_absolute() else (base, pattern)
            found = []
            for n, f in enumerate(root.glob(rel)):
                if n >= MAX_GLOB:
                    raise DataError(f"pattern {pattern!r} looks at more than {MAX_GLOB} paths")
                if f.is_file() and f.suffix.lower() in (".mvnx", ".npz"):
                    found.append(f)
            if not found:
                raise DataError(f"pattern {pattern!r} matches no .mvnx or .npz file under {root}")
            out.extend(sorted(found))
        return out

    def _one(self, path: Path) -> Demonstration:
        from lfdkit_xsens.mvnx import read_mvnx
        from lfdkit_xsens.recording import from_demonstration, to_demonstration

        if path.suffix.lower() == ".mvnx":
            mv = read_mvnx(path)
            motion, attrs = mv.motion, {"source": "mvnx", "label": mv.label, "frame_rate": mv.frame_rate}
        else:
            demo = read_npz(path)
            motion, attrs = from_demonstration(demo), dict(demo.attrs)
        demo = to_demonstration(motion, path.stem, attrs)
        keep = range(len(KEYS)) if self.segments is None else [segment_index(s) for s in self.segments]
        names = [c for i in keep for c in position_channels(i) + quaternion_channels(i)]
        idx = np.arange(0, demo.t.size, self.subsample)
        if idx.size < 2:
            raise DataError(f"{path}: subsample {self.subsample} leaves fewer than 2 frames")
        return Demonstration(name=demo.name, t=demo.t[idx], channels={c: demo.channels[c][idx] for c in names},
                             attrs=demo.attrs, units={k: v for k, v in demo.units.items() if k in names or k == "t"})

    def load(self, rng: Any = None, base_dir: str | os.PathLike[str] | None = None) -> list[Demonstration]:
        demos = [self._one(f) for f in self.files(base_dir)]
        seen: dict[str, int] = {}
        for i, d in enumerate(demos):
            if d.name in seen:
                raise DataError(f"two files give the demonstration name {d.name!r} "
                                f"(files {seen[d.name] + 1} and {i + 1}); rename one")
            seen[d.name] = i
        return demos
