"""Time per control tick of TIAGo's whole-body controller over 1000 ticks of the door task.

The states (and end-effector targets) of every tick of one door-opening run (PyBullet,
headless, door radius 0.55 m, 240 Hz) are recorded and replayed through each method:

* ``cascade5``: the 5-level hierarchical QP cascade of thesis 5.16-5.19 / Algorithm 2
  (joint limits > self-collision > 6-DoF end-effector pose > torso > elbow), cvxpy
  formulation canonicalised once, Clarabel solvers updated in place (lfdkit's fast path),
  a level whose unconstrained optimum is feasible, or whose last-tick point / active set is
  certified optimal, skips Clarabel (exact); ``cascade5_methods`` counts how levels were solved;
* ``cascade5_no_shortcut``: the same, always calling Clarabel (then polishing its answer);
* ``cascade5_cvxpy``: the same cascade solved level by level through cvxpy's
  ``Problem.solve(solver=CLARABEL)`` (on every 10th tick: it is slow);
* ``nullspace``: the closed-form null-space projection (5.13)-(5.14) of the three
  equality tasks, velocities clipped to the limit box;
* ``weighted_qp``: one QP, weights 1e4 / 1e2 / 1 on the pose / torso / elbow tasks,
  limits and collisions hard.

The robot itself is driven by the door task's own 6-level cascade (its pose level is
split into position+tilt and yaw, see docs/tiago.md); ``door_tick`` is that whole tick
(sensing + kinematics + cascade), with the TCP Jacobian from pytorch-kinematics, and
``door_tick_pybullet_kinematics`` the same run with PyBullet's (equal to 1e-6).

``exactness``: strict priority of the cascade on 200 random equality-only hierarchies
(2-4 levels of 1-4 rows on 8 joints) against the closed form (5.10)-(5.13) with exact
pseudo-inverses (relative error of qdot), the residual of a feasible level-2 task under a
level-1 task (4 + 3 rows, joint limits on top) and the largest row violation of a feasible
level-1 inequality task with a task pulling across it.

Ends with one JSON line of figures (milliseconds).

    python benchmarks/wbc.py [--ticks 1000]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins" / "lfdkit-tiago" / "src"))

from lfdkit_tiago.door import DoorParams  # noqa: E402
from lfdkit_tiago.door_task import AnalyticDoorPolicy, DoorRunConfig, run_door  # noqa: E402
from lfdkit_tiago.kinematics import N_DOF  # noqa: E402
from lfdkit_tiago.wbc.baselines import WeightedQP, nullspace_projection  # noqa: E402
from lfdkit_tiago.wbc.cascade import HierarchicalQP  # noqa: E402
from lfdkit_tiago.wbc.tasks import JointLimitTask, PoseTask, TaskRows, WbcState  # noqa: E402


class _Rows:
    """A task with fixed rows J qdot = xd, A qdot <= b on n joints."""

    def __init__(self, name: str, n: int, J=None, xd=None, A=None, b=None) -> None:
        self.name = name
        self.J, self.xd = (np.zeros((0, n)), np.zeros(0)) if J is None else (np.atleast_2d(J), np.atleast_1d(xd))
        self.A, self.b = (np.zeros((0, n)), np.zeros(0)) if A is None else (np.atleast_2d(A), np.atleast_1d(b))
        self.n_eq, self.n_ineq = self.J.shape[0], self.A.shape[0]

    def rows(self, state) -> TaskRows:
        return TaskRows(self.J, self.xd, self.A, self.b)


def _pinv(M: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    keep = s > tol
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def exactness(n: int = 8, trials: int = 200) -> dict[str, float]:
    """Cascade vs the closed form (5.13) and feasibility of feasible tasks (see the module docstring)."""
    rel, res2, viol1 = [], [], []
    state = WbcState(q=np.zeros(n))
    box = JointLimitTask(-1e3 * np.ones(n), 1e3 * np.ones(n), 1e3 * np.ones(n))
    for seed in range(trials):
        rng = np.random.default_rng(seed)
        tasks = [_Rows(f"t{i}", n, rng.normal(size=(m, n)), rng.normal(size=m))
                 for i, m in enumerate(rng.integers(1, 5, size=rng.integers(2, 5)))]
        ref, JA, Np = np.zeros(n), np.zeros((0, n)), np.eye(n)
        for t in tasks:  # (5.10)-(5.13)
            ref = ref + _pinv(t.J @ Np) @ (t.xd - t.J @ ref)
            JA = np.vstack([JA, t.J])
            Np = np.eye(n) - _pinv(JA) @ JA
        qd = HierarchicalQP(n, [[t] for t in tasks]).solve(state).qdot
        rel.append(float(np.linalg.norm(qd - ref) / np.linalg.norm(ref)))
        a = _Rows("a", n, rng.normal(size=(4, n)), rng.normal(size=4))
        b = _Rows("b", n, rng.normal(size=(3, n)), rng.normal(size=3))
        out = HierarchicalQP(n, [[box], [a], [b]]).solve(state)
        res2.append(out.levels[2].eq_residual)
        A = rng.normal(size=(4, n))
        bb = A @ rng.normal(size=n) - 0.1 * np.abs(rng.normal(size=4))
        bb[0] = -abs(bb[0]) - 0.5  # excludes qdot = 0
        pull = _Rows("pull", n, rng.normal(size=(3, n)), rng.normal(size=3))
        qd1 = HierarchicalQP(n, [[_Rows("ineq", n, A=A, b=bb)], [pull]]).solve(state).qdot
        viol1.append(max(0.0, float(np.max(A @ qd1 - bb))))
    return {"eq_hierarchy_rel_err_median": float(f"{np.median(rel):.2e}"), "eq_hierarchy_rel_err_max": float(f"{max(rel):.2e}"),
            "feasible_level2_residual_max": float(f"{max(res2):.2e}"),
            "feasible_level1_violation_max": float(f"{max(viol1):.2e}"), "trials": trials}


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {"median_ms": round(float(np.median(a)), 3), "p95_ms": round(float(np.percentile(a, 95)), 3),
            "p10_ms": round(float(np.percentile(a, 10)), 3), "n": int(a.size)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ticks", type=int, default=1000)
    args = ap.parse_args()
    hz = 240.0
    duration = args.ticks / hz
    cfg = DoorRunConfig(door=DoorParams(radius=0.55), duration=0.85 * duration, settle=0.15 * duration + 0.01,
                        control_hz=hz, frames=0, stop_at_target=False)
    times: dict[str, list[float]] = {"cascade5": [], "cascade5_no_shortcut": [], "cascade5_cvxpy": [], "nullspace": [],
                                     "weighted_qp": []}
    ee_res: dict[str, list[float]] = {k: [] for k in times}
    recorded: list[tuple] = []
    holder: dict[str, object] = {}

    def on_tick(ctrl) -> None:  # record this tick's state and end-effector target
        holder["ctrl"] = ctrl
        recorded.append((ctrl.last_state, ctrl.pose.p_ref.copy(), ctrl.pose.R_ref.copy(), ctrl.pose.twist_ff.copy()))

    t0 = time.perf_counter()
    res = run_door(AnalyticDoorPolicy(0.55), cfg, None, on_tick=on_tick)
    wall = time.perf_counter() - t0
    ctrl = holder["ctrl"]
    pose = PoseTask(N_DOF, kp=ctrl.pose.kp, kr=ctrl.pose.kr)
    levels = [[ctrl.limits], [ctrl.collision], [pose], [ctrl.torso], [ctrl.elbow]]
    methods = {
        "cascade5": HierarchicalQP(N_DOF, levels).solve,
        "cascade5_no_shortcut": HierarchicalQP(N_DOF, levels, shortcut=False).solve,
        "cascade5_cvxpy": HierarchicalQP(N_DOF, levels, use_cvxpy_solve=True).solve,
        "weighted_qp": WeightedQP(N_DOF, [ctrl.limits, ctrl.collision], [(pose, 1e4), (ctrl.torso, 1e2), (ctrl.elbow, 1.0)]).solve,
    }

    def nullspace(st):
        lim = ctrl.limits.rows(st)
        return nullspace_projection([pose, ctrl.torso, ctrl.elbow], st, N_DOF, -lim.ineq_b[N_DOF:], lim.ineq_b[:N_DOF])

    methods["nullspace"] = nullspace
    how: dict[str, int] = {}
    # replay the recorded door states through each method (no simulation in between)
    for name, fn in methods.items():
        step = 10 if name == "cascade5_cvxpy" else 1
        for st, p_ref, R_ref, tw in recorded[::step]:
            pose.set_target(p_ref, R_ref, tw)
            rows = pose.rows(st)
            t1 = time.perf_counter()
            out = fn(st)
            times[name].append(1e3 * (time.perf_counter() - t1))
            qd = out.qdot if hasattr(out, "qdot") else out
            if name == "cascade5":
                for lv in out.levels:
                    how[lv.method] = how.get(lv.method, 0) + 1
            lim = ctrl.limits.rows(st)
            ee_res[name].append(float(np.linalg.norm(rows.eq_J[:5] @ qd - rows.eq_xd[:5])))  # position + tilt
            ee_res.setdefault(name + "_limit_violation", []).append(float(np.max(lim.ineq_A @ qd - lim.ineq_b)))
    out = {name: _stats(v) | {"ee_pos_tilt_residual_mean": round(float(np.mean(ee_res[name])), 5),
                              "max_limit_row_violation": round(max(0.0, float(np.max(ee_res[name + "_limit_violation"]))), 6)}
           for name, v in times.items()}
    out["cascade5_methods"] = how
    out["door_tick"] = _stats(list(res.tick_ms))
    # the same door run with PyBullet's TCP Jacobian instead of pytorch-kinematics in the tick
    res_pb = run_door(AnalyticDoorPolicy(0.55), DoorRunConfig(**{**cfg.__dict__, "kinematics": "pybullet"}), None)
    out["door_tick_pybullet_kinematics"] = _stats(list(res_pb.tick_ms))
    out["door_cascade6"] = _stats(list(res.cascade_ms))
    out["ticks"] = int(res.ticks)
    out["door_angle_deg"] = round(res.door_angle_deg, 2)
    out["exactness"] = exactness()
    out["loadavg_1min"] = round(os.getloadavg()[0], 2)
    out["cpus"] = os.cpu_count()
    out["wall_s"] = round(wall, 1)
    print(f"exactness: {out['exactness']}", file=sys.stderr)
    for name in times:
        print(f"{name:16s} median {out[name]['median_ms']:7.3f} ms  p95 {out[name]['p95_ms']:7.3f} ms  "
              f"EE pos+tilt residual {out[name]['ee_pos_tilt_residual_mean']:.2e}  "
              f"limit-row violation {out[name]['max_limit_row_violation']:.1e}", file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
