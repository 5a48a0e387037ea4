"""Sparse GP policy (``type: sparse_gp``, :mod:`lfdkit.gp.sparse`) on many unique inputs:
lfdkit sparse vs the exact GP (scikit-learn, lfdkit) and GPyTorch's SGPR.

Data: a synthetic motion-capture stream, ``--n`` (default 100,000) poses at 100 Hz (about 17 min),
every one unique: the rotation integrates a smooth random angular velocity, the translation is a
sum of random sinusoids (metres). One output, a smooth function of the pose plus Gaussian noise
of std ``--noise-std`` (0.5): ``y = sin(2 t_x) + cos(1.5 t_y) t_z + 0.8 sin(r . a)`` with r the
rotation vector (canonical axis-angle). Test: ``--test`` (2000) other samples of the same stream.

Cases (each fit in its own fresh process, so that its peak RSS (``ru_maxrss``, interpreter and
imports included) is its own; every library single-threaded, ``--threads``):

- ``se3_full``: lfdkit sparse, SE(3) kernel (``type: se3``, chordal), all N poses.
- ``se3_sub`` / ``se3_exact``: lfdkit sparse and lfdkit exact (``type: gp``, no restarts) on a
  ``--subset`` (5000) random subset: the NLPD ratio sparse / exact.
- ``pos_full``: lfdkit sparse, ARD SE kernel on the 3 translation columns, all N rows.
- ``pos_sub`` / ``pos_sklearn`` / ``pos_gpytorch``: on the subset, lfdkit sparse, scikit-learn's
  exact ``GaussianProcessRegressor`` (``ConstantKernel * RBF(ARD) + WhiteKernel``,
  ``normalize_y``, no restarts) and GPyTorch SGPR (``InducingPointKernel`` over
  ``ScaleKernel(RBFKernel(ARD))``, the same M inducing inputs initialised at the same random
  training rows as lfdkit's candidates, float64, Adam lr 0.05 for ``--gpytorch-iters`` steps on
  standardised y, as its SGPR example).

NLPD: mean negative log predictive density of the test observations (noise included), nats.
The last line printed is one JSON object with every figure, the ratios, the machine's load
average before and after, and whether the targets hold (fit of N rows < 120 s and < 2 GiB;
NLPD within 2% of the exact GP's on the subset).

Run: ``python benchmarks/sparse.py [--n 100000] [--subset 5000] [--cases ...] [--out FILE]``.
``fit_cpu_s`` (process CPU time of the single-threaded fit) is reported beside the wall time:
on a shared machine the wall time mostly measures the other load. Measured figures and the
load they were measured at: docs/sparse.md.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import sys
import time
from typing import Any

import numpy as np

CASES = ("se3_full", "pos_full", "se3_sub", "se3_exact", "pos_sub", "pos_sklearn", "pos_gpytorch")


def mocap_stream(n: int, seed: int = 0, rate: float = 100.0) -> np.ndarray:
    """(n, 6) poses (axis-angle, translation in m) of a smooth random motion sampled at ``rate`` Hz."""
    from lfdkit.lie.so3 import exp_map, log_map

    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    freqs = rng.uniform(0.02, 0.3, size=(3, 4))
    phases = rng.uniform(0, 2 * np.pi, size=(3, 4))
    amps = rng.uniform(0.2, 1.0, size=(3, 4))
    trans = np.stack([(amps[k] * np.sin(2 * np.pi * freqs[k] * t[:, None] + phases[k])).sum(1) for k in range(3)], 1)
    omega = np.stack([(0.6 * np.sin(2 * np.pi * freqs[k, ::-1] * t[:, None] + phases[k, ::-1])).sum(1)
                      for k in range(3)], 1)  # rad/s
    R = np.eye(3)
    Rs = np.empty((n, 3, 3))
    steps = exp_map(omega / rate)
    for i in range(n):
        Rs[i] = R
        R = R @ steps[i]
    return np.concatenate([log_map(Rs), trans], axis=1)


def target(P: np.ndarray) -> np.ndarray:
    a = np.array([0.8, -0.5, 0.3])
    return np.sin(2 * P[:, 3]) + np.cos(1.5 * P[:, 4]) * P[:, 5] + 0.8 * np.sin(P[:, :3] @ a)


def make_data(args: argparse.Namespace) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(args.seed + 1)
    P = mocap_stream(args.n + args.test, args.seed)
    y = target(P) + args.noise_std * rng.standard_normal(P.shape[0])
    perm = rng.permutation(P.shape[0])
    test, train = perm[:args.test], np.sort(perm[args.test:])
    sub = np.sort(rng.choice(train.size, size=min(args.subset, train.size), replace=False))
    return {"X": P[train], "y": y[train], "Xt": P[test], "yt": y[test], "sub": sub}


def _nlpd(y: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    return float(np.mean(0.5 * np.log(2 * np.pi * var) + (y - mean) ** 2 / (2 * var)))


def _lfdkit_policy(case: str, args: argparse.Namespace) -> dict[str, Any]:
    if case.startswith("se3"):
        kernel = {"type": "se3", "lengthscale": 1.0, "variance": 1.0}
    else:
        kernel = {"type": "se", "lengthscale": [1.0, 1.0, 1.0], "variance": 1.0}
    if case.endswith("exact"):
        return {"type": "gp", "kernel": kernel, "noise": 0.1, "restarts": 0, "replication": "off"}
    return {"type": "sparse_gp", "kernel": kernel, "noise": 0.1, "inducing": args.inducing,
            "maxiter": args.maxiter, "optimize_rows": args.optimize_rows, "progress": False}


def run_case(case: str, args: argparse.Namespace, queue: Any) -> None:
    """Fit one case in this (fresh) process; put its figures on ``queue``."""
    import torch

    torch.set_num_threads(args.threads)
    data = make_data(args)
    X, y, Xt, yt = data["X"], data["y"], data["Xt"], data["yt"]
    if not case.startswith("se3"):
        X, Xt = X[:, 3:], Xt[:, 3:]
    if not case.endswith("full"):
        X, y = X[data["sub"]], y[data["sub"]]
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out: dict[str, Any] = {"case": case, "N": int(X.shape[0])}
    if case in ("pos_sklearn",):
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        k = ConstantKernel(1.0) * RBF([1.0] * 3) + WhiteKernel(0.1)
        t0, c0 = time.perf_counter(), time.process_time()
        gpr = GaussianProcessRegressor(k, normalize_y=True, n_restarts_optimizer=0).fit(X, y)
        out["fit_s"], out["fit_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
        mean, std = gpr.predict(Xt, return_std=True)
        out["nlpd"] = _nlpd(yt, mean, std ** 2)
        out["lml"] = float(gpr.log_marginal_likelihood_value_)
    elif case == "pos_gpytorch":
        out.update(_gpytorch(X, y, Xt, yt, args))
    else:
        import lfdkit

        policy = lfdkit.build("policy", _lfdkit_policy(case, args))
        t0, c0 = time.perf_counter(), time.process_time()
        policy.fit(X, y)
        out["fit_s"], out["fit_cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
        if "timings_s" in policy.fit_info:
            out["timings_s"] = policy.fit_info["timings_s"]
        pred = policy.predict(Xt)
        out["nlpd"] = _nlpd(yt, pred.mean[:, 0], pred.var[:, 0])
        info = policy.fit_info
        out["elbo" if "elbo" in info else "lml"] = info.get("elbo", info.get("lml"))
        out["nfev"] = info["outputs"][0].get("nfev")
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["rss_before_fit_mb"] = rss0
    queue.put(out)


def _gpytorch(X: np.ndarray, y: np.ndarray, Xt: np.ndarray, yt: np.ndarray, args: argparse.Namespace) -> dict[str, Any]:
    import gpytorch
    import torch

    torch.manual_seed(args.seed)
    mu, sd = y.mean(), y.std()
    Xtr = torch.as_tensor(X, dtype=torch.float64)
    ytr = torch.as_tensor((y - mu) / sd, dtype=torch.float64)
    Z0 = Xtr[np.random.default_rng(args.seed).choice(X.shape[0], args.inducing, replace=False)].clone()

    class SGPR(gpytorch.models.ExactGP):
        def __init__(self, lik: Any) -> None:
            super().__init__(Xtr, ytr, lik)
            self.mean_module = gpytorch.means.ZeroMean()
            base = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=X.shape[1]))
            self.covar_module = gpytorch.kernels.InducingPointKernel(base, inducing_points=Z0, likelihood=lik)

        def forward(self, x: torch.Tensor) -> Any:
            return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    lik = gpytorch.likelihoods.GaussianLikelihood().double()
    model = SGPR(lik).double()
    t0, c0 = time.perf_counter(), time.process_time()
    model.train()
    lik.train()
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    for _ in range(args.gpytorch_iters):
        opt.zero_grad()
        loss = -mll(model(Xtr), ytr)
        loss.backward()
        opt.step()
    fit_s, fit_cpu_s = time.perf_counter() - t0, time.process_time() - c0
    model.eval()
    lik.eval()
    with torch.no_grad():
        pred = lik(model(torch.as_tensor(Xt, dtype=torch.float64)))
        mean = pred.mean.numpy() * sd + mu
        var = pred.variance.numpy() * sd ** 2
    return {"fit_s": fit_s, "fit_cpu_s": fit_cpu_s, "nlpd": _nlpd(yt, mean, var), "iters": args.gpytorch_iters}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--subset", type=int, default=5000)
    ap.add_argument("--test", type=int, default=2000)
    ap.add_argument("--inducing", type=int, default=256)
    ap.add_argument("--maxiter", type=int, default=100)
    ap.add_argument("--optimize-rows", type=int, default=5000)
    ap.add_argument("--noise-std", type=float, default=0.5)
    ap.add_argument("--gpytorch-iters", type=int, default=100)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]
    unknown = sorted(set(cases) - set(CASES))
    if unknown:
        ap.error(f"unknown cases {unknown}; choose from {', '.join(CASES)}")
    ctx = mp.get_context("spawn")
    load0 = os.getloadavg()
    results: dict[str, Any] = {}
    for case in cases:
        q = ctx.Queue()
        p = ctx.Process(target=run_case, args=(case, args, q))
        p.start()
        res = q.get()
        p.join()
        results[case] = res
        print(json.dumps(res), file=sys.stderr, flush=True)

    def ratio(a: str, b: str, key: str) -> float | None:
        if a in results and b in results:
            return results[a][key] / results[b][key]
        return None

    summary: dict[str, Any] = {
        "benchmark": "sparse",
        "n": args.n, "subset": args.subset, "inducing": args.inducing, "maxiter": args.maxiter,
        "optimize_rows": args.optimize_rows, "threads": args.threads,
        "load_avg_before": [round(v, 2) for v in load0], "load_avg_after": [round(v, 2) for v in os.getloadavg()],
        "cases": results,
        "nlpd_ratio_se3_sparse_vs_lfdkit_exact": ratio("se3_sub", "se3_exact", "nlpd"),
        "nlpd_ratio_pos_sparse_vs_sklearn_exact": ratio("pos_sub", "pos_sklearn", "nlpd"),
        "fit_time_ratio_pos_sparse_vs_sklearn_exact": ratio("pos_sub", "pos_sklearn", "fit_s"),
        "nlpd_ratio_pos_sparse_vs_gpytorch_sgpr": ratio("pos_sub", "pos_gpytorch", "nlpd"),
        "fit_time_ratio_pos_sparse_vs_gpytorch_sgpr": ratio("pos_sub", "pos_gpytorch", "fit_s"),
        "fit_time_ratio_se3_sparse_vs_lfdkit_exact": ratio("se3_sub", "se3_exact", "fit_s"),
        "fit_cpu_ratio_pos_sparse_vs_sklearn_exact": ratio("pos_sub", "pos_sklearn", "fit_cpu_s"),
        "fit_cpu_ratio_pos_sparse_vs_gpytorch_sgpr": ratio("pos_sub", "pos_gpytorch", "fit_cpu_s"),
    }
    targets = {}
    for case in ("se3_full", "pos_full"):
        if case in results:
            targets[f"{case}_under_120s"] = results[case]["fit_s"] < 120.0
            targets[f"{case}_under_120s_cpu"] = results[case]["fit_cpu_s"] < 120.0
            targets[f"{case}_under_2GiB"] = results[case]["peak_rss_mb"] < 2048.0
    for key in ("nlpd_ratio_se3_sparse_vs_lfdkit_exact", "nlpd_ratio_pos_sparse_vs_sklearn_exact"):
        if summary[key] is not None:
            targets[f"{key}_within_2pct"] = abs(summary[key] - 1.0) <= 0.02
    summary["targets"] = targets
    line = json.dumps(summary)
    if args.out:
        with open(args.out, "w") as fh:
            fh.write(line + "\n")
    print(line)
    return summary


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("MKL_NUM_THREADS", "1")
    main()
