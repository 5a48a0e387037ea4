"""GP policy trained on values and/or derivative observations, predicting both (thesis 6.1.2).

One independent exact GP per output (as :class:`lfdkit.policies.gp.GPPolicy`), each on the joint
value/derivative covariance (6.22) of :mod:`lfdkit.gp.derivatives`, with its own kernel copy,
value noise and derivative noise, learnt by maximising the log marginal likelihood (3.61).

Derivative observations dY (Nd, m) are partial derivatives of the outputs with respect to one
input column (``derivative_dim``, default 0, the phase or time), at inputs dX (Nd, d).

Units: with ``normalize_y`` (default) each output y_j is standardised with the mean and standard
deviation of its *values* (y - mu_j) / s_j, so its derivatives become dy_j / s_j (no shift);
``noise`` is in standardised units^2 and ``derivative_noise`` in (standardised units per input
unit)^2. Predictions are in original units: values in output units, derivatives in output units
per input unit. For a phase input s = t / T, a velocity dy/dt given as data must be multiplied by
the demonstration's duration T (dy/ds = T dy/dt); a predicted dy/ds divided by T gives dy/dt.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lfdkit.errors import SpecError
from lfdkit.gp.derivatives import VALUE, DerivativeGP, derivative_problems, supported_kernels
from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.optimize import bound_hits, combine_results, maximize
from lfdkit.gp.params import DEFAULT_BOUNDS, Parameter
from lfdkit.inputs import as_design
from lfdkit.policies.base import GPPolicyBase, add_noise_diag, as_2d, pack_raw, unpack_raw
from lfdkit.policies.gp import Prediction, fit_warnings, output_fit_info, summed_fit_info


def _check_kernel(kernel: Kernel, dim: int) -> None:
    """A :class:`SpecError` when ``kernel`` cannot be differentiated with respect to input column
    ``dim`` (checked when the policy is built, and again when ``fit`` sets another column)."""
    problems = derivative_problems(kernel, dim)
    if problems:
        raise SpecError([
            f"gp_derivative policy setting 'kernel': derivatives with respect to input column {dim} "
            f"(derivative_dim) need a kernel with derivatives on that column, but {'; '.join(problems)}. "
            f"Kernels with derivatives: {supported_kernels()}; a kernel without them may act on the other "
            f"input columns only (active_dims)"
        ])


class DerivativeGPPolicy(GPPolicyBase):
    """Exact GP policy with derivative observations and derivative predictions.

    Args:
        kernel: covariance function (copied per output); needs derivative rules in the column
            ``derivative_dim`` (built in: se, matern nu=2.5, rq, linear, constant, sum, product, anova),
            else a :class:`~lfdkit.errors.SpecError` when the policy is built (or when ``fit``'s
            ``derivative_dim`` names a column the kernel cannot differentiate).
        noise: value noise variance (standardised units if ``normalize_y``); start value.
        derivative_noise: derivative noise variance (standardised units per input unit, squared).
        derivative_dim: input column the derivative observations/predictions refer to.
        optimize, restarts, normalize_y, replication, seed, maxiter, noise_bounds, noise_fixed:
            as :class:`lfdkit.policies.gp.GPPolicy`.
        derivative_noise_bounds, derivative_noise_fixed: the same for ``derivative_noise``.
        warm_start: when optimising with values and derivatives, also start each output from a
            fit on its values alone, the derivative noise at the residual of the derivative data
            about it (see :meth:`_warm_start`), and keep the better of the two fits.
    """

    takes_derivatives = True  #: fit(X, Y, dY=, dX=, derivative_dim=) (lfdkit.contracts.Policy)

    type_name = "gp_derivative"
    _label = "DerivativeGPPolicy"

    def __init__(
        self,
        kernel: Kernel,
        noise: float = 0.01,
        derivative_noise: float = 0.01,
        derivative_dim: int | None = None,
        optimize: bool = True,
        restarts: int = 3,
        normalize_y: bool = True,
        replication: str = "auto",
        seed: int = 0,
        maxiter: int = 200,
        noise_bounds: tuple[float, float] | None = None,
        noise_fixed: bool = False,
        derivative_noise_bounds: tuple[float, float] | None = None,
        derivative_noise_fixed: bool = False,
        warm_start: bool = True,
    ):
        super().__init__(optimize, restarts, normalize_y, replication, seed, maxiter, noise_bounds, noise_fixed)
        if derivative_dim is not None:
            # given: check now; else the column is set at fit (the pipeline passes the task's
            # ``derivatives.wrt``) and checked there, defaulting to column 0
            if int(derivative_dim) < 0:
                raise ValueError("derivative_dim must be an input column >= 0")
            _check_kernel(kernel, int(derivative_dim))
        self.kernel = kernel
        self.noise = float(noise)
        self.derivative_noise = float(derivative_noise)
        self.derivative_dim = 0 if derivative_dim is None else int(derivative_dim)
        self.derivative_noise_bounds = (
            None if derivative_noise_bounds is None else (float(derivative_noise_bounds[0]), float(derivative_noise_bounds[1]))
        )
        self.derivative_noise_fixed = bool(derivative_noise_fixed)
        self.warm_start = bool(warm_start)
        self.gps: list[DerivativeGP] = []
        self._dX: np.ndarray | None = None
        self._dY: np.ndarray | None = None

    # ------------------------------------------------------------------ fit
    def _setup(self, X: np.ndarray, Y: np.ndarray, dY: np.ndarray | None, dX: np.ndarray | None,
               noise_var: np.ndarray | None) -> None:
        X = as_2d(X, "X")
        Y = as_2d(Y, "Y")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        d, m = X.shape[1], Y.shape[1]
        if self.derivative_dim >= d:
            raise ValueError(f"derivative_dim {self.derivative_dim} is not an input column (inputs have {d})")
        if dY is not None:
            dY = as_2d(dY, "dY", cols=m, nan_marks="a missing derivative")
            dX = X if dX is None else as_2d(dX, "dX", cols=d)
            if dX.shape[0] != dY.shape[0]:
                raise ValueError(f"dX has {dX.shape[0]} rows but dY has {dY.shape[0]}")
        elif dX is not None:
            raise ValueError("dX given without dY")
        noise_var = self._check_noise_var(noise_var, Y)
        self._X, self._Y, self._dX, self._dY, self._noise_var = X, Y, dX, dY, noise_var
        self._set_scaling(Y)

    def _set_gp_data(self, gp: DerivativeGP, j: int) -> None:
        assert self._X is not None and self._Y is not None
        s, mu = self._y_std[j], self._y_mean[j]
        yj = (self._Y[:, j] - mu) / s
        dXj, dyj = None, None
        if self._dY is not None and self._dX is not None:
            keep = np.isfinite(self._dY[:, j])  # NaN: no derivative of output j there
            if keep.any():
                dXj, dyj = self._dX[keep], self._dY[keep, j] / s
        nv = None if self._noise_var is None else self._noise_var[:, j] / s**2
        gp.set_observations(self._X, yj, dX=dXj, dy=dyj, dims=self.derivative_dim, noise_var=nv)

    def _new_gp(self, kernel: Kernel, noise: float | None = None, derivative_noise: float | None = None) -> DerivativeGP:
        noise_p = self._new_noise(self.noise if noise is None else noise)
        dnoise_p = Parameter(self.derivative_noise if derivative_noise is None else derivative_noise,
                             bounds=self.derivative_noise_bounds, fixed=self.derivative_noise_fixed)
        return DerivativeGP(kernel, noise_p, dnoise_p, replication=self.replication)

    def _warm_start(self, j: int, rng: np.random.Generator) -> tuple[Kernel, float | None, float | None, dict[str, Any]]:
        """An extra starting point of output j's joint fit: hyperparameters fitted on the values
        alone, and the derivative noise at the mean squared residual of the derivative data about
        the derivative of that fit (standardised units). From the given start alone, a derivative
        noise far below the spread of the derivative data (e.g. velocities of unaligned
        demonstrations at one phase) can send L-BFGS-B to the degenerate all-noise optimum (and
        the other way round on other data), so both are tried and the better kept."""
        assert self._X is not None and self._Y is not None
        keep = np.zeros(0, dtype=bool) if self._dY is None else np.isfinite(self._dY[:, j])
        if not (self.optimize and self.warm_start and self._X.shape[0] >= 3 and keep.any()):
            return self.kernel.copy(), None, None, {}
        gp = self._new_gp(self.kernel.copy())
        s, mu = self._y_std[j], self._y_mean[j]
        nv = None if self._noise_var is None else self._noise_var[:, j] / s**2
        gp.set_observations(self._X, (self._Y[:, j] - mu) / s, noise_var=nv)
        res = maximize(gp.objective, gp.parameters(), restarts=self.restarts, seed=rng, maxiter=self.maxiter)
        assert self._dX is not None and gp.noise is not None
        gp.fit_posterior()
        pred = gp.predict_at(self._dX[keep], self.derivative_dim).mean
        resid = float(np.mean((self._dY[keep, j] / s - pred) ** 2))
        lo, hi = self.derivative_noise_bounds or DEFAULT_BOUNDS
        dnoise = None if self.derivative_noise_fixed else float(np.clip(resid, lo * 1.01, hi / 1.01))
        with torch.no_grad():
            info = {"values_only_lml": float(gp.log_marginal_likelihood()), "derivative_residual": resid}
        return gp.base.copy(), float(gp.noise.numpy()), dnoise, info

    def check_derivative_dim(self, dim: int) -> None:
        """Raise :class:`SpecError` when the kernel has no derivatives on input column ``dim``."""
        _check_kernel(self.kernel, int(dim))

    def fit(
        self,
        X: np.ndarray,
        Y: np.ndarray,
        dY: np.ndarray | None = None,
        dX: np.ndarray | None = None,
        noise_var: np.ndarray | None = None,
        derivative_dim: int | None = None,
    ) -> "DerivativeGPPolicy":
        """Fit on values Y (N, m) at X (N, d) and optional derivatives dY (Nd, m) of every output
        with respect to input column ``derivative_dim`` at dX (Nd, d) (default: dX = X).

        Args:
            dY: derivatives in output units per unit of that input column; NaN where an output
                has no derivative observation (e.g. an output without a velocity channel).
            noise_var: optional per-sample noise variances of the values (N, m) or (N, 1),
                original units, added to ``noise``.
            derivative_dim: overrides the policy's ``derivative_dim`` (e.g. set by the pipeline
                from the column of the task input the derivatives refer to); saved with it.
        """
        t0 = time.perf_counter()
        dim = self.derivative_dim if derivative_dim is None else int(derivative_dim)
        if dim < 0:
            raise ValueError("derivative_dim must be an input column >= 0")
        _check_kernel(self.kernel, dim)
        self.derivative_dim = dim
        self._setup(X, Y, dY, dX, noise_var)
        assert self._X is not None and self._Y is not None
        rng = np.random.default_rng(self.seed)
        self.gps, outputs = [], []
        for j in range(self._Y.shape[1]):
            gp = self._new_gp(self.kernel.copy())
            self._set_gp_data(gp, j)
            _, res = self._optimize(gp, rng)
            warm: dict[str, Any] = {}
            if res is not None:
                kernel, noise0, dnoise0, warm = self._warm_start(j, rng)
                if warm:  # one more start, from the values-only fit; the better end point is kept
                    gw = self._new_gp(kernel, noise0, dnoise0)
                    self._set_gp_data(gw, j)
                    rw = maximize(gw.objective, gw.parameters(), restarts=0, seed=rng, maxiter=self.maxiter)
                    with torch.no_grad():  # the log marginal likelihood; the choice is by the objective
                        warm.update(lml=float(gw.log_marginal_likelihood()), chosen=rw.lml > res.lml)
                    if warm["chosen"]:
                        gp = gw
                    res = combine_results([res, rw], best=1 if warm["chosen"] else 0)
            gp.fit_posterior()
            self.gps.append(gp)
            info = output_fit_info(gp, res)
            info["derivative_noise"] = float(gp.derivative_noise.numpy())
            if res is not None:
                info["at_bounds"] += bound_hits([("derivative_noise", gp.derivative_noise)])
            if warm:
                info["warm_start"] = warm
            outputs.append(info)
        g0 = self.gps[0]
        assert g0.X is not None
        self.fit_info = {
            "N": int(self._X.shape[0]),
            "N_derivative": 0 if self._dY is None else int(np.isfinite(self._dY).any(axis=1).sum()),
            "derivative_dim": self.derivative_dim,
            "n_unique": int(g0.replicates.n) if g0.replicates is not None else int(g0.X.shape[0]),
            "replicated": g0.replicates is not None,
            "optimized": self.optimize,
            **summed_fit_info(outputs),
            "outputs": outputs,
            "fit_time_s": time.perf_counter() - t0,
        }
        self.fit_info["warnings"] = fit_warnings(self.fit_info)
        return self

    def log_marginal_likelihood(self) -> float:
        """Sum over outputs of log p(y_j, dy_j | X, dX) (standardised units)."""
        with torch.no_grad():
            return float(sum(float(gp.log_marginal_likelihood()) for gp in self.gps))

    # -------------------------------------------------------------- predict
    def _predict(self, Xs: np.ndarray, order: int, full_cov: bool, noise_var: np.ndarray | None) -> Prediction:
        Xs, extra = self._query(Xs, noise_var)
        ns, m = extra.shape
        mean, lvar, nvar = np.empty((ns, m)), np.empty((ns, m)), np.empty((ns, m))
        lcov = np.empty((m, ns, ns)) if full_cov else None
        for j, gp in enumerate(self.gps):
            s = self._y_std[j]
            lp = gp.predict_at(Xs, order, full_cov=full_cov)
            mean[:, j] = lp.mean * s + (self._y_mean[j] if order == VALUE else 0.0)
            lvar[:, j] = lp.var * s**2
            assert gp.noise is not None
            # noise of a new observation: value noise, or the derivative noise of derivative_dim
            # (no noise model for derivatives wrt other columns: 0)
            hom = gp.noise if order == VALUE else gp.derivative_noise if order == self.derivative_dim else None
            nvar[:, j] = (0.0 if hom is None else float(hom.numpy()) * s**2) + extra[:, j]
            if lcov is not None and lp.cov is not None:
                lcov[j] = lp.cov * s**2
        cov = None if lcov is None else add_noise_diag(lcov, nvar)
        return Prediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, cov=cov, latent_cov=lcov,
                          white_var=nvar.copy())

    def predict(self, Xs: np.ndarray, full_cov: bool = False, noise_var: np.ndarray | None = None) -> Prediction:
        """Predictive distribution of the values at Xs (n*, d), original units (as ``GPPolicy``)."""
        return self._predict(Xs, VALUE, full_cov, noise_var)

    def predict_derivative(self, Xs: np.ndarray, dim: int | None = None, full_cov: bool = False) -> Prediction:
        """Predictive distribution of dY/dx_dim at Xs (n*, d) (default ``dim``: ``derivative_dim``),
        original units (output units per input unit), thesis (6.19)-(6.20).

        ``mean`` is the derivative of the posterior mean; ``latent_var`` the variance of df/dx;
        ``var`` adds the derivative noise (the variance of a new derivative observation) for
        ``dim == derivative_dim`` (for other columns, which have no noise model, ``var = latent_var``).
        """
        dim = self.derivative_dim if dim is None else int(dim)
        if not 0 <= dim < max(self.input_dim, 1):
            raise ValueError(f"dim {dim} is not an input column (inputs have {self.input_dim})")
        return self._predict(Xs, dim, full_cov, None)

    def predict_with_derivative(self, Xs: np.ndarray, dim: int | None = None) -> dict[str, np.ndarray]:
        """Joint latent posterior of each output and its derivative wrt input ``dim`` at Xs (n*, d).

        Returns (original units) ``mean`` (n*, m), ``derivative_mean`` (n*, m) and ``cov``
        (n*, m, 2, 2): per input and output the covariance of (f, df/dx_dim), whose off-diagonal
        is their cross-covariance (noise not included), e.g. for a position/velocity reference.
        """
        if not self.gps:
            raise RuntimeError("DerivativeGPPolicy.predict before fit")
        dim = self.derivative_dim if dim is None else int(dim)
        Xs = as_2d(as_design(self, Xs), "Xs")
        if Xs.shape[1] != self.input_dim or not 0 <= dim < self.input_dim:
            raise ValueError(f"Xs must have {self.input_dim} columns and dim be one of them")
        ns, m = Xs.shape[0], len(self.gps)
        mean, dmean, cov = np.empty((ns, m)), np.empty((ns, m)), np.empty((ns, m, 2, 2))
        for j, gp in enumerate(self.gps):
            out = gp.predict_value_and_derivative(Xs, dim)
            s = self._y_std[j]
            mean[:, j] = out["mean"][:, 0] * s + self._y_mean[j]
            dmean[:, j] = out["mean"][:, 1] * s
            cov[:, j] = out["cov"] * s**2
        return {"mean": mean, "derivative_mean": dmean, "cov": cov}

    # ----------------------------------------------------------- save/load
    def to_spec(self) -> dict[str, Any]:
        """The task-file mapping; after fit, with the learnt values of output 0."""
        g = self.gps[0] if self.gps else None
        return {
            "type": self.type_name,
            "kernel": (g.base if g else self.kernel).to_spec(),
            "noise": float(g.noise.numpy()) if g and g.noise is not None else self.noise,
            "derivative_noise": float(g.derivative_noise.numpy()) if g else self.derivative_noise,
            "derivative_dim": self.derivative_dim,
            **self._settings_spec(
                derivative_noise_fixed=self.derivative_noise_fixed,
                derivative_noise_bounds=list(self.derivative_noise_bounds or DEFAULT_BOUNDS),
                warm_start=self.warm_start,
            ),
        }

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle) into ``directory``."""
        from lfdkit.persist import write_policy

        derivs = {"dX": self._dX, "dY": self._dY} if self._dY is not None and self._dX is not None else {}
        arrays = self._data_arrays(**derivs)
        assert self._X is not None
        outputs = []
        for j, gp in enumerate(self.gps):
            assert gp.noise is not None
            outputs.append({"kernel": gp.base.to_spec(), "noise": float(gp.noise.numpy()),
                            "derivative_noise": float(gp.derivative_noise.numpy())})
            arrays[f"raw_kernel_{j}"] = pack_raw(p for _, p in gp.base.named_parameters())
            arrays[f"raw_noise_{j}"] = gp.noise.get_raw()
            arrays[f"raw_derivative_noise_{j}"] = gp.derivative_noise.get_raw()
        meta = {
            "policy": self.to_spec(),
            "outputs": outputs,
            "shapes": {"N": int(self._X.shape[0]), "N_derivative": 0 if self._dY is None else int(self._dY.shape[0]),
                       "input_dim": self.input_dim, "output_dim": self.output_dim},
            "fit_info": self._fit_info_json(),
        }
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray], build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by :func:`lfdkit.persist.load_policy`,
        which has checked the arrays and ``outputs``; a missing entry, a raw vector of the wrong
        length or derivative data that does not fit is a :class:`DataError`)."""
        from lfdkit.errors import DataError
        from lfdkit.persist import saved_raw

        self._load_data(arrays)
        assert self._X is not None and self._Y is not None
        self._dX = np.asarray(arrays["dX"], dtype=np.float64) if "dX" in arrays else None
        self._dY = np.asarray(arrays["dY"], dtype=np.float64) if "dY" in arrays else None
        if (self._dX is None) != (self._dY is None):
            raise DataError("the arrays 'dX' and 'dY' (derivative data) come together; one is missing")
        if self._dX is not None and self._dY is not None and (
                self._dX.ndim != 2 or self._dY.ndim != 2 or self._dX.shape[1] != self._X.shape[1]
                or self._dY.shape != (self._dX.shape[0], self._Y.shape[1])
                or not (np.isfinite(self._dX).all() and np.isfinite(self._dY).all())):
            raise DataError(f"the derivative data 'dX' {self._dX.shape} / 'dY' {self._dY.shape} must be "
                            f"finite (n, {self._X.shape[1]}) / (n, {self._Y.shape[1]}) like X / Y")
        if len(meta["outputs"]) != self._Y.shape[1]:
            raise DataError(f"'outputs' describes {len(meta['outputs'])} outputs, Y has {self._Y.shape[1]}")
        self.gps = []
        for j, out in enumerate(meta["outputs"]):
            kernel = build_kernel(out["kernel"])
            params = [p for _, p in kernel.named_parameters()]
            unpack_raw(params, saved_raw(arrays, f"raw_kernel_{j}", params))
            gp = self._new_gp(kernel)
            assert gp.noise is not None
            gp.noise.set_raw(saved_raw(arrays, f"raw_noise_{j}", [gp.noise]))
            gp.derivative_noise.set_raw(saved_raw(arrays, f"raw_derivative_noise_{j}", [gp.derivative_noise]))
            self._set_gp_data(gp, j)
            gp.fit_posterior()
            self.gps.append(gp)
        self.fit_info = dict(meta.get("fit_info", {}))
