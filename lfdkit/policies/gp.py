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

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.optimize import OptimResult, bound_hits, maximize
from lfdkit.gp.replication import find_replicates
from lfdkit.gp.threads import small_problem_threads
from lfdkit.policies.base import GPPolicyBase, add_noise_diag, as_2d, pack_raw, unpack_raw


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
        white_var: (n*, m) the part of ``var`` that is white: independent between any two
            distinct query inputs (homoscedastic noise, a per-sample noise vector, White kernel
            terms). ``cov - diag(white_var)`` is the covariance of the *smooth* part of y* (the
            latent function and any correlated task noise), which a via-point conditions
            (:mod:`lfdkit.adaptation.via_points`). ``None``: not declared, taken as 0 (the
            whole predictive is smooth).
    """

    mean: np.ndarray
    var: np.ndarray
    latent_var: np.ndarray
    noise_var: np.ndarray
    cov: np.ndarray | None = None
    latent_cov: np.ndarray | None = None
    white_var: np.ndarray | None = None

    @property
    def std(self) -> np.ndarray:
        """(n*, m) predictive standard deviation sqrt(var)."""
        return np.sqrt(self.var)


def convergence_info(gp: Any, result: OptimResult | None) -> dict[str, Any]:
    """How the hyperparameters of one fitted GP were found, JSON-ready (for ``fit_info``).

    Args:
        gp: the GP at its end point: anything with ``parameters()``, ``log_marginal_likelihood()``
            and ``log_prior()`` (an :class:`~lfdkit.gp.exact.ExactGP` or a subclass).
        result: what :func:`~lfdkit.gp.optimize.maximize` returned, or ``None`` without optimisation.

    Returns:
        the fields of :class:`~lfdkit.gp.optimize.OptimResult` (``success``, ``nit``, ``nfev``,
        ``message``, ``starts``, ``lml_starts``: the objective at the end of each start,
        ``n_failed``; none without optimisation), with ``lml`` the log marginal likelihood
        (3.61) at the end point and, when a free hyperparameter has a prior, ``log_posterior``
        = lml + log prior, the objective that was maximised (``OptimResult.lml``).
    """
    info = {} if result is None else result.to_dict()
    with torch.no_grad():
        lml = float(gp.log_marginal_likelihood())
        info["lml"] = lml
        if any(p.prior is not None for p in gp.parameters()):
            info["log_posterior"] = lml + float(gp.log_prior())
    return info


def output_fit_info(gp: Any, result: OptimResult | None) -> dict[str, Any]:
    """:func:`convergence_info` of one output's GP plus its learnt ``kernel`` (spec) and ``noise``
    (the homoscedastic noise variance, standardised units; ``None`` without one) and, when its
    hyperparameters were optimised, ``at_bounds``: those that ended at a bound
    (:func:`~lfdkit.gp.optimize.bound_hits`, named as in :func:`kernel_parameter_names`)."""
    info = convergence_info(gp, result)
    info["kernel"] = gp.kernel.to_spec()
    info["noise"] = None if gp.noise is None else float(gp.noise.numpy())
    if result is not None:
        named = kernel_parameter_names(gp.kernel)
        if gp.noise is not None:
            named.append(("noise", gp.noise))
        info["at_bounds"] = bound_hits(named)
    return info


def kernel_parameter_names(kernel: Kernel, prefix: str = "kernel") -> list[tuple[str, Any]]:
    """Every hyperparameter of ``kernel`` as ``(name, Parameter)``, named by its place and type,
    e.g. ``kernel.2(compound_symmetry).category_variance`` for the third factor of a product."""
    own = [(name, p) for name, p in kernel.named_parameters() if "." not in name]
    if not kernel.children():
        return [(f"{prefix}({kernel.type_name}).{name}", p) for name, p in own]
    out = [(f"{prefix}.{name}", p) for name, p in own]
    for i, child in enumerate(kernel.children()):
        out += kernel_parameter_names(child, f"{prefix}.{i}")
    return out


def fit_warnings(info: Any, where: str = "") -> list[str]:
    """One line per hyperparameter at a bound anywhere in a policy's ``fit_info`` (every
    ``at_bounds`` list, nested in ``outputs[j]``, ``mean_gp``, ...), for ``fit_info["warnings"]``."""
    lines: list[str] = []
    if isinstance(info, dict):
        for hit in info.get("at_bounds") or []:
            lines.append(f"{where + ': ' if where else ''}{hit['parameter']} = {hit['value']:.4g} is at its "
                         f"{hit['bound']} bound {hit['limit']:.4g}: set by the bound, not by the data "
                         f"(unidentifiable, or the bound is too tight; the optimiser's success does not say)")
        for key, value in info.items():
            if key != "at_bounds" and isinstance(value, (dict, list)):
                lines += fit_warnings(value, f"{where}.{key}" if where else key)
    elif isinstance(info, list):
        for i, value in enumerate(info):
            lines += fit_warnings(value, f"{where}[{i}]")
    return lines


def summed_fit_info(outputs: list[dict[str, Any]]) -> dict[str, float]:
    """``lml`` (and ``log_posterior``, when every output has one) summed over the outputs' fit info."""
    out = {"lml": float(sum(o["lml"] for o in outputs))}
    if outputs and all("log_posterior" in o for o in outputs):
        out["log_posterior"] = float(sum(o["log_posterior"] for o in outputs))
    return out


def white_kernel_var(kernel: Kernel, Xs: np.ndarray) -> np.ndarray:
    """(n*,) the variance that index-dependent terms of ``kernel`` (White, also inside sums and
    products) add at each query input: ``k(x, x)`` minus the covariance of ``x`` with a *copy* of
    itself, which such a term does not see (it is independent between two samples, even at the
    same input). Zeros for a kernel without such terms. The posterior leaves this part as it is
    (a White term has no covariance with the training data), so it is white in the prediction."""
    Xs = np.asarray(Xs, dtype=np.float64)
    if not kernel.depends_on_index:
        return np.zeros(Xs.shape[0])
    with torch.no_grad():
        same = kernel.Kdiag(Xs)
        copy_t = torch.as_tensor(Xs.copy(), dtype=torch.float64)
        rows = [float(kernel.K(copy_t[i:i + 1], copy_t[i:i + 1].clone())[0, 0]) for i in range(Xs.shape[0])]
    return np.clip(same.numpy() - np.asarray(rows), 0.0, None)


class GPPolicy(GPPolicyBase):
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
    _label = "GPPolicy"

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
        super().__init__(optimize, restarts, normalize_y, replication, seed, maxiter, noise_bounds, noise_fixed)
        self.kernel = kernel
        self.noise = float(noise)
        self.gps: list[ExactGP] = []

    # ------------------------------------------------------------------ fit
    def _setup(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None) -> None:
        X = as_2d(X, "X")
        Y = as_2d(Y, "Y")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        self._X, self._Y, self._noise_var = X, Y, self._check_noise_var(noise_var, Y)
        self._set_scaling(Y)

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
        n_factor = self._X.shape[0] if reps is None or self.kernel.depends_on_index else reps.n
        with small_problem_threads(n_factor):  # small matrices: threads only cost time
            for j in range(self._Y.shape[1]):
                gp = ExactGP(self.kernel.copy(), self._new_noise(self.noise), replication=self.replication)
                self._set_gp_data(gp, j, reps)
                _, res = self._optimize(gp, rng)
                gp.fit_posterior()
                self.gps.append(gp)
                outputs.append(output_fit_info(gp, res))
        self.fit_info = {
            "N": int(self._X.shape[0]),
            "n_unique": int(reps.n) if reps is not None else int(self._X.shape[0]),
            # rows merged within the tolerance (not bit-equal to their group's representative)
            "n_snapped": int(reps.snapped) if reps is not None else 0,
            "replication_tol": float(reps.tol) if reps is not None else None,
            "replicated": bool(self.gps[0].replicates is not None),
            "optimized": self.optimize,
            **summed_fit_info(outputs),
            "outputs": outputs,
            "fit_time_s": time.perf_counter() - t0,
        }
        self.fit_info["warnings"] = fit_warnings(self.fit_info)
        return self

    def _optimize(self, gp: Any, rng: np.random.Generator) -> tuple[dict[str, Any], Any]:
        """As the base class, with the closed-form gradient (:meth:`ExactGP.value_and_grad`)
        wherever it applies (autograd elsewhere; the same objective)."""
        if self.optimize:
            res = maximize(gp.objective, gp.parameters(), restarts=self.restarts, seed=rng, maxiter=self.maxiter,
                           value_and_grad=gp.value_and_grad)
            return res.to_dict(), res
        return super()._optimize(gp, rng)

    # -------------------------------------------------------------- predict
    def predict(self, Xs: np.ndarray, full_cov: bool = False, noise_var: np.ndarray | None = None) -> Prediction:
        """Predictive distribution at Xs (n*, d).

        Args:
            full_cov: also return the (m, n*, n*) covariances.
            noise_var: optional per-sample noise variances at Xs, (n*, m) or (n*, 1), original
                units (R** of thesis 6.102, from a heteroscedastic model); added to the noise part.
        """
        Xs, extra = self._query(Xs, noise_var)
        ns, m = extra.shape
        mean = np.empty((ns, m))
        lvar = np.empty((ns, m))
        nvar = np.empty((ns, m))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        white = np.empty((ns, m))
        for j, gp in enumerate(self.gps):
            s2 = self._y_std[j] ** 2
            lp = gp.predict(Xs, full_cov=full_cov)
            mean[:, j] = lp.mean * self._y_std[j] + self._y_mean[j]
            lvar[:, j] = lp.var * s2
            hom = 0.0 if gp.noise is None else float(gp.noise.numpy()) * s2
            nvar[:, j] = hom + extra[:, j]
            white[:, j] = nvar[:, j] + white_kernel_var(gp.kernel, Xs) * s2
            if lcov is not None and lp.cov is not None:
                lcov[j] = lp.cov * s2
        cov = None if lcov is None else add_noise_diag(lcov, nvar)
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov,
                          white_var=white)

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
            **self._settings_spec(),
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle) into ``directory``."""
        from lfdkit.persist import write_policy

        arrays = self._data_arrays()
        assert self._X is not None
        outputs = []
        for j, gp in enumerate(self.gps):
            assert gp.noise is not None
            outputs.append({"kernel": gp.kernel.to_spec(), "noise": float(gp.noise.numpy())})
            # exact raw values, so that a reload predicts bit for bit the same
            arrays[f"raw_kernel_{j}"] = pack_raw(p for _, p in gp.kernel.named_parameters())
            arrays[f"raw_noise_{j}"] = gp.noise.get_raw()
        meta = {
            "policy": self.to_spec(),
            "outputs": outputs,
            "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": self.output_dim},
            "has_noise_var": self._noise_var is not None,
            "fit_info": self._fit_info_json(),
        }
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray], build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by :func:`lfdkit.persist.load_policy`).

        ``build_kernel(mapping)`` builds a kernel from its spec (``lfdkit.build("kernel", .)``).
        ``load_policy`` has checked the arrays and ``outputs`` against each other
        (:func:`lfdkit.persist.check_saved_state`); a missing entry or a raw vector of the wrong
        length is a :class:`DataError` naming the file.
        """
        from lfdkit.errors import DataError
        from lfdkit.persist import saved_raw

        self._load_data(arrays)
        assert self._X is not None and self._Y is not None
        if len(meta["outputs"]) != self._Y.shape[1]:
            raise DataError(f"'outputs' describes {len(meta['outputs'])} outputs, Y has {self._Y.shape[1]}")
        reps = find_replicates(self._X) if self.replication == "auto" else None
        self.gps = []
        for j, out in enumerate(meta["outputs"]):
            kernel = build_kernel(out["kernel"])
            params = [p for _, p in kernel.named_parameters()]
            unpack_raw(params, saved_raw(arrays, f"raw_kernel_{j}", params))
            noise = self._new_noise(out["noise"])
            noise.set_raw(saved_raw(arrays, f"raw_noise_{j}", [noise]))
            gp = ExactGP(kernel, noise, replication=self.replication)
            self._set_gp_data(gp, j, reps)
            gp.fit_posterior()
            self.gps.append(gp)
        self.fit_info = dict(meta.get("fit_info", {}))
