"""Orientation outputs: four independent quaternion channels vs the tangent space (docs/orientation.md).

On ``tasks/orientation.yaml`` (seven pouring demonstrations, lfdkit.data.pouring), leave one
demonstration out at a time and predict every recorded sample of it:

- ``independent``: the same task with outputs ``[x, z, qx, qy, qz, qw]`` (the four quaternion
  channels learnt as independent GP outputs, as before ``orientation_outputs``); the predicted
  quaternion is normalised before its angle error is measured;
- ``tangent``: the task as written (``orientation_outputs``: tangent coordinates at the Karcher
  mean of the training demonstrations of the fold, mapped back with the exponential map,
  :func:`lfdkit.data.orientation.OrientationFrame.rotations`).

Reported: the range of the predicted quaternion norms and ``max | |q| - 1 |``, and the geodesic
angle error (deg) between predicted and recorded rotations (mean, median, 95th percentile, max
over all held-out samples). Same policy spec, same folds, same test samples for both.

    python benchmarks/orientation.py [--task tasks/orientation.yaml]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import lfdkit
from lfdkit.data.demonstration import Dataset
from lfdkit.data.orientation import _quaternions
from lfdkit.lie import so3
from lfdkit.pipeline import RunContext
from lfdkit.report.progress import StageProgress

REPO = Path(__file__).resolve().parents[1]


def _context(task: lfdkit.TaskSpec) -> RunContext:  # type: ignore[name-defined]
    return RunContext(task=task, out_dir=Path("/nonexistent"), rng=np.random.default_rng(task.seed),
                      progress=StageProgress(False), seed=task.seed)


def _angle(q_pred: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    return np.degrees(so3.geodesic_distance(so3.quat_to_axis_angle(q_pred), so3.quat_to_axis_angle(q_true)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default=str(REPO / "tasks" / "orientation.yaml"))
    args = parser.parse_args()
    task = lfdkit.load_task(args.task)
    (decl,) = task.orientation_outputs
    others = [o for o in task.outputs if not o.startswith(decl.name + "_t")]
    baseline = task.model_copy(update={"outputs": others + list(decl.quaternion), "orientation_outputs": []})
    ctx_t, ctx_b = _context(task), _context(baseline)
    data = Dataset(ctx_t.call(task.demonstrations.build().load, rng=ctx_t.rng, base_dir=task.base_dir))
    results: dict[str, dict[str, list[np.ndarray]]] = {"independent": {"norm": [], "angle": []},
                                                       "tangent": {"norm": [], "angle": []}}
    start = time.perf_counter()
    for test, train in data.leave_one_out():
        truth = _quaternions(test, decl)
        # independent quaternion channels
        policy = ctx_b.fit_policy(train)
        X, _ = ctx_b.test_design(Dataset([test]), None, policy)
        q = policy.predict(X).mean[:, [baseline.outputs.index(c) for c in decl.quaternion]]
        results["independent"]["norm"].append(np.linalg.norm(q, axis=1))
        results["independent"]["angle"].append(_angle(q, truth))
        # tangent space at the fold's reference
        policy = ctx_t.fit_policy(train)
        X, _ = ctx_t.test_design(Dataset([test]), None, policy)
        pred = policy.predict(X)
        rot = policy.orientation_frame.rotations(pred.mean, pred.var)[decl.name]
        results["tangent"]["norm"].append(np.linalg.norm(rot.quaternion, axis=1))
        results["tangent"]["angle"].append(_angle(rot.quaternion, truth))
        print(f"  fold {test.name}: independent {np.mean(results['independent']['angle'][-1]):.3f} deg, "
              f"tangent {np.mean(results['tangent']['angle'][-1]):.3f} deg", flush=True)
    print(f"{len(data)} folds, {sum(len(d) for d in data)} held-out samples, {time.perf_counter() - start:.0f} s")
    print(f"{'approach':12s} {'norm min':>12s} {'norm max':>12s} {'max|n-1|':>10s} "
          f"{'mean deg':>9s} {'median':>8s} {'p95':>8s} {'max':>8s}")
    summary = {}
    for name, r in results.items():
        n, a = np.concatenate(r["norm"]), np.concatenate(r["angle"])
        print(f"{name:12s} {n.min():12.9f} {n.max():12.9f} {np.abs(n - 1).max():10.2e} {a.mean():9.4f} "
              f"{np.median(a):8.4f} {np.percentile(a, 95):8.4f} {a.max():8.4f}")
        summary[name] = {"norm_min": float(n.min()), "norm_max": float(n.max()), "max_norm_error": float(np.abs(n - 1).max()),
                         "angle_deg_mean": float(a.mean()), "angle_deg_median": float(np.median(a)),
                         "angle_deg_p95": float(np.percentile(a, 95)), "angle_deg_max": float(a.max()),
                         "angle_deg_mean_per_fold": [float(np.mean(f)) for f in r["angle"]]}
    print(json.dumps({"benchmark": "orientation", "task": args.task, "folds": data.names, **summary}))


if __name__ == "__main__":
    main()
