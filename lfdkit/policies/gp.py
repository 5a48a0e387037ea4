"""The exact Gaussian-process policy pi: X -> Y (thesis ch. 3 and 6.1, 6.5).

One independent exact GP per output, each with its own copy of the kernel and its own
noise variance, hyperparameters by maximising the log marginal likelihood (thesis 3.61-3.62)
with L-BFGS-B and restarts, replicated inputs exploited exactly (thesis 6.5).

Units: with ``normalize_y`` (default) each output is standardised (mean 0, std 1, as
scikit-learn's ``normalize_y``) before fitting, and the kernel variance and ``noise`` refer to
the standardised output; predictions are returned in the original units. A per-sample noise
vector from a heteroscedastic model (``fit(..., noise_var=)``) is always in original units.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.inputs import as_design
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.optimize import maximize
from lfdkit.gp.params import DEFAULT_BOUNDS, Parameter
from lfdkit.gp.replication import find_replicates


@dataclass
class Prediction:
    """Predictive distribution of the policy at n* query inputs, m outputs (original units).

    Attributes:
        mean: (n*, m) predictive mean.
        var: (n*, m) predictive variance of a new observation y* = latent_var + noise_var
            (thesis 6.102: K** + R** - ...).
        latent_var: (n*, m) variance of the latent function f*.
        noise_var: (n*, m) the noise part (homoscedastic noise + any per-sample noise given).
        cov: (m, n*, n*) full covariance of y* (latent_cov + diag(noise_var)), only with full_cov.
        latent_cov: (m, n*, n*) full covariance of f*, only with full_cov.
    """

    mean: np.ndarray
    var: np.ndarray
    latent_var: np.ndarray
    noise_var: np.ndarray
    cov: np.ndarray | None = None
    latent_cov: np.ndarray | None = None

    @property
    def std(self) -> np.ndarray:
        """(n*, m) predictive standard deviation sqrt(var)."""
        return np.sqrt(self.var)


def _as_2d(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (N, k), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} has non-finite values")
    return a


class GPPolicy:
    """Exact GP policy with independent outputs.

    Args:
        kernel: the covariance function (a built :class:`Kernel`); copied for each output;
            its hyperparameter values are the starting point when ``optimize``.
        noise: homoscedastic noise variance (standardised units if ``normalize_y``); starting
            point when ``optimize``.
        optimize: fit hyperparameters by maximising the log marginal likelihood.
        restarts: extra random starts of L-BFGS-B per output.
        normalize_y: standardise each output before fitting.
        replication: ``"auto"`` exploits replicated inputs (thesis 6.5), ``"off"`` does not.
        seed: seed of the restarts.
        maxiter: L-BFGS-B iteration limit per start.
        noise_bounds: bounds of the noise variance; noise_fixed: never optimise the noise.
    """

    type_name = "gp"

    def __init__(
        self,
        kernel: Kernel,
        noise: float = 0.01,
        optimize: bool = True,
        restarts: int = 3,
        normalize_y: bool = True,
        replication: str = "auto",
        seed: int = 0,
        maxiter: int = 200,
        noise_bounds: tuple[float, float] | None = None,
        noise_fixed: bool = False,
    ):
        if replication not in ("auto", "off"):
            raise ValueError(f"replication must be 'auto' or 'off', got {replication!r}")
        self.kernel = kernel
        self.noise = float(noise)
        self.optimize = bool(optimize)
        self.restarts = int(restarts)
        self.normalize_y = bool(normalize_y)
        self.replication = replication
        self.seed = int(seed)
        self.maxiter = int(maxiter)
        self.noise_bounds = None if noise_bounds is None else (float(noise_bounds[0]), float(noise_bounds[1]))
        self.noise_fixed = bool(noise_fixed)
        self.gps: list[ExactGP] = []
        self.fit_info: dict[str, Any] = {}
        self._X: np.ndarray | None = None
        self._Y: np.ndarray | None = None
        self._noise_var: np.ndarray | None = None
        self._y_mean = np.zeros(0)
        self._y_std = np.ones(0)

    # ------------------------------------------------------------------ fit
    @property
    def is_fitted(self) -> bool:
        return bool(self.gps)

    @property
    def input_dim(self) -> int:
        return 0 if self._X is None else int(self._X.shape[1])

    @property
    def output_dim(self) -> int:
        return 0 if self._Y is None else int(self._Y.shape[1])

    def _new_noise(self, value: float) -> Parameter:
        return Parameter(value, bounds=self.noise_bounds, fixed=self.noise_fixed)

    def _setup(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None) -> None:
        X = _as_2d(X, "X")
        Y = _as_2d(Y, "Y")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        if noise_var is not None:
            noise_var = _as_2d(noise_var, "noise_var")
            if noise_var.shape[1] == 1 and Y.shape[1] > 1:
                noise_var = np.repeat(noise_var, Y.shape[1], axis=1)
            if noise_var.shape != Y.shape or np.any(noise_var < 0):
                raise ValueError(f"noise_var must be >= 0 with the shape of Y {Y.shape}, got {noise_var.shape}")
        self._X, self._Y, self._noise_var = X, Y, noise_var
        if self.normalize_y:
            self._y_mean = Y.mean(axis=0)
            std = Y.std(axis=0)
            self._y_std = np.where(std < 10 * np.finfo(np.float64).eps, 1.0, std)
        else:
            self._y_mean = np.zeros(Y.shape[1])
            self._y_std = np.ones(Y.shape[1])

    def _set_gp_data(self, gp: ExactGP, j: int, reps: Any) -> None:
        assert self._X is not None and self._Y is not None
        yj = (self._Y[:, j] - self._y_mean[j]) / self._y_std[j]
        nv = None if self._noise_var is None else self._noise_var[:, j] / self._y_std[j] ** 2
        gp.set_data(self._X, yj, noise_var=nv, replicates=reps)

    def fit(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None = None) -> "GPPolicy":
        """Fit on X (N, d) and Y (N, m) (or (N,)).

        Args:
            noise_var: optional per-sample noise variances (N, m) or (N, 1), original units,
                e.g. from a heteroscedastic model; added to the homoscedastic ``noise``.
        """
        t0 = time.perf_counter()
        self._setup(X, Y, noise_var)
        assert self._X is not None and self._Y is not None
        reps = find_replicates(self._X) if self.replication == "auto" else None
        rng = np.random.default_rng(self.seed)
        self.gps = []
        outputs = []
        for j in range(self._Y.shape[1]):
            gp = ExactGP(self.kernel.copy(), self._new_noise(self.noise), replication=self.replication)
            self._set_gp_data(gp, j, reps)
            info: dict[str, Any] = {}
            if self.optimize:
                res = maximize(gp.objective, gp.parameters(), restarts=self.restarts, seed=rng, maxiter=self.maxiter)
                info.update(res.to_dict())
            else:
                with torch.no_grad():
                    info["lml"] = float(gp.log_marginal_likelihood())
            gp.fit_posterior()
            self.gps.append(gp)
            assert gp.noise is not None
            info["kernel"] = gp.kernel.to_spec()
            info["noise"] = float(gp.noise.numpy())
            outputs.append(info)
        self.fit_info = {
            "N": int(self._X.shape[0]),
            "n_unique": int(reps.n) if reps is not None else int(self._X.shape[0]),
            "replicated": bool(self.gps[0].replicates is not None),
            "optimized": self.optimize,
            "lml": float(sum(o["lml"] for o in outputs)),
            "outputs": outputs,
            "fit_time_s": time.perf_counter() - t0,
        }
        return self

    # -------------------------------------------------------------- predict
    def predict(self, Xs: np.ndarray, full_cov: bool = False, noise_var: np.ndarray | None = None) -> Prediction:
        """Predictive distribution at Xs (n*, d).

        Args:
            full_cov: also return the (m, n*, n*) covariances.
            noise_var: optional per-sample noise variances at Xs, (n*, m) or (n*, 1), original
                units (R** of thesis 6.102, from a heteroscedastic model); added to the noise part.
        """
        if not self.gps:
            raise RuntimeError("GPPolicy.predict before fit")
        Xs = _as_2d(as_design(self, Xs), "Xs")  # a mapping name -> values uses the input schema
        if Xs.shape[1] != self.input_dim:
            raise ValueError(f"Xs has {Xs.shape[1]} columns, the policy was fitted on {self.input_dim}")
        ns, m = Xs.shape[0], len(self.gps)
        extra = np.zeros((ns, m))
        if noise_var is not None:
            extra = np.broadcast_to(_as_2d(noise_var, "noise_var"), (ns, m)).astype(np.float64)
        mean = np.empty((ns, m))
        lvar = np.empty((ns, m))
        nvar = np.empty((ns, m))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        for j, gp in enumerate(self.gps):
            s2 = self._y_std[j] ** 2
            lp = gp.predict(Xs, full_cov=full_cov)
            mean[:, j] = lp.mean * self._y_std[j] + self._y_mean[j]
            lvar[:, j] = lp.var * s2
            hom = 0.0 if gp.noise is None else float(gp.noise.numpy()) * s2
            nvar[:, j] = hom + extra[:, j]
            if lcov is not None and lp.cov is not None:
                lcov[j] = lp.cov * s2
        cov = None
        if lcov is not None:
            cov = lcov.copy()
            idx = np.arange(ns)
            cov[:, idx, idx] += nvar.T
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov)

    def __call__(self, Xs: np.ndarray) -> np.ndarray:
        """The predictive mean (n*, m)."""
        return self.predict(Xs).mean

    def log_marginal_likelihood(self) -> float:
        """Sum over outputs of log p(y_j | X) at the current hyperparameters (standardised units)."""
        with torch.no_grad():
            return float(sum(float(gp.log_marginal_likelihood()) for gp in self.gps))

    # ----------------------------------------------------------- save/load
    def to_spec(self) -> dict[str, Any]:
        """The policy's task-file mapping; after fit, with the learnt values of output 0."""
        kernel = self.gps[0].kernel if self.gps else self.kernel
        noise = float(self.gps[0].noise.numpy()) if self.gps and self.gps[0].noise is not None else self.noise
        return {
            "type": self.type_name,
            "kernel": kernel.to_spec(),
            "noise": noise,
            "optimize": self.optimize,
            "restarts": self.restarts,
            "normalize_y": self.normalize_y,
            "replication": self.replication,
            "noise_fixed": self.noise_fixed,
            "noise_bounds": list(self.noise_bounds or DEFAULT_BOUNDS),
            "maxiter": self.maxiter,
            "seed": self.seed,
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle) into ``directory``."""
        from lfdkit.persist import write_policy

        if not self.gps or self._X is None or self._Y is None:
            raise RuntimeError("GPPolicy.save before fit")
        outputs = []
        arrays: dict[str, np.ndarray] = {"X": self._X, "Y": self._Y, "y_mean": self._y_mean, "y_std": self._y_std}
        if self._noise_var is not None:
            arrays["noise_var"] = self._noise_var
        for j, gp in enumerate(self.gps):
            assert gp.noise is not None
            outputs.append({"kernel": gp.kernel.to_spec(), "noise": float(gp.noise.numpy())})
            # exact raw values, so that a reload predicts bit for bit the same
            arrays[f"raw_kernel_{j}"] = np.concatenate([p.get_raw() for _, p in gp.kernel.named_parameters()] or [np.zeros(0)])
            arrays[f"raw_noise_{j}"] = gp.noise.get_raw()
        meta = {
            "policy": self.to_spec(),
            "outputs": outputs,
            "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": self.output_dim},
            "has_noise_var": self._noise_var is not None,
            "fit_info": json.loads(json.dumps(self.fit_info, default=float)),
        }
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray], build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by :func:`lfdkit.persist.load_policy`).

        ``build_kernel(mapping)`` builds a kernel from its spec (``lfdkit.build("kernel", .)``).
        """
        self._X = np.asarray(arrays["X"], dtype=np.float64)
        self._Y = np.asarray(arrays["Y"], dtype=np.float64)
        self._noise_var = np.asarray(arrays["noise_var"]) if "noise_var" in arrays else None
        self._y_mean = np.asarray(arrays["y_mean"], dtype=np.float64)
        self._y_std = np.asarray(arrays["y_std"], dtype=np.float64)
        reps = find_replicates(self._X) if self.replication == "auto" else None
        self.gps = []
        for j, out in enumerate(meta["outputs"]):
            kernel = build_kernel(out["kernel"])
            raw = np.asarray(arrays[f"raw_kernel_{j}"], dtype=np.float64)
            i = 0
            for _, p in kernel.named_parameters():
                p.set_raw(raw[i:i + p.size])
                i += p.size
            noise = self._new_noise(out["noise"])
            noise.set_raw(np.asarray(arrays[f"raw_noise_{j}"]))
            gp = ExactGP(kernel, noise, replication=self.replication)
            self._set_gp_data(gp, j, reps)
            gp.fit_posterior()
            self.gps.append(gp)
        self.fit_info = dict(meta.get("fit_info", {}))

    @classmethod
    def load(cls, directory: str | Path) -> "GPPolicy":
        """Load a policy saved by :meth:`save` (through ``lfdkit.build``)."""
        from lfdkit.persist import load_policy

        policy = load_policy(directory)
        if not isinstance(policy, cls):
            raise TypeError(f"{directory} holds a {type(policy).__name__}, not a {cls.__name__}")
        return policy
