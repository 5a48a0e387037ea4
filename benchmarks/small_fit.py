"""Small-problem fit latency: one LASA fold, lfdkit homoscedastic / heteroscedastic vs scikit-learn.

The common case of learning from demonstration (issue 13, points 1, 2 and 7): a few
demonstrations of about 100 samples. One fold of the LASA protocol of
``benchmarks/lasa_comparison.py``: shape ``--shape`` (GShape), demonstration ``--fold`` (0) held
out, the other 6 each cut to 100 evenly spaced samples, input the phase ``t / t_end`` computed
per demonstration and *not* rounded (the phases of different demonstrations differ in their
last bits; lfdkit finds them as replicates within its tolerance, 1e-12 of the range), outputs
x, y (mm): N = 600 samples at 100 phases, 2 outputs, Matérn 5/2 (starting lengthscale 0.1).

Measured in the same run, interleaved, ``--repeats`` times (median fit time, seconds):

- ``hom``: ``lfdkit.build("policy", {"type": "gp", "kernel": matern 5/2})`` with its defaults
  (3 restarts per output), ``fit(X, Y)``;
- ``het``: the same with ``uncertainty: heteroscedastic`` (its defaults);
- ``sklearn``: ``GaussianProcessRegressor(ConstantKernel * Matern(nu=2.5) + WhiteKernel,
  normalize_y=True)``, no restarts, fitted on both outputs at once (its default), with the
  threads numpy gives it (``sklearn``) and limited to one thread (``sklearn_1thread``), so that
  the ratios show what single-threading alone buys.

``--before`` also times lfdkit as it behaved before issue 13's points 1-2 (exact-equality
replicates and the default thread pools; emulated here by calling with ``tol = 0`` and
:data:`lfdkit.gp.threads.SMALL_N` = 0), for a before/after in one run.

The JSON line (last line printed) gives the median times, the ratios to scikit-learn, the
log marginal likelihoods reached (summed over the outputs, standardised units), the machine's
load average (``os.getloadavg``) and the number of CPUs. On a shared machine the figures are
noisy: only ratios measured in the same run mean anything, and they must be re-measured on an
idle machine before a target is called met.

``--protocol SHAPE ...`` instead checks the optima: for every fold of each shape it fits ``hom``
(and ``het`` with ``--protocol-het``) now and as before (exact-equality replicates; on one
thread, as now, to keep the run short: the thread count changes only the BLAS rounding), and reports the log marginal likelihood
reached by each and the largest shortfall ``before - now`` (the optima must be no worse).

Measured 2026-12-18 (shared 2-core Xeon, load average 2.1 -> 3.5 during the run, figures noisy:
min-max spans 2-10x; re-measure on an idle machine), ``--repeats 5 --before``, GShape fold 0,
median fit seconds: hom 0.61, het 1.91, sklearn 3.54 (1 thread: 1.80), before: hom 14.7,
het 61.3. Ratios: hom 0.17x sklearn (0.34x its 1-thread fit), het 0.54x (1.06x); before 4.2x
and 17x. LML (sum over outputs): hom 472.7668 now and before, sklearn 472.2870 (shared
hyperparameters). ``--protocol`` over the 6 shapes x 7 folds: hom LML no worse on any fold
(largest shortfall 1.4e-11, rounding); on GShape het's mean-GP LML is higher on every fold
(mean 564.09 vs 557.39: all 100 phases now have 6 replicates).

Closed-form gradient (issue 13 point 2, :mod:`lfdkit.gp.fastlml`), measured 2026-12-18 17:27-17:32
(shared 2-core Xeon, load average 19.8 -> 12, figures very noisy), ``--repeats 5 --autograd``,
GShape fold 0, median fit seconds: hom 1.53, het 5.54, sklearn 39.2 (1 thread: 12.1), hom with the
autograd gradient as before 4.09. Ratios: hom 0.039x sklearn, 0.126x its 1-thread fit (autograd:
0.104x and 0.337x). LML: hom 472.76677797 with either gradient. ``--protocol`` over the 6 shapes x
7 folds (``lml_autograd``: the same fits with the autograd gradient): the largest shortfall of
the closed form against autograd 2.7e-12 (rounding), mean LML 419.0041388013 both; median fit
2.47 s against 7.18 s with autograd (load 15-19).

``--autograd`` also times ``hom_autograd`` (the same fit with the gradient from torch autograd,
as before :mod:`lfdkit.gp.fastlml`); ``--protocol`` reports it as ``lml_autograd`` and
``max_shortfall_vs_autograd``.

Run: ``python benchmarks/small_fit.py [--repeats 5] [--shape GShape] [--fold 0] [--before] [--autograd]``
or ``python benchmarks/small_fit.py --protocol GShape JShape ... [--protocol-het]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
import warnings
from typing import Any, Callable

import numpy as np

import lfdkit
import lfdkit.gp.replication as replication
import lfdkit.gp.threads as threads
from lfdkit.data.lasa import load_demo
from lfdkit.gp.exact import ExactGP

KERNEL = {"type": "matern", "nu": 2.5, "lengthscale": 0.1, "variance": 1.0}
TARGETS = {"hom_over_sklearn": 0.25, "het_over_sklearn": 1.0}


def fold_data(shape: str, fold: int, n: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """X (6 n, 1) phases t / t_end per training demonstration (unrounded), Y (6 n, 2) x, y in mm."""
    demos = [load_demo(shape, k) for k in range(7)]
    xs, ys = [], []
    for k, d in enumerate(demos):
        if k == fold:
            continue
        idx = np.round(np.linspace(0, len(d) - 1, n)).astype(int)
        xs.append((d.t / d.t[-1])[idx])
        ys.append(np.column_stack([d["x"], d["y"]])[idx])
    return np.concatenate(xs)[:, None], np.concatenate(ys)


def fit_lfdkit(X: np.ndarray, Y: np.ndarray, het: bool) -> tuple[float, dict[str, Any]]:
    spec: dict[str, Any] = {"type": "gp", "kernel": KERNEL}
    if het:
        spec["uncertainty"] = {"type": "heteroscedastic"}
    policy = lfdkit.build("policy", spec)
    t0 = time.perf_counter()
    policy.fit(X, Y)
    dt = time.perf_counter() - t0
    info = policy.fit_info
    return dt, {"lml": float(info["lml"]), "n_unique": int(info["n_unique"]), "n_snapped": info.get("n_snapped")}


def fit_sklearn(X: np.ndarray, Y: np.ndarray, one_thread: bool) -> tuple[float, dict[str, Any]]:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process import kernels as skk
    from threadpoolctl import threadpool_limits

    kernel = skk.ConstantKernel(1.0) * skk.Matern(KERNEL["lengthscale"], nu=2.5) + skk.WhiteKernel(0.01)
    gpr = GaussianProcessRegressor(kernel, alpha=0.0, normalize_y=True, n_restarts_optimizer=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence warnings at bounds
        with threadpool_limits(1) if one_thread else _nothing():
            t0 = time.perf_counter()
            gpr.fit(X, Y)
            dt = time.perf_counter() - t0
    return dt, {"lml": float(gpr.log_marginal_likelihood_value_)}


class _nothing:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: Any) -> None:
        return None


def as_before(fn: Callable[..., tuple[float, dict[str, Any]]], pools: bool = True) -> Callable[..., tuple[float, dict[str, Any]]]:
    """``fn`` run as lfdkit behaved before: exact-equality replicates and (``pools``) the default
    thread pools (without ``pools`` single-threaded as now: the same numbers up to BLAS rounding)."""

    def run(*args: Any) -> tuple[float, dict[str, Any]]:
        defaults, small = replication.find_replicates.__defaults__, threads.SMALL_N
        replication.find_replicates.__defaults__ = (0.0,)
        if pools:
            threads.SMALL_N = 0
        try:
            return fn(*args)
        finally:
            replication.find_replicates.__defaults__, threads.SMALL_N = defaults, small

    return run


def autograd_path(fn: Callable[..., tuple[float, dict[str, Any]]]) -> Callable[..., tuple[float, dict[str, Any]]]:
    """``fn`` run with the hyperparameter gradient from torch autograd, as before the closed-form
    path (:meth:`lfdkit.gp.exact.ExactGP.value_and_grad`, :mod:`lfdkit.gp.fastlml`): the same
    objective, the same starts, evaluated the previous way."""

    def run(*args: Any) -> tuple[float, dict[str, Any]]:
        saved = ExactGP.value_and_grad
        ExactGP.value_and_grad = lambda self: None  # type: ignore[method-assign]
        try:
            return fn(*args)
        finally:
            ExactGP.value_and_grad = saved  # type: ignore[method-assign]

    return run


def protocol(shapes: list[str], het: bool) -> None:
    """LML now vs before on every fold of ``shapes`` (one JSON line)."""
    rows = []
    for shape in shapes:
        for fold in range(7):
            X, Y = fold_data(shape, fold)
            for kind in (["hom", "het"] if het else ["hom"]):
                now_s, now = fit_lfdkit(X, Y, kind == "het")
                old_s, old = as_before(fit_lfdkit, pools=False)(X, Y, kind == "het")
                ag_s, ag = autograd_path(fit_lfdkit)(X, Y, kind == "het")
                rows.append({"shape": shape, "fold": fold, "model": kind, "lml_now": now["lml"],
                             "lml_before": old["lml"], "lml_autograd": ag["lml"], "fit_s_now": now_s,
                             "fit_s_before": old_s, "fit_s_autograd": ag_s,
                             "n_unique_now": now["n_unique"], "n_unique_before": old["n_unique"]})
                print(f"{shape:8s} {fold} {kind}: lml now {now['lml']:.6f} before {old['lml']:.6f} "
                      f"autograd {ag['lml']:.6f}  fit {now_s:.2f} s / {old_s:.2f} s / {ag_s:.2f} s", flush=True)
    out: dict[str, Any] = {"benchmark": "small_fit_protocol", "shapes": shapes, "folds": rows,
                           "loadavg_end": os.getloadavg()}
    for kind in {r["model"] for r in rows}:
        sel = [r for r in rows if r["model"] == kind]
        short = [r["lml_before"] - r["lml_now"] for r in sel]
        short_ag = [r["lml_autograd"] - r["lml_now"] for r in sel]
        out[kind] = {"max_shortfall": max(short), "mean_lml_now": float(np.mean([r["lml_now"] for r in sel])),
                     "max_shortfall_vs_autograd": max(short_ag),
                     "mean_lml_autograd": float(np.mean([r["lml_autograd"] for r in sel])),
                     "median_fit_s_autograd": statistics.median(r["fit_s_autograd"] for r in sel),
                     "mean_lml_before": float(np.mean([r["lml_before"] for r in sel])),
                     "median_fit_s_now": statistics.median(r["fit_s_now"] for r in sel),
                     "median_fit_s_before": statistics.median(r["fit_s_before"] for r in sel)}
    print(json.dumps(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--shape", default="GShape")
    ap.add_argument("--fold", type=int, default=0)
    ap.add_argument("--before", action="store_true", help="also time the previous behaviour (see the module)")
    ap.add_argument("--autograd", action="store_true",
                    help="also time hom with the autograd gradient (as before lfdkit.gp.fastlml)")
    ap.add_argument("--protocol", nargs="*", default=None, help="check the optima on every fold of these shapes")
    ap.add_argument("--protocol-het", action="store_true", help="--protocol also for the heteroscedastic model")
    args = ap.parse_args()
    if args.protocol is not None:
        protocol(args.protocol or ["GShape"], args.protocol_het)
        return
    X, Y = fold_data(args.shape, args.fold)
    runs: dict[str, Callable[[], tuple[float, dict[str, Any]]]] = {
        "hom": lambda: fit_lfdkit(X, Y, False),
        "het": lambda: fit_lfdkit(X, Y, True),
        "sklearn": lambda: fit_sklearn(X, Y, False),
        "sklearn_1thread": lambda: fit_sklearn(X, Y, True),
    }
    if args.before or args.autograd:
        runs["hom_autograd"] = lambda: autograd_path(fit_lfdkit)(X, Y, False)
    if args.before:
        runs["hom_before"] = lambda: as_before(fit_lfdkit)(X, Y, False)
        runs["het_before"] = lambda: as_before(fit_lfdkit)(X, Y, True)
    for name in ("hom", "sklearn"):  # warm-up: imports, first calls
        runs[name]()
    load_start = os.getloadavg()
    times: dict[str, list[float]] = {k: [] for k in runs}
    infos: dict[str, dict[str, Any]] = {}
    for _ in range(args.repeats):
        for name, fn in runs.items():  # interleaved: the machine's load drifts over all alike
            dt, info = fn()
            print(f"  {name}: {dt:.3f} s", flush=True)
            times[name].append(dt)
            infos[name] = info
    med = {k: statistics.median(v) for k, v in times.items()}
    ratios = {f"{k}_over_sklearn": med[k] / med["sklearn"] for k in runs if not k.startswith("sklearn")}
    ratios.update({f"{k}_over_sklearn_1thread": med[k] / med["sklearn_1thread"]
                   for k in runs if not k.startswith("sklearn")})
    for k in runs:
        print(f"{k:16s} median {med[k]:7.3f} s  (min {min(times[k]):.3f}, max {max(times[k]):.3f})  lml {infos[k]['lml']:.4f}")
    print(json.dumps({
        "benchmark": "small_fit", "shape": args.shape, "fold": args.fold, "N": int(X.shape[0]),
        "n_unique": infos["hom"]["n_unique"], "n_snapped": infos["hom"]["n_snapped"],
        "n_unique_exact": int(np.unique(X).size), "repeats": args.repeats,
        "median_fit_s": med, "all_fit_s": times, "ratios": ratios,
        "lml": {k: v["lml"] for k, v in infos.items()}, "targets": TARGETS,
        "loadavg_start": load_start, "loadavg_end": os.getloadavg(), "cpus": os.cpu_count(),
        "note": "shared machine: ratios from one run only; re-measure on an idle machine",
    }))


if __name__ == "__main__":
    main()
