"""LASA leave-one-demonstration-out: lfdkit homoscedastic / heteroscedastic GP vs ProMP.

Protocol (issue 4, "Targets"): for each of the shapes GShape, JShape, NShape, Sshape, WShape,
Angle and each of its 7 demonstrations, hold that demonstration out; train on the other 6,
each cut to 100 evenly spaced samples (indices ``round(linspace(0, 999, 100))``); input
``s = t / t_end`` (rounded to 1e-12 so that equal phases of different demonstrations are exactly
equal: replication); test on all 1000 samples of the held-out demonstration; outputs x, y in mm.
Figures, averaged over folds: RMSE (mm), NLPD per point and coordinate (nats; Student-t density
where the predictive is Student-t), 95% coverage (fraction of held-out coordinates inside the
central 95% predictive interval), fit and predict time (s, per fold).

Models: ``hom`` — lfdkit GP (SE kernel) with homoscedastic noise; ``het`` — lfdkit GP with the
heteroscedastic uncertainty (white correlation, replication path, Student-t predictive);
``het_gauss`` — the same with the Gaussian predictive (6.41); ``promp`` — movement_primitives
ProMP, K = 30 basis functions per dimension. The ``*_dtw`` variants first align the 6 training
demonstrations with lfdkit's DTW (Euclidean distance on x, y; medoid reference), then cut them;
the held-out demonstration is not aligned (it is tested at its own s).

Run: ``python benchmarks/lasa_comparison.py [--shapes GShape ...] [--models hom het ...]``.
Ends with one JSON line of the figures.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # small matrices: threads only cost time (set before numpy)

import argparse
import json
import time

import numpy as np
import scipy.stats as st
import torch

import lfdkit
from lfdkit.alignment.align import DTWAligner
from lfdkit.data.lasa import load_demo

SHAPES = ("GShape", "JShape", "NShape", "Sshape", "WShape", "Angle")
MODELS = ("hom", "het", "het_gauss", "promp", "hom_dtw", "het_dtw", "promp_dtw")
KERNEL = {"type": "se", "lengthscale": 0.1, "variance": 1.0}


def phase_of(d) -> np.ndarray:
    return np.round(d.t / d.t[-1], 12)


def cut(d, n: int = 100):
    idx = np.round(np.linspace(0, len(d) - 1, n)).astype(int)
    return d.take(idx)


def gaussian_scores(Y, mean, var):
    sd = np.sqrt(var)
    nlpd = -st.norm.logpdf(Y, mean, sd)
    inside = np.abs(Y - mean) <= st.norm.ppf(0.975) * sd
    return float(nlpd.mean()), float(inside.mean())


def fit_predict_gp(kind: str, train, Xs):
    spec = {"type": "gp", "kernel": KERNEL, "restarts": 2}
    if kind.startswith("het"):
        spec["uncertainty"] = {"type": "heteroscedastic",
                               "predictive": "gaussian" if kind == "het_gauss" else "student_t"}
    X = np.concatenate([phase_of(d) for d in train])[:, None]
    Y = np.concatenate([np.column_stack([d["x"], d["y"]]) for d in train])
    policy = lfdkit.build("policy", spec)
    t0 = time.perf_counter()
    policy.fit(X, Y)
    t1 = time.perf_counter()
    pred = policy.predict(Xs)
    t2 = time.perf_counter()
    return pred, t1 - t0, t2 - t1


def score_gp(pred, Y):
    if getattr(pred, "dof", None) is not None:
        nlpd = float(-pred.logpdf(Y).mean())
        lo, hi = pred.interval(0.95)
        return nlpd, float(((Y >= lo) & (Y <= hi)).mean())
    return gaussian_scores(Y, pred.mean, pred.var)


def fit_predict_promp(train, s_test):
    from movement_primitives.promp import ProMP

    Ts = np.array([phase_of(d) for d in train])
    Ys = np.array([np.column_stack([d["x"], d["y"]]) for d in train])
    t0 = time.perf_counter()
    promp = ProMP(n_dims=2, n_weights_per_dim=30)
    promp.imitate(Ts, Ys)
    t1 = time.perf_counter()
    mean = promp.mean_trajectory(s_test)
    var = promp.var_trajectory(s_test)
    t2 = time.perf_counter()
    return mean, var, t1 - t0, t2 - t1


def run(shapes, models, verbose=True):
    torch.set_num_threads(1)
    acc = {m: {"rmse": [], "nlpd": [], "coverage": [], "fit_s": [], "predict_s": []} for m in models}
    per_shape = {m: {} for m in models}
    for shape in shapes:
        demos = [load_demo(shape, k) for k in range(7)]
        aligned_cache = {}
        for k in range(7):
            test = demos[k]
            others = [d for i, d in enumerate(demos) if i != k]
            s_test = phase_of(test)
            Y = np.column_stack([test["x"], test["y"]])
            for m in models:
                if m.endswith("_dtw"):
                    if k not in aligned_cache:
                        aligned_cache[k] = DTWAligner(distance="euclidean").align(others, ["x", "y"])
                    train = [cut(d) for d in aligned_cache[k]]
                else:
                    train = [cut(d) for d in others]
                base = m[:-4] if m.endswith("_dtw") else m
                if base == "promp":
                    mean, var, tf, tp = fit_predict_promp(train, s_test)
                    nlpd, cov = gaussian_scores(Y, mean, var)
                else:
                    pred, tf, tp = fit_predict_gp(base, train, s_test[:, None])
                    mean = pred.mean
                    nlpd, cov = score_gp(pred, Y)
                rmse = float(np.sqrt(np.mean((Y - mean) ** 2)))
                for key, v in zip(("rmse", "nlpd", "coverage", "fit_s", "predict_s"), (rmse, nlpd, cov, tf, tp)):
                    acc[m][key].append(v)
                per_shape[m].setdefault(shape, []).append(nlpd)
        if verbose:
            line = "  ".join(f"{m} {np.mean(per_shape[m][shape]):.3f}" for m in models)
            print(f"{shape:8s} NLPD: {line}", flush=True)
    summary = {m: {key: float(np.mean(v)) for key, v in acc[m].items()} for m in models}
    return summary, {m: {s: float(np.mean(v)) for s, v in per_shape[m].items()} for m in models}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shapes", nargs="*", default=list(SHAPES))
    ap.add_argument("--models", nargs="*", default=list(MODELS), choices=MODELS)
    args = ap.parse_args()
    t0 = time.perf_counter()
    summary, per_shape = run(args.shapes, args.models)
    print(f"{'model':10s} {'RMSE mm':>8s} {'NLPD':>7s} {'cov95':>6s} {'fit s':>7s} {'pred s':>7s}")
    for m, f in summary.items():
        print(f"{m:10s} {f['rmse']:8.3f} {f['nlpd']:7.3f} {f['coverage']:6.3f} {f['fit_s']:7.3f} {f['predict_s']:7.4f}")
    print(json.dumps({"benchmark": "lasa_loo", "shapes": args.shapes, "summary": summary,
                      "nlpd_per_shape": per_shape, "wall_s": time.perf_counter() - t0,
                      "targets": {"het_nlpd_below": 2.45, "het_coverage": [0.88, 0.97], "aim_nlpd": 2.38}}))


if __name__ == "__main__":
    main()
