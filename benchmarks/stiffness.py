"""Constant vs variance-scheduled admittance stiffness on the door task (docs/tiago.md).

    python benchmarks/stiffness.py [--task tasks/door-stiffness.yaml] [--out runs/stiffness-benchmark]

Learns the task's policy once (acquire, hold-out split, DTW, GP, as ``lfdkit run``), then executes
``pybullet_tiago`` twice on the same policy: with ``stiffness.mode: constant`` (the admittance's
k_max) and with the task's variance schedule. Prints one JSON line: per mode the peak and
integrated interaction force (worst door), the final angle error (worst door), the end-effector
tracking RMSE (worst door), and the ratios variance / constant. Writes ``stiffness.png`` (force and
stiffness over the phase for both modes, first door, with the variance band of the schedule) and
``stiffness.json`` into ``--out``. The simulation is deterministic, so no repeats are needed for the
figures (the wall times are not reported as results).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _learn(task_path: Path, out: Path):
    """(policy, execution context, task) after the pipeline's learn stage (as ``lfdkit run``)."""
    from lfdkit import pipeline
    from lfdkit.report.progress import StageProgress
    from lfdkit.runcontext import RunContext
    from lfdkit.runfolder import RunFolder
    from lfdkit.spec.validate import load_task_file

    task = load_task_file(task_path)
    folder = RunFolder(out, task.name, allow_existing=True)
    folder.task = task.name
    ctx = RunContext(task=task, out_dir=out, rng=np.random.default_rng(task.seed), progress=StageProgress(False),
                     seed=int(task.seed), executor=None)
    return task, folder, ctx, pipeline


def _summary(metrics: dict, results) -> dict:
    return {
        "peak_force_n": metrics["peak_force_n"],
        "force_integral_n_s": metrics["force_integral_n_s"],
        "angle_error_deg": metrics["door_error_deg_max"],
        "door_angle_deg_per_radius": metrics["door_angle_deg_per_radius"],
        "ee_tracking_rmse_m": metrics["ee_tracking_rmse_m"],
        "peak_force_n_per_radius": [r.peak_force_n for r in results],
        "force_integral_n_s_per_radius": metrics["force_integral_n_s_per_radius"],
        "ee_tracking_rmse_m_per_radius": metrics["ee_tracking_rmse_m_per_radius"],
        "joint_limit_violations": metrics["joint_limit_violations"],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", type=Path, default=ROOT / "tasks" / "door-stiffness.yaml")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "stiffness-benchmark")
    args = ap.parse_args(argv)
    from lfdkit_tiago.spec import TiagoBackendSpec
    from lfdkit_tiago.stiffness_plot import plot_stiffness_runs

    task, folder, ctx, pipeline = _learn(args.task, args.out)
    if task.execute is None or task.execute.type != "pybullet_tiago" or task.execute.stiffness.mode != "variance":
        print(f"{args.task}: needs an execute section of type pybullet_tiago with stiffness.mode: variance",
              file=sys.stderr)
        return 2
    runs: dict[str, tuple[dict, list]] = {}
    with folder.session():
        pipeline._acquire(ctx)
        pipeline._split_holdout(ctx)
        pipeline._align(ctx)
        pipeline._prepare_out(ctx, folder)
        pipeline._learn(ctx)
        cfg = task.execute.model_dump()
        ec = ctx.execution_context()
        # no files: the two runs would write the same plot names; only this script's plot is written
        context = {"outputs": ec.outputs, "attributes": ec.attributes}
        for mode in ("constant", "variance"):
            spec = TiagoBackendSpec(**{**cfg, "stiffness": {**cfg["stiffness"], "mode": mode}, "frames": 0})
            backend = spec.build()
            metrics = backend.execute(ctx.policy, context)
            runs[mode] = (metrics, backend.last_results)
    out = {mode: _summary(m, r) for mode, (m, r) in runs.items()}
    c, v = out["constant"], out["variance"]
    out["ratio_variance_over_constant"] = {
        k: (v[k] / c[k] if c[k] else float("nan"))
        for k in ("peak_force_n", "force_integral_n_s", "angle_error_deg", "ee_tracking_rmse_m")}
    out["variance_not_worse_in_angle"] = bool(v["angle_error_deg"] <= c["angle_error_deg"] + 1e-9)
    out["task"] = str(args.task)
    args.out.mkdir(parents=True, exist_ok=True)
    plot_stiffness_runs(args.out / "stiffness.png", runs["constant"][1][0], runs["variance"][1][0])
    (args.out / "stiffness.json").write_text(json.dumps(out, indent=1))
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
