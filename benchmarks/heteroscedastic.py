"""Heteroscedastic GP (thesis Algorithm 4) at replication speed: accuracy and fit time (issue 13.3).

Two measurements, one JSON line:

* ``protocol``: the LASA leave-one-demonstration-out protocol of ``benchmarks/lasa_comparison.py``
  (6 shapes x 7 folds; 6 training demonstrations cut to 100 samples, phases ``t / t_end``
  rounded to 1e-12, SE kernel, 2 restarts; tested on the 1000 samples of the held-out
  demonstration), model ``het`` (white correlation, Student-t predictive): mean NLPD per point
  and coordinate, 95% coverage, fit seconds per fold (mean and median).
  Targets: NLPD <= 2.39, coverage in [0.92, 0.96], <= 1 s per fold.
* ``fold``: one LASA fold as in ``benchmarks/small_fit.py`` (GShape, fold 0: 6 demonstrations x
  100 samples, unrounded phases, Matern 5/2, each library's default optimisation): the
  heteroscedastic fit against scikit-learn's ``GaussianProcessRegressor`` (normalize_y, no
  restarts), default threads and single-threaded, interleaved, medians over ``--repeats``.
  Target: ``het_over_sklearn`` <= 1.0.

Figures (2026-12-18, one run with ``--before HEAD``, load average 15-20 on the 2 shared cores):
protocol NLPD 2.3825 / coverage 0.9368 before and after; fit 3.88 -> 2.38 s per fold (wall),
CPU (fit + predict) 1.05 -> 0.66 s per fold; one fold vs scikit-learn 1.18x -> 0.55x.

``--before REV`` also runs the implementation of git revision REV (its heteroscedastic.py on
today's lfdkit) in the same run, for before/after figures on the same load.

Run: ``python benchmarks/heteroscedastic.py [--repeats 5] [--skip-protocol] [--skip-fold] [--before HEAD]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as lasa_comparison.py: small matrices (set before numpy)

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import lasa_comparison  # noqa: E402
import small_fit  # noqa: E402

from lfdkit.uncertainty.heteroscedastic import MostLikelyHeteroscedastic  # noqa: E402

_TODAY = MostLikelyHeteroscedastic.make_policy

TARGETS = {"nlpd_max": 2.39, "coverage": [0.92, 0.96], "fit_s_per_fold_max": 1.0, "het_over_sklearn_max": 1.0}


def use_version(rev: str | None) -> None:
    """Fit the heteroscedastic model with the implementation of git revision ``rev`` (its
    ``lfdkit/uncertainty/heteroscedastic.py``, run against today's lfdkit), or today's (``None``)."""
    import subprocess
    import types

    from lfdkit.uncertainty import heteroscedastic as now

    if rev is None:
        now.MostLikelyHeteroscedastic.make_policy = _TODAY  # type: ignore[method-assign]
        return
    root = Path(__file__).resolve().parent.parent
    src = subprocess.run(["git", "show", f"{rev}:lfdkit/uncertainty/heteroscedastic.py"], cwd=root,
                         capture_output=True, text=True, check=True).stdout
    old = types.ModuleType(f"heteroscedastic_{rev}")
    old.__file__ = f"{rev}:lfdkit/uncertainty/heteroscedastic.py"
    exec(compile(src, old.__file__, "exec"), old.__dict__)
    now.MostLikelyHeteroscedastic.make_policy = lambda self, base: old.HeteroscedasticGPPolicy(base, self)  # type: ignore[method-assign]


def protocol(shapes: list[str], rev: str | None = None) -> dict:
    """The 6 x 7 protocol for the heteroscedastic model (lasa_comparison.run, model 'het'), with
    today's implementation or that of git revision ``rev``."""
    use_version(rev)
    lasa_comparison_fit_s: list[float] = []
    cpu_s: list[float] = []
    orig = lasa_comparison.fit_predict_gp

    def timed(kind, train, Xs):  # the per-fold fit times (lasa_comparison keeps only their mean)
        c0 = time.process_time()
        pred, tf, tp = orig(kind, train, Xs)
        cpu_s.append(time.process_time() - c0)
        lasa_comparison_fit_s.append(tf)
        return pred, tf, tp

    lasa_comparison.fit_predict_gp = timed
    try:
        t0 = time.perf_counter()
        summary, per_shape = lasa_comparison.run(shapes, ["het"], verbose=True)
        wall = time.perf_counter() - t0
    finally:
        lasa_comparison.fit_predict_gp = orig
        use_version(None)
    het = summary["het"]
    return {"shapes": shapes, "folds": len(lasa_comparison_fit_s), "nlpd": het["nlpd"], "coverage": het["coverage"],
            "rmse_mm": het["rmse"], "fit_s_mean": het["fit_s"], "fit_s_median": statistics.median(lasa_comparison_fit_s),
            "fit_s_max": max(lasa_comparison_fit_s), "predict_s_mean": het["predict_s"],
            "cpu_s_fit_predict_mean": float(np.mean(cpu_s)),
            "nlpd_per_shape": per_shape["het"], "wall_s": wall}


def fold(repeats: int, before: str | None) -> dict:
    """Heteroscedastic fit time vs scikit-learn on one unrounded LASA fold (small_fit.fold_data);
    with ``before`` also the implementation of that git revision, interleaved."""
    X, Y = small_fit.fold_data("GShape", 0)

    def het(rev: str | None):
        def run():
            use_version(rev)
            try:
                return small_fit.fit_lfdkit(X, Y, True)
            finally:
                use_version(None)
        return run

    def cpu(fn):  # also the process CPU time (all threads), less sensitive to the other sessions' load
        def run():
            c0 = time.process_time()
            dt, info = fn()
            return dt, {**info, "cpu_s": time.process_time() - c0}
        return run

    runs = {"het": cpu(het(None)),
            "sklearn": cpu(lambda: small_fit.fit_sklearn(X, Y, False)),
            "sklearn_1thread": cpu(lambda: small_fit.fit_sklearn(X, Y, True))}
    if before:
        runs["het_before"] = cpu(het(before))
    for fn in runs.values():  # warm-up: imports, first calls
        fn()
    times: dict[str, list[float]] = {k: [] for k in runs}
    cpus: dict[str, list[float]] = {k: [] for k in runs}
    lml: dict[str, float] = {}
    for _ in range(repeats):
        for name, fn in runs.items():  # interleaved: the load drifts over all alike
            dt, info = fn()
            times[name].append(dt)
            cpus[name].append(info["cpu_s"])
            lml[name] = info["lml"]
            print(f"  {name}: {dt:.3f} s (cpu {info['cpu_s']:.3f} s)", flush=True)
    med = {k: statistics.median(v) for k, v in times.items()}
    cmed = {k: statistics.median(v) for k, v in cpus.items()}
    out = {"N": int(X.shape[0]), "median_fit_s": med, "median_cpu_s": cmed, "all_fit_s": times, "lml": lml,
           "het_over_sklearn": med["het"] / med["sklearn"],
           "het_over_sklearn_1thread": med["het"] / med["sklearn_1thread"],
           "het_over_sklearn_cpu": cmed["het"] / cmed["sklearn"]}
    if before:
        out["het_before_over_sklearn"] = med["het_before"] / med["sklearn"]
        out["het_before_over_het"] = med["het_before"] / med["het"]
        out["het_before_over_het_cpu"] = cmed["het_before"] / cmed["het"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--shapes", nargs="*", default=list(lasa_comparison.SHAPES))
    ap.add_argument("--skip-protocol", action="store_true")
    ap.add_argument("--skip-fold", action="store_true")
    ap.add_argument("--before", default=None, metavar="REV",
                    help="also measure the implementation of this git revision (e.g. HEAD), in the same run")
    args = ap.parse_args()
    out: dict = {"benchmark": "heteroscedastic", "loadavg_start": os.getloadavg(), "cpus": os.cpu_count()}
    if not args.skip_fold:
        out["fold"] = fold(args.repeats, args.before)
    if not args.skip_protocol:
        out["protocol"] = protocol(args.shapes)
        if args.before:
            out["protocol_before"] = protocol(args.shapes, args.before)
    out["targets"] = TARGETS
    if "protocol" in out:
        p = out["protocol"]
        out["met"] = {"nlpd": p["nlpd"] <= TARGETS["nlpd_max"],
                      "coverage": TARGETS["coverage"][0] <= p["coverage"] <= TARGETS["coverage"][1],
                      "fit_s_per_fold": p["fit_s_mean"] <= TARGETS["fit_s_per_fold_max"]}
    if "fold" in out:
        out.setdefault("met", {})["het_over_sklearn"] = out["fold"]["het_over_sklearn"] <= TARGETS["het_over_sklearn_max"]
    out["loadavg_end"] = os.getloadavg()
    out["note"] = "shared 2-core machine: timings depend on the other sessions' load (loadavg_start/end)"
    print(json.dumps(out))


if __name__ == "__main__":
    main()
