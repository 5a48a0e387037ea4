"""Exact GP inference under replication (thesis 6.5): lfdkit full vs replicated, scikit-learn, GPyTorch.

Three data sets, one output each, kernel SE + homoscedastic noise with normalised outputs for
every library (scikit-learn: ``ConstantKernel * RBF + WhiteKernel``, ``normalize_y=True``;
GPyTorch: ``ScaleKernel(RBFKernel)`` + ``GaussianLikelihood`` on standardised y), the same
starting hyperparameters (variance 1, noise 0.01, lengthscales per data set below, in input units):

(a) ``eq6113``: thesis eq. (6.113), N = 1969 samples at n = 40 unique inputs on [0, 10]. The
    extracted equation is garbled; lfdkit's one documented reading (:mod:`lfdkit.data.eq6113`,
    shared with the tests): mean 5 sin(0.4 pi x - pi / 4) exp(-0.3 x) / (1 + exp(-0.5 x)), noise
    variance 0.5 / (1 + exp((5 - x) / 2)). Test: 500 fresh draws. Starting lengthscale 1.
(b) ``letters``: LASA GShape demos 0-4 scaled to sizes 2-6 (heights 16-48 mm, as
    ``lfdkit.data.letters``), each resampled to 100 samples; inputs (phase, size), output x (mm):
    N = 2500, n = 500. Test: demos 5 and 6 at the same sizes (1000 points). Starting
    lengthscales 0.1 (phase) and 1 (size).
(c) ``lasa7000``: LASA GShape, all 7 demonstrations x 1000 samples; input phase, output x (mm):
    N = 7000, n = 1000. Test: the 7 demonstrations linearly interpolated at 500 phases midway
    between the training grid points (interpolation; the data has only 7 demonstrations).
    Starting lengthscale 0.1.

Phases are the sample index / (samples - 1), identical across demonstrations, so replicated
inputs are exactly equal (the replicated path needs exact equality).

Measured per data set: time of one log marginal likelihood + gradient evaluation (best of
``--repeats``, one evaluation for the O(N^3) paths at N > 3000), fit time (hyperparameter
optimisation included; lfdkit and scikit-learn L-BFGS-B without restarts; for N > 3000
scikit-learn's optimiser can be capped with ``--sklearn-maxfun`` (its fit time is then a lower
bound, and its NLPD at lfdkit's optimum is reported too), GPyTorch Adam
lr 0.1 for ``--gpytorch-iters`` iterations with its default settings), predict time and test
NLPD (mean negative log predictive density of the test observations, noise included). All
libraries run single-threaded (``--threads``) so that the machine's other load disturbs the
ratios less. The last line printed is one JSON object with every figure.

Run: ``python benchmarks/replication.py [--cases a,b,c] [--out FILE.json]``.

Measured (one run of the defaults, 2026-12-14, 1 thread on a shared 2-core Xeon; seconds):

=========  =====  ====  ======================  ==========  =============  ==============  =====
data       N      n     LML+grad rep / full     speed-up    fit lfdkit     fit sklearn     NLPD
=========  =====  ====  ======================  ==========  =============  ==============  =====
eq6113 *   1969   40    0.0012 / 2.13           1801x       0.13           114.5           1.4561 both
letters    2500   500   0.0171 / 2.357          138x        0.90           142.6           2.5893 both
lasa7000   7000   1000  0.132 / 27.5            208x        3.16           831.5 (263x)    2.4219 both
=========  =====  ====  ======================  ==========  =============  ==============  =====

Replicated vs full relative difference of LML and gradient <= 1.3e-13. GPyTorch (defaults,
50 Adam steps): fit 20.3 / 57.9 / 191.3 s, NLPD 1.0600 / 2.6165 / 2.4220 (eq6113: the old reading).

* eq6113 re-measured 2026-12-18 with the one reading of :mod:`lfdkit.data.eq6113` (before:
the mean without the factor 1 / (1 + exp(-0.5 x)), a different noise variance; 0.0009 / 0.616 s,
fit 0.04 / 26.8 s, NLPD 1.0567), machine much more loaded than on 12-14 (a second run: LML+grad
0.0014 / 3.27 s, fit 0.52 / 100.4 s); GPyTorch not re-run (not installed in this environment).
From the common start (lengthscale 1, noise 0.01) lfdkit and scikit-learn both end in the same
local optimum, lengthscale at its 1e-5 bound (LML -1395.3, NLPD 1.4561; same to 1e-15); with 3
restarts lfdkit finds lengthscale 1.70 (LML -1325.0, NLPD 0.755); with the true per-sample noise
variances NLPD 0.612.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from typing import Any, Callable

import numpy as np
import torch

from lfdkit.data.eq6113 import eq6113_noise_var, eq6113_sample
from lfdkit.gp.exact import log_marginal_likelihood
from lfdkit.gp.kernels import SE
from lfdkit.gp.replication import find_replicates
from lfdkit.policies.gp import GPPolicy

VAR0, NOISE0 = 1.0, 0.01


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def best_time(fn: Callable[[], Any], repeats: int) -> float:
    ts = []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def nlpd(y: np.ndarray, mean: np.ndarray, var: np.ndarray) -> float:
    return float(np.mean(0.5 * np.log(2 * math.pi * var) + 0.5 * (y - mean) ** 2 / var))


# ---------------------------------------------------------------- data sets
def data_eq6113(seed: int = 0) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    xu = np.linspace(0.0, 10.0, 40)
    counts = rng.multinomial(1969 - 40, np.full(40, 1 / 40)) + 1
    x = np.repeat(xu, counts)
    y = eq6113_sample(x, rng)
    xs = rng.uniform(0, 10, 500)
    ys = eq6113_sample(xs, rng)
    return {"X": x[:, None], "y": y, "Xs": xs[:, None], "ys": ys, "noise_var": eq6113_noise_var(x),
            "noise_var_s": eq6113_noise_var(xs), "ls0": 1.0}


def _lasa_x(demos, n_samples=None):
    from lfdkit.data.lasa import load_demo

    out = []
    for k in demos:
        d = load_demo("GShape", k)
        if n_samples is not None:
            d = d.resample(n_samples)
        out.append(d)
    return out


def data_letters() -> dict[str, Any]:
    from lfdkit.data.letters import scale_to_height

    def build(demos):
        X, y = [], []
        for d in _lasa_x(demos, 100):
            for size in (2, 3, 4, 5, 6):
                s = scale_to_height(d, size * 8.0)
                phase = np.arange(100) / 99.0
                X.append(np.c_[phase, np.full(100, float(size))])
                y.append(s["x"])
        return np.concatenate(X), np.concatenate(y)

    X, y = build(range(5))
    Xs, ys = build([5, 6])
    return {"X": X, "y": y, "Xs": Xs, "ys": ys, "ls0": [0.1, 1.0]}


def data_lasa7000() -> dict[str, Any]:
    demos = _lasa_x(range(7))
    phase = np.arange(1000) / 999.0
    mid = (np.arange(500) * 2 + 1.0) / 1998.0  # midway between grid points 2i and 2i+1
    X = np.concatenate([phase] * 7)[:, None]
    y = np.concatenate([d["x"] for d in demos])
    Xs = np.concatenate([mid] * 7)[:, None]
    ys = np.concatenate([np.interp(mid, phase, d["x"]) for d in demos])
    return {"X": X, "y": y, "Xs": Xs, "ys": ys, "ls0": 0.1}


CASES = {"a": ("eq6113", data_eq6113), "b": ("letters", data_letters), "c": ("lasa7000", data_lasa7000)}


# ------------------------------------------------------------------ lfdkit
def lfdkit_lml_grad(X, y, ls0, replicated: bool, repeats: int) -> tuple[float, float, np.ndarray]:
    ys = (y - y.mean()) / y.std()
    k = SE(ls0, VAR0)
    noise = torch.tensor(NOISE0, dtype=torch.float64, requires_grad=True)
    rep = find_replicates(X) if replicated else None
    out: dict[str, Any] = {}

    def once():
        v = log_marginal_likelihood(k, X, ys, noise.expand(X.shape[0]), rep)
        g = torch.autograd.grad(v, [p.raw for p in k.parameters()] + [noise])
        out["v"], out["g"] = float(v.detach()), torch.cat([t.reshape(-1) for t in g]).numpy()

    t = best_time(once, repeats)
    return t, out["v"], out["g"]


def lfdkit_fit(X, y, Xs, ys, ls0, replication: str, noise_var=None, noise_var_s=None) -> dict[str, Any]:
    pol = GPPolicy(SE(ls0, VAR0), noise=NOISE0, restarts=0, replication=replication)
    t = time.perf_counter()
    pol.fit(X, y, noise_var=None if noise_var is None else noise_var[:, None])
    fit_t = time.perf_counter() - t
    t = time.perf_counter()
    p = pol.predict(Xs, noise_var=None if noise_var_s is None else noise_var_s[:, None])
    pred_t = time.perf_counter() - t
    o = pol.fit_info["outputs"][0]
    return {"fit_s": fit_t, "predict_s": pred_t, "nlpd": nlpd(ys, p.mean[:, 0], p.var[:, 0]), "lml": o["lml"],
            "nfev": o["nfev"], "success": o["success"], "mean": p.mean[:, 0], "var": p.var[:, 0],
            "kernel": o["kernel"], "noise": o["noise"]}


# ------------------------------------------------------------- scikit-learn
def _capped_lbfgsb(maxfun: int, counter: dict[str, int]):
    """scikit-learn's default optimiser (scipy L-BFGS-B, jac=True) limited to ``maxfun`` evaluations."""
    import scipy.optimize

    def opt(obj_func, initial_theta, bounds):
        def f(theta):
            counter["nfev"] += 1
            return obj_func(theta)

        res = scipy.optimize.minimize(f, initial_theta, method="L-BFGS-B", jac=True, bounds=bounds,
                                      options={"maxfun": maxfun})
        return res.x, res.fun

    return opt


def sklearn_run(X, y, Xs, ys, ls0, repeats: int, do_fit: bool, maxfun: int | None = None,
                at: dict[str, Any] | None = None) -> dict[str, Any]:
    """scikit-learn timings; ``maxfun`` caps its optimiser (then fit_s is a lower bound of its
    real fit time); ``at`` (lfdkit's learnt kernel spec and noise) adds sklearn's NLPD there."""
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process import kernels as skk

    kern = skk.ConstantKernel(VAR0) * skk.RBF(ls0) + skk.WhiteKernel(NOISE0)
    out: dict[str, Any] = {}
    gp0 = GaussianProcessRegressor(kern, normalize_y=True, optimizer=None, alpha=0.0).fit(X, y)
    out["lml_grad_s"] = best_time(lambda: gp0.log_marginal_likelihood(gp0.kernel_.theta, eval_gradient=True), repeats)
    if do_fit:
        counter = {"nfev": 0}
        optimizer: Any = "fmin_l_bfgs_b" if maxfun is None else _capped_lbfgsb(maxfun, counter)
        gp = GaussianProcessRegressor(kern, normalize_y=True, n_restarts_optimizer=0, alpha=0.0, optimizer=optimizer)
        out["optimizer_capped_at_nfev"] = maxfun
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gp.fit(X, y)
        out["fit_s"] = time.perf_counter() - t
        t = time.perf_counter()
        m, s = gp.predict(Xs, return_std=True)
        out["predict_s"] = time.perf_counter() - t
        out["nlpd"] = nlpd(ys, m, s**2)
        out["lml"] = float(gp.log_marginal_likelihood_value_)
        out["kernel"] = str(gp.kernel_)
        if maxfun is not None:
            out["nfev"] = counter["nfev"]
    if at is not None:
        ls, var, noise = at["kernel"]["lengthscale"], at["kernel"]["variance"], at["noise"]
        k_at = skk.ConstantKernel(var) * skk.RBF(ls) + skk.WhiteKernel(noise)
        g_at = GaussianProcessRegressor(k_at, normalize_y=True, optimizer=None, alpha=0.0).fit(X, y)
        m, s = g_at.predict(Xs, return_std=True)
        out["at_lfdkit_optimum"] = {"nlpd": nlpd(ys, m, s**2), "lml": float(g_at.log_marginal_likelihood_value_)}
    return out


# ----------------------------------------------------------------- GPyTorch
def gpytorch_run(X, y, Xs, ys, ls0, iters: int, repeats: int) -> dict[str, Any]:
    import gpytorch

    mu, sd = y.mean(), y.std()
    x = torch.as_tensor(X, dtype=torch.float64)
    t_y = torch.as_tensor((y - mu) / sd, dtype=torch.float64)
    d = X.shape[1]

    class Model(gpytorch.models.ExactGP):
        def __init__(self, x, y, lik):
            super().__init__(x, y, lik)
            self.mean_module = gpytorch.means.ZeroMean()
            self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=d))

        def forward(self, x):
            return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))

    lik = gpytorch.likelihoods.GaussianLikelihood()
    model = Model(x, t_y, lik).double()
    model.covar_module.base_kernel.lengthscale = torch.as_tensor(ls0, dtype=torch.float64)
    model.covar_module.outputscale = VAR0
    lik.noise = NOISE0
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    model.train()
    lik.train()

    def lml_grad():
        model.zero_grad()
        loss = -mll(model(x), t_y)
        loss.backward()

    out: dict[str, Any] = {"lml_grad_s": best_time(lml_grad, repeats), "iters": iters,
                           "mode": "defaults (Cholesky up to N=800, CG/Lanczos above)"}
    opt = torch.optim.Adam(model.parameters(), lr=0.1)
    t = time.perf_counter()
    for _ in range(iters):
        opt.zero_grad()
        loss = -mll(model(x), t_y)
        loss.backward()
        opt.step()
    out["fit_s"] = time.perf_counter() - t
    model.eval()
    lik.eval()
    t = time.perf_counter()
    with torch.no_grad():
        pred = lik(model(torch.as_tensor(Xs, dtype=torch.float64)))
        m, v = pred.mean.numpy() * sd + mu, pred.variance.numpy() * sd**2
    out["predict_s"] = time.perf_counter() - t
    out["nlpd"] = nlpd(ys, m, v)
    return out


# --------------------------------------------------------------------- main
def run_case(key: str, args: argparse.Namespace) -> dict[str, Any]:
    name, make = CASES[key]
    data = make()
    X, y, Xs, ys, ls0 = data["X"], data["y"], data["Xs"], data["ys"], data["ls0"]
    rep = find_replicates(X)
    N, n = X.shape[0], rep.n
    log(f"[{name}] N={N} n={n} d={X.shape[1]}")
    res: dict[str, Any] = {"N": N, "n": n, "d": X.shape[1]}
    big = N > 3000
    t_rep, v_rep, g_rep = lfdkit_lml_grad(X, y, ls0, True, args.repeats)
    t_full, v_full, g_full = lfdkit_lml_grad(X, y, ls0, False, 1 if big else args.repeats)
    res["lfdkit_lml_grad_s"] = {"replicated": t_rep, "full": t_full, "speedup": t_full / t_rep}
    res["replicated_vs_full_rel_diff"] = {
        "lml": abs(v_rep - v_full) / abs(v_full),
        "grad": float(np.max(np.abs(g_rep - g_full)) / np.max(np.abs(g_full))),
    }
    log(f"[{name}] lfdkit LML+grad: replicated {t_rep:.4f} s, full {t_full:.3f} s, x{t_full / t_rep:.0f}; "
        f"rel diff lml {res['replicated_vs_full_rel_diff']['lml']:.1e} grad {res['replicated_vs_full_rel_diff']['grad']:.1e}")
    fr = lfdkit_fit(X, y, Xs, ys, ls0, "auto")
    res["lfdkit_replicated"] = {k: v for k, v in fr.items() if k not in ("mean", "var")}
    log(f"[{name}] lfdkit fit (replicated) {fr['fit_s']:.2f} s, NLPD {fr['nlpd']:.4f}, {fr['kernel']} noise {fr['noise']:.3g}")
    if N <= args.full_fit_max_n:
        ff = lfdkit_fit(X, y, Xs, ys, ls0, "off")
        res["lfdkit_full"] = {k: v for k, v in ff.items() if k not in ("mean", "var")}
        res["lfdkit_full"]["pred_rel_diff_vs_replicated"] = float(
            max(np.max(np.abs(ff["mean"] - fr["mean"])) / np.max(np.abs(ff["mean"])),
                np.max(np.abs(ff["var"] - fr["var"]) / ff["var"])))
        log(f"[{name}] lfdkit fit (full) {ff['fit_s']:.2f} s, NLPD {ff['nlpd']:.4f}")
    if "noise_var" in data:
        fh = lfdkit_fit(X, y, Xs, ys, ls0, "auto", data["noise_var"], data["noise_var_s"])
        res["lfdkit_replicated_true_noise"] = {k: v for k, v in fh.items() if k not in ("mean", "var")}
        log(f"[{name}] lfdkit fit with the true per-sample noise variances {fh['fit_s']:.2f} s, NLPD {fh['nlpd']:.4f}")
    if not args.no_sklearn:
        cap = args.sklearn_maxfun if big else None
        sk = sklearn_run(X, y, Xs, ys, ls0, 1 if big else args.repeats, do_fit=True, maxfun=cap,
                         at=fr if big else None)
        res["sklearn"] = sk
        log(f"[{name}] sklearn LML+grad {sk['lml_grad_s']:.3f} s, fit {sk['fit_s']:.2f} s "
            f"(optimiser capped at {cap} evaluations), NLPD {sk['nlpd']:.4f}, {sk['kernel']}; at lfdkit's optimum: "
            f"{sk.get('at_lfdkit_optimum')}")
        res["fit_speedup_vs_sklearn"] = sk["fit_s"] / fr["fit_s"]
    if not args.no_gpytorch:
        gt = gpytorch_run(X, y, Xs, ys, ls0, args.gpytorch_iters, 1 if big else args.repeats)
        res["gpytorch"] = gt
        log(f"[{name}] gpytorch LML+grad {gt['lml_grad_s']:.3f} s, fit {gt['fit_s']:.2f} s ({gt['iters']} Adam), NLPD {gt['nlpd']:.4f}")
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="a,b,c", help="comma-separated subset of a,b,c")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--gpytorch-iters", type=int, default=50)
    ap.add_argument("--full-fit-max-n", type=int, default=3000, help="largest N for a full-path lfdkit fit")
    ap.add_argument("--sklearn-maxfun", type=int, default=None,
                    help="for N > 3000, cap scikit-learn's optimiser at this many evaluations (its fit time is then "
                         "a lower bound) and also report its NLPD at lfdkit's optimum")
    ap.add_argument("--no-sklearn", action="store_true")
    ap.add_argument("--no-gpytorch", action="store_true")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    args = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(args.threads)
    results: dict[str, Any] = {"benchmark": "replication", "threads": args.threads}
    with threadpool_limits(args.threads):
        for key in args.cases.split(","):
            results[CASES[key][0]] = run_case(key.strip(), args)
            if args.out:
                with open(args.out, "w") as f:
                    json.dump(results, f, indent=1, default=str)
    print(json.dumps(results, default=str))
    return results


if __name__ == "__main__":
    main()
