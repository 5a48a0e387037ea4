"""Demonstration sources: the runtime objects built by the ``interface`` specs.

Every source has ``load(rng, base_dir=None) -> list[Demonstration]``: ``rng`` is the task's
random generator (used by synthetic sources; recorded data ignores it) and ``base_dir`` the
folder relative file paths are resolved against (the pipeline passes the task file's folder;
default: the current directory).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.data.formats import Format, read_many

PathLike = str | os.PathLike[str]


def _thin(demos: Sequence[Demonstration], subsample: int, resample: int | None
          ) -> list[Demonstration]:
    ds = Dataset(demos)
    if resample is not None:
        ds = ds.resample(resample)
    elif subsample != 1:
        ds = ds.subsample(subsample)
    return list(ds)


@dataclass(frozen=True)
class LasaSource:
    """LASA handwriting demonstrations (see :func:`lfdkit.data.lasa.load_lasa`)."""

    shapes: tuple[str, ...] = ("GShape",)
    demos: tuple[int, ...] | None = None
    subsample: int = 1
    resample: int | None = None
    accelerations: bool = False

    def load(self, rng: np.random.Generator | None = None,
             base_dir: PathLike | None = None) -> list[Demonstration]:
        """The chosen demonstrations, shape by shape; ``rng`` and ``base_dir`` are unused."""
        from lfdkit.data.lasa import load_lasa

        return list(load_lasa(self.shapes, self.demos, self.subsample, self.resample,
                              self.accelerations))


@dataclass(frozen=True)
class FileSource:
    """Recorded demonstrations from lfdkit ``.npz`` / ``.csv`` files (``docs/data-format.md``)."""

    paths: tuple[str, ...]
    format: Format = "auto"
    subsample: int = 1
    resample: int | None = None

    def load(self, rng: np.random.Generator | None = None,
             base_dir: PathLike | None = None) -> list[Demonstration]:
        """Every file matching ``paths`` (globs; relative to ``base_dir``), pattern by pattern."""
        demos = read_many(self.paths, base_dir=Path(base_dir) if base_dir else None,
                          format=self.format)
        return _thin(demos, self.subsample, self.resample)


@dataclass(frozen=True)
class LettersSource:
    """The letters dataset of thesis 6.6.2 (see :func:`lfdkit.data.letters.load_letters`)."""

    letters: tuple[str, ...] = ("C", "G", "N", "S")
    sizes: tuple[int, ...] = (2, 3, 4, 5, 6)
    demos: tuple[int, ...] = (0, 1, 2, 3, 4)
    unit_height: float = 8.0
    subsample: int = 1
    resample: int | None = None

    def load(self, rng: np.random.Generator | None = None,
             base_dir: PathLike | None = None) -> list[Demonstration]:
        """Letter by letter, size by size, demo by demo; ``rng`` and ``base_dir`` are unused."""
        from lfdkit.data.letters import load_letters

        return list(load_letters(self.letters, self.sizes, self.demos, self.unit_height,
                                 self.subsample, self.resample))


__all__ = ["FileSource", "LasaSource", "LettersSource"]
