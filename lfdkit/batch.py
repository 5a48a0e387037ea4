"""Several task files in one ``lfdkit run`` (``lfdkit run A.yaml B.yaml --jobs N``): each whole
task is one job of an executor (:mod:`lfdkit.executors`), run serially inside its worker into
its own run folder."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class TaskJob:
    """One whole task file as a job (``lfdkit run A.yaml B.yaml --jobs N``): its path (for
    messages), validated task, run folder, seed override and ``allow_existing``."""

    path: str
    task: Any
    out: str
    seed: int | None = None
    allow_existing: bool = False


def run_task_job(job: TaskJob) -> dict[str, Any]:
    """Run the job's task into its own run folder (serially inside the worker); returns
    ``{"error": None | line, "status": exit status, "metrics": ...}`` (an lfdkit error is a
    result, not an exception, so that the other tasks still run)."""
    from lfdkit.errors import ComponentError, LfdkitError
    from lfdkit.pipeline import run_task

    try:
        report = run_task(job.task, out=job.out, seed=job.seed, progress=False, allow_existing=job.allow_existing)
    except LfdkitError as exc:
        return {"error": (str(exc).strip().splitlines() or [type(exc).__name__])[0],
                "status": 3 if isinstance(exc, ComponentError) else 2, "metrics": {}}
    return {"error": None, "status": 0, "metrics": report.get("metrics", {})}
