"""Wall and CPU time of whole task files and of ``lfdkit validate`` (issue 13, point 4).

Each measurement runs lfdkit in a fresh subprocess (imports included, as a user runs it):

- ``validate``: ``lfdkit validate tasks/door.yaml`` (``--validate-repeats`` times; the median);
- ``run:<task>``: ``lfdkit run <task> --quiet --out <tmp>`` for each ``--tasks`` entry, once
  (they take minutes), and the task's metrics from its ``report.json``;
- ``--threads N`` sets ``OMP_NUM_THREADS`` / ``OPENBLAS_NUM_THREADS`` / ``MKL_NUM_THREADS`` for
  the runs (``0``: leave them as they are), to show what the thread pools cost on a shared machine;
- ``--profile DIR`` writes a cProfile file per run (``DIR/<task>.prof``; read it with
  ``python -m pstats``) and prints the 25 largest cumulative entries.

Targets (issue 13, Done when): validate <= 1 s wall, letters <= 60 s, door <= 45 s, with the
same figures (the metrics are printed for comparison with a previous run; ``--expect
KEY=VALUE`` fails the line's ``same_figures`` when a metric printed to that many significant
digits differs).

The JSON line (last line printed) gives the wall seconds, the CPU seconds of the child (user +
system), the metrics, the machine's load average before and after and the number of CPUs. On a
shared machine the wall time follows the load: the CPU time is the steadier figure, and a
target must be re-measured on an idle machine before it is called met.

Run: ``python benchmarks/task_times.py [--tasks tasks/door.yaml tasks/letters.yaml] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TARGETS_S = {"validate": 1.0, "letters": 60.0, "door": 45.0}


def _timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int, str]:
    """(wall s, child CPU s, return code, last output lines) of one subprocess."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    tail = "\n".join((out.stdout + out.stderr).strip().splitlines()[-5:])
    return wall, cpu, out.returncode, tail


def _same(value: Any, expected: str) -> bool:
    """``value`` printed to the significant digits of ``expected`` equals it."""
    digits = len(expected.replace("-", "").replace(".", "").lstrip("0")) or 1
    return f"{float(value):.{digits}g}" == f"{float(expected):.{digits}g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", nargs="*", default=["tasks/door.yaml"], help="task files to run (none: validate only)")
    ap.add_argument("--validate-repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=0, help="thread-pool size for the runs (0: as set)")
    ap.add_argument("--profile", default=None, help="folder for one cProfile file per run")
    ap.add_argument("--expect", nargs="*", default=[], help="KEY=VALUE metrics that must be the same")
    args = ap.parse_args()

    env = dict(os.environ)
    if args.threads:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = str(args.threads)
    load_start = os.getloadavg()
    result: dict[str, Any] = {"benchmark": "task_times", "threads": args.threads or None}

    walls, cpus = [], []
    for _ in range(args.validate_repeats):
        wall, cpu, rc, tail = _timed([sys.executable, "-m", "lfdkit", "validate", "tasks/door.yaml"], env)
        if rc != 0:
            raise SystemExit(f"lfdkit validate failed:\n{tail}")
        walls.append(wall)
        cpus.append(cpu)
    result["validate"] = {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus), "all_wall_s": walls}

    expected = dict(e.split("=", 1) for e in args.expect)
    for task in args.tasks:
        name = Path(task).stem
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable]
            if args.profile:
                Path(args.profile).mkdir(parents=True, exist_ok=True)
                cmd += ["-m", "cProfile", "-o", str(Path(args.profile) / f"{name}.prof")]
            cmd += ["-m", "lfdkit", "run", task, "--quiet", "--out", str(Path(tmp) / "run")]
            wall, cpu, rc, tail = _timed(cmd, env)
            report = Path(tmp) / "run" / "report.json"
            metrics = json.loads(report.read_text())["metrics"] if report.exists() else {}
        scalars = {k: v for k, v in metrics.items() if isinstance(v, (int, float))}
        same = {k: _same(scalars[k], v) for k, v in expected.items() if k in scalars}
        result[f"run:{name}"] = {"wall_s": wall, "cpu_s": cpu, "returncode": rc, "metrics": scalars,
                                 "same_figures": same, "target_s": TARGETS_S.get(name)}
        print(f"{task}: {wall:.1f} s wall, {cpu:.1f} s CPU, exit {rc}", flush=True)
        if rc != 0:
            print(tail, flush=True)
        if args.profile:
            import pstats

            pstats.Stats(str(Path(args.profile) / f"{name}.prof")).sort_stats("cumulative").print_stats(25)
    result.update({"targets_s": TARGETS_S, "loadavg_start": load_start, "loadavg_end": os.getloadavg(),
                   "cpus": os.cpu_count(),
                   "note": "shared machine: wall times follow the load; re-measure on an idle machine"})
    print(json.dumps(result))


if __name__ == "__main__":
    main()
