"""lfdkit: robot learning from demonstration with Gaussian processes.

Public API::

    lfdkit.build(kind, mapping)      # any registered component from a task-file mapping
    lfdkit.load_task(path)           # a validated task (raises SpecError with FILE:LINE:COL)
    lfdkit.run(task, out=DIR)        # the whole pipeline; returns the report dict
    lfdkit.load_policy(DIR/"policy") # a saved policy
    lfdkit.hookimpl                  # decorator for plugin hook implementations
"""

from __future__ import annotations

import os as _os
import sys as _sys


def _early_interrupt(signum: int, frame: object) -> None:  # replaced by lfdkit.cli.main
    _os.write(2, b"lfdkit: interrupted\n")
    _os._exit(130)


def _started_as_cli() -> bool:
    """Whether this process is the ``lfdkit`` command (console script or ``python -m lfdkit``)."""
    argv = list(getattr(_sys, "orig_argv", ()))
    if "-m" in argv[:-1] and argv[argv.index("-m") + 1] == "lfdkit":
        return True
    return bool(_sys.argv) and _os.path.basename(_sys.argv[0]).split(".")[0] in ("lfdkit", "lfdkit-script")


if _started_as_cli():  # an interrupt while the CLI imports: "interrupted", 130, no traceback (cli.py)
    import signal as _signal

    for _name in ("SIGINT", "SIGTERM"):
        _signal.signal(getattr(_signal, _name), _early_interrupt)

from typing import TYPE_CHECKING, Any  # noqa: E402

__version__ = "0.1.0"

if TYPE_CHECKING:  # pragma: no cover
    from pathlib import Path

    from lfdkit.spec.task import TaskSpec


def build(kind: str, mapping: Any) -> Any:
    """Build a registered component of ``kind`` from the mapping a task file would hold.

    >>> k = build("kernel", {"type": "se", "lengthscale": 0.5, "variance": 2.0})
    """
    from lfdkit.spec.validate import validate_component

    return validate_component(kind, mapping).build()


def load_task(path: str | Path) -> TaskSpec:
    """Load and validate a task file; raises :class:`lfdkit.errors.SpecError`."""
    from lfdkit.spec.validate import load_task_file

    return load_task_file(path)


def run(task: TaskSpec | str | Path, out: str | Path | None = None, seed: int | None = None,
        progress: bool = False, allow_existing: bool = False) -> dict[str, Any]:
    """Run a task (a :class:`TaskSpec` or a path) and return its report; writes into ``out``
    (new, empty or an lfdkit run folder; ``allow_existing``: also a folder with other files, of
    which lfdkit deletes and replaces none; see :mod:`lfdkit.runfolder`)."""
    from lfdkit.pipeline import run_task

    if not hasattr(task, "policy"):
        task = load_task(task)  # type: ignore[arg-type]
    return run_task(task, out=out, seed=seed, progress=progress,  # type: ignore[arg-type]
                    allow_existing=allow_existing)


def load_policy(path: str | Path) -> Any:
    """Load a policy saved by ``policy.save(path)`` (JSON + ``.npz``, no pickle), with its input
    schema (``inputs.json``) when it was saved with one."""
    from lfdkit.persist import load_policy as _load

    return _load(path)


def __getattr__(name: str) -> Any:
    """``lfdkit.hookimpl`` (defined in :mod:`lfdkit.hookspecs`), resolved on first use: importing
    a numerics module (``lfdkit.gp``, ...) imports this package, which must not load pluggy
    (the layering, tests/core/test_layers.py)."""
    if name == "hookimpl":
        from lfdkit.hookspecs import hookimpl

        return hookimpl
    raise AttributeError(f"module 'lfdkit' has no attribute {name!r}")


__all__ = ["__version__", "build", "hookimpl", "load_policy", "load_task", "run"]
