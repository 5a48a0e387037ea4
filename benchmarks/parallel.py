"""Parallel evaluation: the LASA protocol serial vs ``--jobs 2`` (lfdkit.executors).

Protocols (``--protocol``):

- ``6x7`` (default): the 6 shapes x 7 folds protocol of ``benchmarks/lasa_comparison.py``:
  for each of GShape, JShape, NShape, Sshape, WShape, Angle and each of its 7 demonstrations,
  train on the other 6 of that shape (each cut to 100 samples, ``resample: 100``) and test on
  all 1000 samples of the held-out one; run as one task with 42 named splits
  (``evaluate.protocol: train_test``, ``splits``), the policy of ``tasks/handwriting.yaml``
  (Matern 5/2 GP over the phase, hyperparameters optimised with 2 restarts).
- ``handwriting``: ``tasks/handwriting.yaml`` itself (GShape, leave-one-demonstration-out: 7 folds).

Each repeat runs the task serially (in this process, one torch thread, as ``lfdkit run``
does by default) and with ``--jobs 2`` (two local worker processes, one thread each; the
worker start is inside the timing), in alternating order. Reported: medians of the wall time
of the whole run and of its ``evaluate`` stage (the protocol: what ``--jobs`` parallelises),
their ratios serial / parallel, the CPU seconds of each run (its workers included) and the
cores the parallel run got (CPU / wall), whether the metrics of every parallel run equal the
serial ones to the bit, and the load average before and after. The machine may be shared: a
ratio is only meaningful measured on an otherwise idle machine with at least 2 free cores (with
the kernel's autogroup scheduling, a session's processes share one slice of a busy machine, so
two workers get no more CPU than one there).

Run: ``python benchmarks/parallel.py [--protocol 6x7|handwriting] [--repeats 3] [--shapes GShape ...]``.
Ends with one JSON line.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small matrices; the serial run uses one thread, as the workers

import argparse
import json
import resource
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

SHAPES = ("GShape", "JShape", "NShape", "Sshape", "WShape", "Angle")
ROOT = Path(__file__).resolve().parent.parent


def six_by_seven(shapes: tuple[str, ...]) -> dict[str, Any]:
    """The 6 x 7 protocol as a task mapping: one named split per (shape, held-out demonstration)."""
    splits = {f"{shape}-{i}": {"train": {"shape": [shape], "demo": [j for j in range(7) if j != i]},
                               "test": {"shape": [shape], "demo": [i]}}
              for shape in shapes for i in range(7)}
    return {
        "name": "lasa-6x7", "seed": 0,
        "demonstrations": {"type": "lasa", "shapes": list(shapes), "demos": "all"},
        "inputs": [{"name": "phase", "type": "real"}], "outputs": ["x", "y"], "resample": 100,
        "policy": {"type": "gp", "kernel": {"type": "matern", "nu": 2.5, "lengthscale": 0.2, "variance": 1.0},
                   "noise": 0.01, "optimize": True, "restarts": 2},
        "evaluate": {"protocol": "train_test", "metrics": ["rmse", "nlpd", "coverage95"], "splits": splits},
        "report": {"plots": False},
    }


def load(protocol: str, shapes: tuple[str, ...]) -> Any:
    from lfdkit.spec.task import TaskSpec
    from lfdkit.spec.validate import load_task_file

    if protocol == "handwriting":
        task = load_task_file(ROOT / "tasks" / "handwriting.yaml")
        return task.model_copy(update={"report": task.report.model_copy(update={"plots": False})})
    task = TaskSpec.model_validate(six_by_seven(shapes))
    problems = task.check()
    if problems:
        raise SystemExit(f"benchmark task invalid: {problems}")
    return task


def _cpu_s() -> float:
    """CPU seconds (user + system) of this process and of its children that have ended (the
    forked workers, once the pool is closed)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_once(task: Any, jobs: int) -> tuple[float, float, float, dict[str, Any]]:
    """(wall s of the run, s of its evaluate stage, CPU s of the run and its workers, metrics)."""
    from lfdkit.executors import make_executor
    from lfdkit.pipeline import run_task

    with tempfile.TemporaryDirectory(prefix="lfdkit-bench-") as tmp:
        executor = make_executor(jobs)
        cpu, start = _cpu_s(), time.perf_counter()
        try:
            report = run_task(task, out=Path(tmp) / "run", progress=False, executor=executor)
        finally:
            executor.close()
        wall, cpu = time.perf_counter() - start, _cpu_s() - cpu
    return wall, float(report["timings_s"]["evaluate"]), cpu, report["metrics"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--protocol", choices=("6x7", "handwriting"), default="6x7")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--shapes", nargs="+", default=list(SHAPES), help="shapes of the 6x7 protocol")
    args = parser.parse_args()

    import torch

    torch.set_num_threads(1)  # lfdkit run's default (--threads / LFDKIT_THREADS)
    task = load(args.protocol, tuple(args.shapes))
    load_before = os.getloadavg()
    serial: list[tuple[float, float, float]] = []
    parallel: list[tuple[float, float, float]] = []
    identical = True
    reference = None
    for r in range(args.repeats):
        order = (1, args.jobs) if r % 2 == 0 else (args.jobs, 1)
        for jobs in order:
            wall, evaluate, cpu, metrics = run_once(task, jobs)
            (serial if jobs == 1 else parallel).append((wall, evaluate, cpu))
            if reference is None:
                reference = metrics
            identical = identical and metrics == reference
    load_after = os.getloadavg()
    s_wall = statistics.median(w for w, _, _ in serial)
    p_wall = statistics.median(w for w, _, _ in parallel)
    s_eval = statistics.median(e for _, e, _ in serial)
    p_eval = statistics.median(e for _, e, _ in parallel)
    n_folds = len(task.evaluate.splits) or len((reference or {}).get("rmse_per_fold", []))
    print(json.dumps({
        "benchmark": "parallel", "protocol": args.protocol, "folds": n_folds, "jobs": args.jobs,
        "repeats": args.repeats, "cpus": os.cpu_count(),
        "serial_run_s": round(s_wall, 3), "parallel_run_s": round(p_wall, 3),
        "speedup_run": round(s_wall / p_wall, 3),
        "serial_evaluate_s": round(s_eval, 3), "parallel_evaluate_s": round(p_eval, 3),
        "speedup_evaluate": round(s_eval / p_eval, 3),
        "metrics_identical": identical,
        # CPU seconds of the whole run, workers included: equal work means no parallel overhead;
        # cpu / wall is how many cores the run got (at most 1 serially, at most --jobs in parallel)
        "serial_cpu_s": round(statistics.median(c for _, _, c in serial), 3),
        "parallel_cpu_s": round(statistics.median(c for _, _, c in parallel), 3),
        "parallel_cores_used": round(statistics.median(c / w for w, _, c in parallel), 3),
        "load_before": [round(x, 2) for x in load_before], "load_after": [round(x, 2) for x in load_after],
        "all_serial_s": [[round(w, 2), round(e, 2), round(c, 2)] for w, e, c in serial],
        "all_parallel_s": [[round(w, 2), round(e, 2), round(c, 2)] for w, e, c in parallel],
    }))


if __name__ == "__main__":
    main()
