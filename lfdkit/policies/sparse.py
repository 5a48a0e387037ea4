"""The sparse (inducing-point) GP policy pi: X -> Y for many unique inputs (``type: sparse_gp``).

One independent sparse GP per output (:class:`lfdkit.gp.sparse.SparseGP`, Titsias' collapsed
bound), each with its own copy of the kernel (any lfdkit kernel: stationary, SE(3) poses,
integer, categorical, sums and products), its own noise variance and its own M inducing inputs.

Fit, per output:

1. inducing inputs: ``inducing`` training rows chosen by greedy variance
   (:func:`lfdkit.gp.sparse.greedy_variance`, kernel-aware, so it works on poses and codes);
2. hyperparameters and inducing inputs (not in integer or categorical columns) by maximising the
   collapsed bound with L-BFGS-B, on a seeded random subset of ``optimize_rows`` training rows
   (all rows when N is at most that, or with ``optimize_rows: 0``): each evaluation costs about
   4 n M^2 flops, so on 100,000 rows the hyperparameters are learnt from a subset;
3. the posterior q(f) on *all* N rows (one pass, in chunks).

Memory is O(N d + chunk M + M^2): no N x N matrix, so the dense-size guard of exact inference
(:mod:`lfdkit.gp.memory`) does not apply. Units and ``normalize_y`` as :mod:`lfdkit.policies.gp`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.optimize import OptimResult, bound_hits
from lfdkit.gp.sparse import DEFAULT_JITTER, SparseGP, frozen_columns, greedy_variance, timed
from lfdkit.policies.base import GPPolicyBase, add_noise_diag, as_2d, pack_raw, unpack_raw
from lfdkit.policies.gp import Prediction, fit_warnings, kernel_parameter_names
from lfdkit.report.progress import StageProgress

#: a fit on at least this many rows reports its progress (when ``progress``)
PROGRESS_ROWS = 20_000
#: iterations between two progress lines
PROGRESS_EVERY = 10
#: most inducing inputs per output (the task file's bound on ``inducing``; K(Z, Z) is M x M)
MAX_INDUCING = 10_000


class SparseGPPolicy(GPPolicyBase):
    """Sparse GP policy with independent outputs.

    Args:
        kernel: the covariance function (a built :class:`Kernel`), copied for each output; its
            values are the starting point when ``optimize``. A White term is refused.
        noise: homoscedastic noise variance (> 0; standardised units if ``normalize_y``).
        inducing: number M of inducing inputs per output (fewer when the data have fewer
            distinct inputs: then the policy is the exact GP).
        learn_inducing: optimise the inducing inputs with the hyperparameters.
        optimize_rows: hyperparameters are fitted on a seeded random subset of this many rows
            (0: all rows); the posterior always uses every row.
        optimize, normalize_y, seed, maxiter, noise_bounds, noise_fixed: as
            :class:`lfdkit.policies.gp.GPPolicy` (one start: no restarts).
        jitter: relative jitter of K(Z, Z).
        progress: print progress lines (stderr) for fits on at least :data:`PROGRESS_ROWS` rows.
    """

    type_name = "sparse_gp"
    _label = "SparseGPPolicy"

    def __init__(
        self,
        kernel: Kernel,
        noise: float = 0.01,
        inducing: int = 256,
        learn_inducing: bool = True,
        optimize_rows: int = 5000,
        optimize: bool = True,
        normalize_y: bool = True,
        seed: int = 0,
        maxiter: int = 100,
        noise_bounds: tuple[float, float] | None = None,
        noise_fixed: bool = False,
        jitter: float = DEFAULT_JITTER,
        progress: bool = True,
    ):
        super().__init__(optimize, 0, normalize_y, "off", seed, maxiter, noise_bounds, noise_fixed)
        if kernel.depends_on_index:
            raise ValueError("sparse_gp: the kernel has a White term, which inducing points cannot represent; "
                             "use the policy's noise instead")
        if int(inducing) < 1:
            raise ValueError(f"sparse_gp: inducing must be >= 1, got {inducing}")
        if float(noise) <= 0:
            raise ValueError(f"sparse_gp: noise must be > 0, got {noise}")
        self.kernel = kernel
        self.noise = float(noise)
        self.inducing = int(inducing)
        self.learn_inducing = bool(learn_inducing)
        self.optimize_rows = int(optimize_rows)
        self.jitter = float(jitter)
        self.progress = bool(progress)
        self.gps: list[SparseGP] = []

    # ------------------------------------------------------------------ fit
    def _scaled(self, j: int) -> tuple[np.ndarray, np.ndarray | None]:
        assert self._Y is not None
        yj = (self._Y[:, j] - self._y_mean[j]) / self._y_std[j]
        nv = None if self._noise_var is None else self._noise_var[:, j] / self._y_std[j] ** 2
        return yj, nv

    def _new_gp(self, kernel: Kernel, noise: Any, Z: np.ndarray) -> SparseGP:
        assert self._X is not None
        return SparseGP(kernel, noise, Z, learn_inducing=self.learn_inducing,
                        frozen=frozen_columns(kernel, self._X.shape[1]), jitter=self.jitter)

    def fit(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None = None) -> "SparseGPPolicy":
        """Fit on X (N, d) and Y (N, m) (or (N,)); ``noise_var`` (N, m) or (N, 1): optional
        per-sample noise variances in original units, added to the homoscedastic noise."""
        t0 = time.perf_counter()
        X = as_2d(X, "X")
        Y = as_2d(Y, "Y")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        self._X, self._Y, self._noise_var = X, Y, self._check_noise_var(noise_var, Y)
        self._set_scaling(Y)
        N = X.shape[0]
        rng = np.random.default_rng(self.seed)
        sub = np.arange(N)
        if self.optimize and 0 < self.optimize_rows < N:
            sub = np.sort(rng.choice(N, size=self.optimize_rows, replace=False))
        show = StageProgress(self.progress and N >= PROGRESS_ROWS)
        Z = X[greedy_variance(self.kernel, X, self.inducing, rng)]  # the same start for every output
        timings = {"inducing_s": time.perf_counter() - t0, "optimize_s": 0.0, "posterior_s": 0.0}
        self.gps, outputs = [], []
        for j in range(Y.shape[1]):
            yj, nv = self._scaled(j)
            kernel = self.kernel.copy()
            gp = self._new_gp(kernel, self._new_noise(self.noise), Z)
            res = None
            if self.optimize:
                gp.set_data(X[sub], yj[sub], None if nv is None else nv[sub])

                def report(it: int, value: float, seconds: float, j: int = j) -> None:
                    if it % PROGRESS_EVERY == 0:
                        show.note(f"sparse_gp output {j}: iteration {it}/{self.maxiter}, bound {value:.6g} "
                                  f"({seconds:.1f} s)")

                t1 = time.perf_counter()
                res = gp.optimize(self.maxiter, callback=timed(report))
                timings["optimize_s"] += time.perf_counter() - t1
            t1 = time.perf_counter()
            gp.set_data(X, yj, nv)
            gp.fit_posterior()
            with torch.no_grad():
                bound = gp.bound()
            timings["posterior_s"] += time.perf_counter() - t1
            self.gps.append(gp)
            outputs.append(self._output_info(gp, res, bound))
            show.note(f"sparse_gp output {j}: {gp.Z.shape[0]} inducing inputs, bound {bound:.6g} on {N} rows "
                      f"({time.perf_counter() - t0:.1f} s)")
        self.fit_info = {
            "N": int(N),
            "n_inducing": [int(gp.Z.shape[0]) for gp in self.gps],
            "optimize_rows": int(sub.size),
            "optimized": self.optimize,
            "elbo": float(sum(o["elbo"] for o in outputs)),
            "outputs": outputs,
            "fit_time_s": time.perf_counter() - t0,
            "timings_s": timings,
        }
        self.fit_info["warnings"] = fit_warnings(self.fit_info)
        return self

    @staticmethod
    def _output_info(gp: SparseGP, res: OptimResult | None, bound: float) -> dict[str, Any]:
        """One output's fit info: the optimiser's result (its ``lml`` is the bound + log prior on
        the optimisation rows), ``elbo`` (the bound on all rows, a lower bound of the exact log
        marginal likelihood), the learnt ``kernel`` and ``noise``, and ``at_bounds``."""
        info = {} if res is None else res.to_dict()
        info.pop("lml", None)
        if res is not None:
            info["objective"] = res.lml
            named = kernel_parameter_names(gp.kernel) + [("noise", gp.noise)]
            info["at_bounds"] = bound_hits(named)
        info["elbo"] = bound
        info["kernel"] = gp.kernel.to_spec()
        info["noise"] = float(gp.noise.numpy())
        info["n_inducing"] = int(gp.Z.shape[0])
        return info

    # -------------------------------------------------------------- predict
    def predict(self, Xs: np.ndarray, full_cov: bool = False, noise_var: np.ndarray | None = None) -> Prediction:
        """Predictive distribution at Xs (n*, d) (original units); ``noise_var``: extra noise
        variances at Xs, (n*, m) or (n*, 1), added to the noise part (thesis 6.102)."""
        Xs, extra = self._query(Xs, noise_var)
        ns, m = extra.shape
        mean, lvar, nvar = np.empty((ns, m)), np.empty((ns, m)), np.empty((ns, m))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        for j, gp in enumerate(self.gps):
            s2 = self._y_std[j] ** 2
            lp = gp.predict(Xs, full_cov=full_cov)
            mean[:, j] = lp.mean * self._y_std[j] + self._y_mean[j]
            lvar[:, j] = lp.var * s2
            nvar[:, j] = float(gp.noise.numpy()) * s2 + extra[:, j]
            if lcov is not None and lp.cov is not None:
                lcov[j] = lp.cov * s2
        cov = None if lcov is None else add_noise_diag(lcov, nvar)
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov,
                          white_var=nvar.copy())

    def elbo(self) -> float:
        """Sum over outputs of the collapsed bound on all rows (standardised units)."""
        return float(sum(gp.bound() for gp in self.gps))

    # ----------------------------------------------------------- save/load
    def to_spec(self) -> dict[str, Any]:
        """The policy's task-file mapping; after fit, with the learnt values of output 0."""
        kernel = self.gps[0].kernel if self.gps else self.kernel
        noise = float(self.gps[0].noise.numpy()) if self.gps else self.noise
        spec = self._settings_spec(inducing=self.inducing, learn_inducing=self.learn_inducing,
                                   optimize_rows=self.optimize_rows, jitter=self.jitter, progress=self.progress)
        for name in ("restarts", "replication"):
            spec.pop(name)
        return {"type": self.type_name, "kernel": kernel.to_spec(), "noise": noise, **spec}

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle): the data, each output's kernel,
        noise and inducing inputs ``Z_j`` (M_j, d), exactly (raw values)."""
        from lfdkit.persist import write_policy

        arrays = self._data_arrays()
        assert self._X is not None
        outputs = []
        for j, gp in enumerate(self.gps):
            outputs.append({"kernel": gp.kernel.to_spec(), "noise": float(gp.noise.numpy()),
                            "n_inducing": int(gp.Z.shape[0])})
            arrays[f"raw_kernel_{j}"] = pack_raw(p for _, p in gp.kernel.named_parameters())
            arrays[f"raw_noise_{j}"] = gp.noise.get_raw()
            arrays[f"Z_{j}"] = gp.Z.detach().numpy().copy()
        meta = {
            "policy": self.to_spec(),
            "outputs": outputs,
            "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": self.output_dim},
            "has_noise_var": self._noise_var is not None,
            "fit_info": self._fit_info_json(),
        }
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray], build_kernel: Any) -> None:
        """Restore a state written by :meth:`save` (called by :func:`lfdkit.persist.load_policy`);
        the posterior is recomputed from the saved data, kernel, noise and inducing inputs. A
        missing or malformed entry is a :class:`DataError` naming the file."""
        from lfdkit.errors import DataError
        from lfdkit.persist import ARRAYS_FILE, saved_raw

        self._load_data(arrays)
        assert self._X is not None and self._Y is not None
        if len(meta["outputs"]) != self._Y.shape[1]:
            raise DataError(f"'outputs' describes {len(meta['outputs'])} outputs, Y has {self._Y.shape[1]}")
        self.gps = []
        for j, out in enumerate(meta["outputs"]):
            kernel = build_kernel(out["kernel"])
            params = [p for _, p in kernel.named_parameters()]
            unpack_raw(params, saved_raw(arrays, f"raw_kernel_{j}", params))
            noise = self._new_noise(out["noise"])
            noise.set_raw(saved_raw(arrays, f"raw_noise_{j}", [noise]))
            Z = np.asarray(arrays[f"Z_{j}"], dtype=np.float64)
            if (Z.ndim != 2 or Z.shape[1] != self._X.shape[1] or not 1 <= Z.shape[0] <= MAX_INDUCING
                    or not np.isfinite(Z).all()):
                raise DataError(f"{getattr(arrays, 'source', '') or ARRAYS_FILE}: array 'Z_{j}' (inducing inputs) "
                                f"must be finite with shape (M, {self._X.shape[1]}), 1 <= M <= {MAX_INDUCING}, "
                                f"got {Z.shape}")
            gp = self._new_gp(kernel, noise, Z)
            yj, nv = self._scaled(j)
            gp.set_data(self._X, yj, nv)
            gp.fit_posterior()
            self.gps.append(gp)
        self.fit_info = dict(meta.get("fit_info", {}))
