"""Active learning from demonstration on the synthetic door teacher: suggestions vs random.

Start from two radii (0.45 and 0.85 m, two demonstrations each); then add one demonstration at
a time at a radius from the candidates 0.35, 0.40, ..., 0.95 m, chosen either by ``lfdkit
suggest``'s ranking (:func:`lfdkit.suggest.rank`: the highest expected reduction of the
integrated predictive variance over the candidate radii, 40 phases per demonstration, 30
region phases per radius) or uniformly at random (with replacement). After each addition the
policy of tasks/door-active.yaml (phase x radius, product of SE kernels with the task file's
lengthscale bounds, hyperparameters re-optimised, 2 restarts) is refitted and scored by

- its held-out MSPE: the mean squared error of the predictive mean on held-out demonstrations
  (one fresh demonstration at every candidate radius, 100 samples each, drawn with teacher
  seed 10000 + seed, which no training demonstration uses), each output divided by the
  held-out outputs' standard deviation (x, z in m and theta in rad weigh alike);
- the mean latent predictive variance over the region (every candidate radius x 30 phases),
  on the same scale: what the suggestions try to reduce.

The *full design* is the start set plus one demonstration at every candidate radius (17
demonstrations); a strategy "reaches" it after the number of additions at which its held-out
MSPE is first at most the full design's (same seed).

Honesty of the comparison: for a seed, the k-th demonstration at a radius is the same draw
for both strategies (teacher seed ``[seed, radius, k]``) and for the full design; the random
choices have their own generator; the held-out set never enters a fit or a suggestion. The
phase of a demonstration is t / t_end (no alignment), 40 samples each, as the task resamples.

    python benchmarks/active_learning.py [--seeds 20] [--steps 8] [--jobs J]
        [--save runs.json] [--load runs.json] [--plot docs/img/active_learning.png]

``--floor`` adds the part of the held-out MSPE that no design removes (each held-out
demonstration predicted by the mean of 30 other demonstrations at its radius).

Prints one JSON line: per strategy the median and quartiles over the seeds of the MSPE and of
the region variance after each addition, and the additions needed to reach the full design.
``--save`` writes every seed's curves after each finished seed (a run cut short keeps them);
``--load`` summarises and plots saved curves without running.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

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


def region_variance(policy, scale: np.ndarray, grid: int = 30) -> float:
    """Mean latent predictive variance over the region of interest (every candidate radius x
    ``grid`` phases), divided per output by ``scale**2`` (m,) (the held-out outputs' variance,
    the same for both strategies of a seed, so outputs in m and rad weigh alike), averaged over
    outputs: what the suggestions try to reduce."""
    phase = np.linspace(0.0, 1.0, grid)
    XR = np.column_stack([np.tile(phase, len(CANDIDATES)), np.repeat(CANDIDATES, grid)])
    pred = policy.predict(XR)
    return float(np.mean(pred.latent_var / scale**2))


def run_seed(seed: int, steps: int) -> dict:
    """One seed: the full design's MSPE, and per strategy the MSPE and region variance after
    0, 1, ..., ``steps`` additions and the radii chosen."""
    import torch

    from lfdkit.suggest import rank

    torch.set_num_threads(1)
    test = [demo(r, 10_000 + seed, 0, samples=100) for r in CANDIDATES]  # held out: other seeds
    start = [demo(r, seed, k) for r in START for k in range(2)]
    counts = {r: 2 for r in START}
    scale = design(test)[1].std(axis=0)
    full = fit(start + [demo(r, seed, counts.get(r, 0)) for r in CANDIDATES], seed)
    out: dict = {"seed": seed, "full": mspe(full, test), "full_region_variance": region_variance(full, scale)}
    for strategy in ("suggest", "random"):
        rng = np.random.default_rng([seed, 7])  # the random choices (unused by suggest)
        demos = list(start)
        n_at = dict(counts)
        policy = fit(demos, seed)
        curve, ivar = [mspe(policy, test)], [region_variance(policy, scale)]
        chosen = []
        for _ in range(steps):
            if strategy == "suggest":
                rows = rank(policy, "radius", CANDIDATES, CANDIDATES, {}, samples=40, grid=30)
                r = float(rows[0]["value"])
            else:
                r = float(rng.choice(CANDIDATES))
            k = n_at.get(r, 0)
            n_at[r] = k + 1
            demos.append(demo(r, seed, k))  # the k-th demonstration at r: the same for both strategies
            chosen.append(r)
            policy = fit(demos, seed)
            curve.append(mspe(policy, test))
            ivar.append(region_variance(policy, scale))
        out[strategy] = {"mspe": curve, "region_variance": ivar, "chosen": chosen}
    return out


def floor_mspe(seed: int, many: int = 30) -> float:
    """The part of the held-out MSPE that no design removes: each held-out demonstration
    predicted by the mean of ``many`` other demonstrations at its radius (teacher seeds
    ``20000 + seed``, which neither training nor held-out demonstrations use), same phases and
    scale as :func:`mspe`."""
    test = [demo(r, 10_000 + seed, 0, samples=100) for r in CANDIDATES]
    _, Y, _ = design(test)
    means = [design([demo(r, 20_000 + seed, k, samples=100) for k in range(many)])[1]
             .reshape(many, 100, len(OUTPUTS)).mean(axis=0) for r in CANDIDATES]
    return float(np.mean(((Y - np.vstack(means)) / Y.std(axis=0)) ** 2))


def added_to_reach(curve: list[float], target: float) -> float:
    """Demonstrations added until the MSPE is at most ``target`` (inf: not within the steps)."""
    hit = np.flatnonzero(np.asarray(curve) <= target)
    return float(hit[0]) if hit.size else float("inf")


def summarise(runs: list[dict], steps: int) -> dict:
    summary: dict = {"benchmark": "active_learning_door", "seeds": len(runs), "seed_ids": [r["seed"] for r in runs],
                     "steps": steps, "start_demonstrations": 2 * len(START), "candidates": CANDIDATES,
                     "full_design_demonstrations": 2 * len(START) + len(CANDIDATES),
                     "full_design_mspe_median": float(np.median([r["full"] for r in runs])),
                     "full_design_mspe_q25": float(np.quantile([r["full"] for r in runs], 0.25)),
                     "full_design_mspe_q75": float(np.quantile([r["full"] for r in runs], 0.75)),
                     "full_design_region_variance_median": float(np.median([r["full_region_variance"] for r in runs])),
                     # seeds whose start design (4 demonstrations) already has an MSPE at most the full design's
                     "seeds_start_at_most_full": int(sum(r["suggest"]["mspe"][0] <= r["full"] for r in runs))}
    for strategy in ("suggest", "random"):
        curves = np.array([r[strategy]["mspe"] for r in runs])  # (seeds, steps + 1)
        ivar = np.array([r[strategy]["region_variance"] for r in runs])
        reach = [added_to_reach(r[strategy]["mspe"], r["full"]) for r in runs]
        med = float(np.median(reach))
        summary[strategy] = {
            "mspe_median": np.median(curves, axis=0).round(5).tolist(),
            "mspe_q25": np.quantile(curves, 0.25, axis=0).round(5).tolist(),
            "mspe_q75": np.quantile(curves, 0.75, axis=0).round(5).tolist(),
            "region_variance_median": np.median(ivar, axis=0).round(6).tolist(),
            "region_variance_q25": np.quantile(ivar, 0.25, axis=0).round(6).tolist(),
            "region_variance_q75": np.quantile(ivar, 0.75, axis=0).round(6).tolist(),
            # inf (not reached within the steps) counts as more than any; the median is null
            # when more than half of the seeds did not reach it
            "added_to_reach_full_median": med if np.isfinite(med) else None,
            "seeds_reaching_full": int(np.sum(np.isfinite(reach))),
            "added_to_reach_full": [x if np.isfinite(x) else None for x in reach],
            # the same for the region variance against the full design's
            "added_to_reach_full_variance": [
                x if np.isfinite(x) else None for x in
                (added_to_reach(r[strategy]["region_variance"], r["full_region_variance"]) for r in runs)],
            "chosen_first_seeds": [r[strategy]["chosen"] for r in runs[:3]],
        }
    return summary


def plot(summary: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    n0 = summary["start_demonstrations"]
    steps = np.arange(summary["steps"] + 1)
    for ax, key, label in ((axes[0], "mspe", "held-out MSPE (standardised)"),
                           (axes[1], "region_variance", "mean predictive variance over the region")):
        for strategy, color in (("suggest", "C1"), ("random", "C0")):
            s = summary[strategy]
            ax.plot(n0 + steps, s[f"{key}_median"], "-o", color=color, ms=4, label=f"{strategy} (median)")
            ax.fill_between(n0 + steps, s[f"{key}_q25"], s[f"{key}_q75"], color=color, alpha=0.2,
                            label=f"{strategy} (quartiles)")
        ax.set_xlabel("demonstrations")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].axhline(summary["full_design_mspe_median"], color="k", ls="--", lw=1,
                    label=f"full design ({summary['full_design_demonstrations']} demos, median)")
    axes[1].set_yscale("log")
    axes[1].axhline(summary["full_design_region_variance_median"], color="k", ls="--", lw=1,
                    label="full design (median)")
    if "floor_mspe_median" in summary:
        axes[0].axhline(summary["floor_mspe_median"], color="0.5", ls=":", lw=1.2,
                        label="floor: mean of 30 demos per radius (median)")
    axes[0].legend(fontsize=7)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"door, next radius by lfdkit suggest vs random ({summary['seeds']} seeds)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1")
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=1, help="seeds run in parallel processes")
    ap.add_argument("--save", default=None, help="write every seed's curves (JSON) here")
    ap.add_argument("--load", default=None, help="summarise/plot the curves saved by --save (no run)")
    ap.add_argument("--plot", default=None, help="write the learning curves (PNG) here")
    ap.add_argument("--floor", action="store_true", help="also the irreducible MSPE per seed (floor_mspe)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.load:
        saved = json.loads(Path(args.load).read_text())
        runs, steps = saved["runs"], saved["steps"]
    else:
        steps = args.steps
        from concurrent.futures import ProcessPoolExecutor, as_completed

        runs = []
        with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
            futures = [pool.submit(run_seed, s, steps) for s in range(args.seeds)]
            for future in as_completed(futures):
                runs.append(future.result())
                runs.sort(key=lambda r: r["seed"])
                if args.save:  # after every seed, so that a run cut short keeps what it finished
                    Path(args.save).write_text(json.dumps({"steps": steps, "runs": runs}) + "\n")
    summary = summarise(runs, steps)
    if args.floor:
        floors = [floor_mspe(r["seed"]) for r in runs]
        summary["floor_mspe"] = [round(f, 5) for f in floors]
        summary["floor_mspe_median"] = float(np.median(floors))
    if args.plot:
        plot(summary, args.plot)
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
