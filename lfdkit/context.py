"""The narrow, typed inputs the pipeline hands to a component, and the one output API.

Plumbing only (no pydantic, no pluggy): a component gets what it needs, not the pipeline's
whole :class:`lfdkit.runcontext.RunContext` (task file, services and every stage's state).

- :class:`RunOutputs` is the only way anything (the plots, the policy writer, a backend) puts a
  file into the run folder. Every name is registered in the folder's marker *before* a byte is
  written (:meth:`RunOutputs.file` writes under a temporary name and moves it into place;
  :meth:`RunOutputs.claim` registers a name a component must write itself), so the marker and
  ``report.json``'s ``artifacts`` always list every file the run wrote, also when a write fails
  half-way (see :mod:`lfdkit.runfolder`).
- :class:`ExecutionContext` is what a robot backend gets (``backend.execute(policy, context)``,
  :class:`lfdkit.contracts.Backend`): the policy's input schema and output names, the
  demonstrations' common attributes (the task's constants, e.g. a door's target angle), the
  seed and random generator, the outputs and the progress line.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lfdkit.errors import LfdkitError
from lfdkit.inputs import InputSchema

if TYPE_CHECKING:  # pragma: no cover
    from lfdkit.data.demonstration import AttrValue, Dataset
    from lfdkit.runfolder import RunFolder


class Progress(Protocol):
    """Where a component reports progress: one short line of text at a time."""

    def note(self, text: str) -> None: ...


class RunOutputs:
    """The outputs of one run: register a name, then write it.

    Inside a run (``folder``: the prepared :class:`~lfdkit.runfolder.RunFolder`) every name is
    recorded in the folder's marker before it is written; outside a run (``directory``: a plain
    folder, e.g. a backend tested on its own) names are collected in :attr:`names` the same way
    and files are still written atomically. Names are relative to the folder: a top-level
    file (``"plot.png"``), a folder (``"frames/"``) or a file inside a claimed folder."""

    def __init__(self, folder: RunFolder | None = None, directory: str | Path | None = None,
                 names: list[str] | None = None):
        if folder is None and directory is None:
            raise ValueError("RunOutputs needs a run folder or a directory")
        self._folder = folder
        self.path = Path(folder.path if folder is not None else directory)  # type: ignore[arg-type, union-attr]
        #: every output of this run, in the order claimed (the run folder's own list in a run)
        self.names: list[str] = folder.artifacts if folder is not None else (names if names is not None else [])

    def claim(self, name: str) -> Path:
        """Register ``name`` as an output before the caller writes it at the returned path
        (``self.path / name``). Refused (:class:`LfdkitError`) when that name exists and is
        not this run's. Prefer :meth:`file`, which also writes atomically."""
        if self._folder is not None:
            self._folder.register(name)
        else:
            _check_relative(name)
            if name not in self.names:
                self.names.append(name)
        return self.path / name.rstrip("/")

    @contextmanager
    def file(self, name: str) -> Iterator[Path]:
        """A path to write the top-level output file ``name`` to: a fresh temporary file
        (its name ends with ``name``, so a writer choosing its format by suffix still works),
        registered first and moved to ``name`` only when the block ends without an error."""
        if self._folder is not None:
            with self._folder.output_file(name) as path:
                yield path
            return
        if len(Path(name).parts) != 1:
            raise LfdkitError(f"{name}: outputs written through RunOutputs.file are top-level names")
        final = self.claim(name)
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".lfdkit-tmp-{os.getpid()}-{name}")
        try:
            yield tmp
            os.replace(tmp, final)
        finally:
            if tmp.exists():
                tmp.unlink()

    @contextmanager
    def folder(self, name: str) -> Iterator[Path]:
        """A fresh folder to write the top-level output folder ``name`` into, registered first and
        moved into place only when the block ends without an error."""
        if self._folder is not None:
            with self._folder.output_dir(name) as path:
                yield path
            return
        final = self.claim(name.rstrip("/") + "/")
        tmp = final.with_name(f".lfdkit-tmp-{os.getpid()}-{final.name}")
        tmp.mkdir(parents=True)
        try:
            yield tmp
            tmp.rename(final)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp)

    def copy_in(self, source: str | Path, name: str | None = None) -> str:
        """Copy the file ``source`` (written by a component elsewhere, e.g. in a scratch folder)
        into the run as ``name`` (default: its file name), through :meth:`file`."""
        target = name or Path(source).name
        with self.file(target) as path:
            shutil.copyfile(source, path)
        return target


def _check_relative(name: str) -> None:
    parts = Path(name).parts
    if not parts or Path(name).is_absolute() or ".." in parts:
        raise LfdkitError(f"{name!r} is not a name an output may have (relative, inside the folder)")


@dataclass(frozen=True)
class ExecutionContext:
    """What a backend gets to execute a policy (:class:`lfdkit.contracts.Backend`).

    Attributes:
        inputs: the policy's input schema (columns of the ``X`` it predicts at).
        outputs: the policy's output names, the columns of its ``predict(X).mean`` (``m``).
        attributes: the attributes every demonstration learnt from shares, name -> value (units
            in the demonstrations' ``units``): the task's constants, e.g. ``target_angle`` (rad)
            of ``synthetic_door``. The declared route for what a backend needs to know about the
            task; a backend never reads another component's settings.
        seed: the run's seed (``task.seed`` or ``--seed``).
        rng: the run's random generator (shared with the stages after execute).
        files: where the backend writes its files (:class:`RunOutputs`: registered first).
        progress: one line of progress at a time (``note(text)``), or None.
        base_dir: the task file's folder, which relative paths in the backend's own settings
            (e.g. a recording to replay) are resolved against; None outside a task file.
    """

    inputs: InputSchema
    outputs: tuple[str, ...]
    files: RunOutputs
    attributes: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    seed: int = 0
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    progress: Progress | None = None
    base_dir: Path | None = None

    @property
    def out_dir(self) -> Path:
        """The run folder (read-only use: write through :attr:`files`)."""
        return self.files.path


def common_attributes(data: Dataset | None) -> Mapping[str, AttrValue]:
    """The attributes with one value in every demonstration of ``data`` (name -> value), read-only."""
    demos = list(data or [])
    if not demos:
        return MappingProxyType({})
    shared = {k: v for k, v in demos[0].attrs.items()
              if all(k in d.attrs and d.attrs[k] == v for d in demos[1:])}
    return MappingProxyType(shared)
