"""The ``tablet`` interface: demonstrations saved by the capture page, read from folders."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lfdkit.plugin import DataError, Dataset, Demonstration, read_npz

from lfdkit_tablet.capture import SOURCE


@dataclass(frozen=True)
class TabletSource:
    """Every ``*.npz`` demonstration in ``folders`` (written by ``lfdkit record tablet``).

    Relative folders are resolved against ``base_dir`` (the task file's folder). Files are read
    folder by folder in name order; files whose name starts with ``.`` (a save in progress) are
    skipped. With several folders, names are ``<folder>/<file stem>``.
    """

    folders: tuple[str, ...]
    resample: int | None = None

    def load(self, rng: np.random.Generator | None = None,
             base_dir: str | os.PathLike[str] | None = None) -> list[Demonstration]:
        """The demonstrations; ``DataError`` for a missing or empty folder or a foreign file."""
        demos: list[Demonstration] = []
        for folder_text in self.folders:
            folder = Path(folder_text)
            if not folder.is_absolute() and base_dir is not None:
                folder = Path(base_dir) / folder
            if not folder.is_dir():
                raise DataError(f"{folder}: no such folder of tablet recordings "
                                f"(record some with: lfdkit record tablet --out {folder_text})")
            files = sorted(p for p in folder.glob("*.npz") if not p.name.startswith("."))
            if not files:
                raise DataError(f"{folder}: no recorded demonstrations (*.npz) in it")
            for path in files:
                demo = read_npz(path)
                if demo.attrs.get("source") != SOURCE:
                    raise DataError(f"{path}: not a tablet recording (its 'source' attribute is "
                                    f"{demo.attrs.get('source')!r}, not {SOURCE!r}); use `type: files` for it")
                name = f"{folder.name}/{path.stem}" if len(self.folders) > 1 else path.stem
                demos.append(demo.replace(name=name))
        if self.resample is not None:
            demos = list(Dataset(demos).resample(self.resample))
        return demos
