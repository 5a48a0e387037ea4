"""Active learning from demonstration on the synthetic door teacher: suggestions vs random.

Start from two radii (0.45 and 0.85 m, two demonstrations each); then add one demonstration at
a time at a radius from the candidates 0.35, 0.40, ..., 0.95 m, chosen either by ``lfdkit
suggest``'s ranking (:func:`lfdkit.suggest.rank`: the highest expected reduction of the
integrated predictive variance over the candidate radii) or uniformly at random. After each
addition the policy of tasks/door-active.yaml (phase x radius, product of SE kernels,
hyperparameters re-optimised) is refitted and scored by its MSPE on held-out demonstrations
(one fresh demonstration at every candidate radius, drawn with another seed). The *full
design* is one demonstration at every candidate radius plus the start set; a strategy
"reaches" it when its held-out MSPE is at most the full design's.

Each seed draws its own teacher noise (demonstrations) and its own random choices; both
strategies see the same demonstrations at a radius for the same seed. The phase of a
demonstration is t / t_end (no alignment), 40 samples each, as the task file resamples.

    python benchmarks/active_learning.py [--seeds 20] [--steps 8]

Prints one JSON line: per strategy the median and quartiles of the MSPE after each addition
over the seeds, and the number of demonstrations needed to reach the full design.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

CANDIDATES = [round(0.35 + 0.05 * k, 2) for k in range(13)]
START = [0.45, 0.85]
OUTPUTS = ["x", "z", "theta"]


def demo(radius: float, seed: int, k: int, samples: int = 40):
    from lfdkit.data.synthetic_door import DoorTeacher

    teacher = DoorTeacher(radii=(radius,), samples=200)
    rng = np.random.default_rng([seed, int(round(radius * 1000)), k])
    d = teacher.demonstrate(radius, rng, f"r{radius}-{k}", k)
    idx = np.linspace(0, len(d.t) - 1, samples).round().astype(int)
    return d, idx


def design(demos) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    X, Y, g = [], [], []
    for i, (d, idx) in enumerate(demos):
        s = (d.t - d.t[0]) / (d.t[-1] - d.t[0])
        X.append(np.column_stack([s[idx], np.full(len(idx), d.attrs["radius"])]))
        Y.append(np.column_stack([d[o][idx] for o in OUTPUTS]))
        g.append(np.full(len(idx), i))
    return np.vstack(X), np.vstack(Y), np.concatenate(g)


def fit(demos, seed: int):
    import lfdkit
    from lfdkit.inputs import InputSchema, Variable

    policy = lfdkit.build("policy", {"type": "gp", "noise": 0.001, "restarts": 2, "seed": seed, "kernel": {
        "type": "product", "kernels": [{"type": "se", "lengthscale": 0.2, "active_dims": [0], "bounds": {"lengthscale": [0.05, 5.0]}},
                                       {"type": "se", "lengthscale": 0.3, "active_dims": [1], "bounds": {"lengthscale": [0.1, 10.0]}}]}})
    X, Y, _ = design(demos)
    policy.fit(X, Y)
    policy.input_schema = InputSchema([Variable("phase"), Variable("radius")])
    return policy


def mspe(policy, test) -> float:
    X, Y, _ = design(test)
    pred = policy.predict(X)
    return float(np.mean(((Y - pred.mean) / Y.std(axis=0)) ** 2))  # standardised per output


def run_seed(seed: int, steps: int) -> dict:
    from lfdkit.suggest import rank

    test = [demo(r, 10_000 + seed, 0, samples=100) for r in CANDIDATES]
    start = [demo(r, seed, k) for r in START for k in range(2)]
    counts = {r: 2 for r in START}
    full = fit(start + [demo(r, seed, counts.get(r, 0)) for r in CANDIDATES], seed)
    out = {"full": mspe(full, test)}
    rng = np.random.default_rng([seed, 7])
    for strategy in ("suggest", "random"):
        demos = list(start)
        n_at = dict(counts)
        policy = fit(demos, seed)
        curve = [mspe(policy, test)]
        chosen = []
        for _ in range(steps):
            if strategy == "suggest":
                rows = rank(policy, "radius", CANDIDATES, CANDIDATES, {}, samples=40, grid=30)
                r = float(rows[0]["value"])
            else:
                r = float(rng.choice(CANDIDATES))
            k = n_at.get(r, 0)
            n_at[r] = k + 1
            demos.append(demo(r, seed, k))
            chosen.append(r)
            policy = fit(demos, seed)
            curve.append(mspe(policy, test))
        out[strategy] = {"mspe": curve, "chosen": chosen}
    return out


def main() -> None:
    import torch

    torch.set_num_threads(1)
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--steps", type=int, default=8)
    args = ap.parse_args()
    t0 = time.perf_counter()
    runs = [run_seed(s, args.steps) for s in range(args.seeds)]
    summary: dict = {"benchmark": "active_learning_door", "seeds": args.seeds, "steps": args.steps,
                     "start_demonstrations": 2 * len(START), "candidates": CANDIDATES,
                     "full_design_mspe_median": float(np.median([r["full"] for r in runs]))}
    for strategy in ("suggest", "random"):
        curves = np.array([r[strategy]["mspe"] for r in runs])  # (seeds, steps + 1)
        reach = []
        for r, c in zip(runs, curves):
            hit = np.flatnonzero(c <= r["full"])
            reach.append(int(hit[0]) if hit.size else None)
        reached = [x for x in reach if x is not None]
        summary[strategy] = {
            "mspe_median": np.median(curves, axis=0).round(5).tolist(),
            "mspe_q25": np.quantile(curves, 0.25, axis=0).round(5).tolist(),
            "mspe_q75": np.quantile(curves, 0.75, axis=0).round(5).tolist(),
            "added_to_reach_full_median": float(np.median(reached)) if len(reached) == len(reach) else None,
            "seeds_reaching_full": len(reached),
            "added_to_reach_full": reach,
            "first_choices": [r[strategy]["chosen"][:3] for r in runs[:3]],
        }
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
