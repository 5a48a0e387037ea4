"""The baseline policies: ProMP, DMP, GMR and KMP (thesis chapter 4) behind lfdkit's policy
contract (``lfdkit.plugin.Policy``): ``fit(X, Y, groups=...)``, ``predict`` -> a Gaussian
prediction, ``save`` / reload through ``lfdkit.load_policy`` without pickle.

All four model a trajectory over the phase: they take one input column, the phase in [0, 1].
What each predicts:

======  ==========================  ===========================  ============================
type    mean                        variance                     via-points (``adapt:``)
======  ==========================  ===========================  ============================
promp   Phi(s) mu_w                 Phi Sigma_w Phi^T (+ noise)  conditioning (Paraschos 2013)
dmp     the DMP's open-loop run     none: not a distribution     no
gmr     GMR mean                    GMR covariance (marginal)    no (the model is re-estimated)
kmp     (4.69)                      (4.71)                       extended reference (4.73)
======  ==========================  ===========================  ============================

``predicts_variance = False`` (DMP) tells lfdkit that the variance is not defined, so metrics
that need it (NLPD, coverage) are not computed for it. ``native_via_points = True`` (ProMP,
KMP) tells the ``via_points`` adaptation to call the method's own ``with_via_points``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.plugin import DataError, GaussianPrediction, write_policy

from lfdkit_baselines.trajectories import check_phase_inputs, common_grid, split_by_group


class _PhasePolicy:
    """Shared plumbing: data checks, predictions, the saved layout."""

    type_name = ""
    takes_groups = True
    takes_derivatives = False
    missing_outputs = False
    predicts_variance = True
    native_via_points = False
    input_schema: Any = None

    def __init__(self) -> None:
        self._D = 0
        self.fit_info: dict[str, Any] = {}

    @property
    def input_dim(self) -> int:
        return 1 if self._D else 0

    @property
    def output_dim(self) -> int:
        return self._D

    @property
    def is_fitted(self) -> bool:
        return self._D > 0

    def _check_fit(self, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = check_phase_inputs(self.type_name, X)
        Y = np.asarray(Y, dtype=np.float64)
        if Y.ndim != 2 or Y.shape[0] != len(s) or not np.all(np.isfinite(Y)):
            raise DataError(f"{self.type_name}: Y must be finite with one row per input row, got {Y.shape}")
        return s, Y

    #: whether queries outside the phase range [0, 1] are clamped to it (a primitive defined on
    #: [0, 1] holds its end points there) rather than evaluated by the model
    clamps_phase = False

    def _query(self, Xs: Any) -> np.ndarray:
        """The query phases (n*,): one finite column; clamped to [0, 1] where ``clamps_phase``."""
        if not self.is_fitted:
            raise RuntimeError(f"{self.type_name}.predict before fit")
        if isinstance(Xs, dict):
            if self.input_schema is None:
                raise DataError(f"{self.type_name}: a mapping of inputs needs the policy's input schema")
            Xs = self.input_schema.design(Xs)
        X = np.asarray(Xs, dtype=np.float64)
        X = X.reshape(-1, 1) if X.ndim == 1 else X
        if X.ndim != 2 or X.shape[1] != 1 or not np.all(np.isfinite(X)):
            raise DataError(f"{self.type_name}: queries must be one finite column, the phase; got shape {X.shape}")
        return np.clip(X[:, 0], 0.0, 1.0) if self.clamps_phase else X[:, 0].copy()

    def _prediction(self, mean: np.ndarray, var: np.ndarray, cov: np.ndarray | None) -> GaussianPrediction:
        var = np.maximum(var, 0.0)
        zeros = np.zeros_like(var)
        return GaussianPrediction(mean=mean, var=var, latent_var=var, noise_var=zeros, cov=cov,
                                  latent_cov=cov, white_var=zeros)

    def __call__(self, Xs: Any) -> np.ndarray:
        return self.predict(Xs).mean

    def _save(self, directory: str | Path, settings: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
        if not self.is_fitted:
            raise RuntimeError(f"{self.type_name}.save before fit")
        meta = {"policy": self.to_spec(), "state": {"output_dim": self._D, **settings},
                "fit_info": json.loads(json.dumps(self.fit_info, default=float))}
        return write_policy(directory, meta, arrays)

    @staticmethod
    def _array(arrays: Any, key: str, ndim: int) -> np.ndarray:
        a = np.asarray(arrays[key], dtype=np.float64)
        if a.ndim != ndim or not np.all(np.isfinite(a)):
            raise DataError(f"array {key!r}: expected {ndim} dimension(s) of finite numbers, got shape {a.shape}")
        return a


# ------------------------------------------------------------------------------ ProMP
class ProMPPolicy(_PhasePolicy):
    """Probabilistic movement primitive (thesis 4.3) with ``movement_primitives.promp.ProMP``:
    ``n_weights`` normalised RBFs per output over the phase, weight distribution by EM.

    The predictive variance is ``Phi Sigma_w Phi^T`` plus, with ``observation_noise``, the noise
    variance EM learnt (the variability of a new demonstration around its own weights)."""

    type_name = "promp"
    native_via_points = True
    clamps_phase = True

    def __init__(self, n_weights: int = 30, observation_noise: bool = True, grid: int | None = None):
        super().__init__()
        self.n_weights = int(n_weights)
        self.observation_noise = bool(observation_noise)
        self.grid = grid
        self._promp: Any = None
        self._noise = 0.0

    def to_spec(self) -> dict[str, Any]:
        return {"type": "promp", "n_weights": self.n_weights, "observation_noise": self.observation_noise,
                "grid": self.grid}

    def _new(self, mean: np.ndarray, cov: np.ndarray) -> Any:
        from movement_primitives.promp import ProMP

        return ProMP(n_dims=self._D, n_weights_per_dim=self.n_weights).from_weight_distribution(mean, cov)

    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "ProMPPolicy":
        from movement_primitives.promp import ProMP

        s, Y = self._check_fit(X, Y)
        trajectories = split_by_group(s, Y, groups)
        if len(trajectories) < 2:
            raise DataError("promp: needs at least 2 demonstrations to learn a weight distribution")
        grid, Ys = common_grid(trajectories, self.grid)
        self._D = Y.shape[1]
        promp = ProMP(n_dims=self._D, n_weights_per_dim=self.n_weights)
        promp.imitate(np.tile(grid, (len(Ys), 1)), Ys)
        self._promp = promp
        self._noise = float(getattr(promp, "variance", 0.0)) if self.observation_noise else 0.0
        self.fit_info = {"demonstrations": len(Ys), "grid": len(grid), "noise_var": self._noise}
        return self

    def predict(self, Xs: Any, full_cov: bool = False) -> GaussianPrediction:
        s = self._query(Xs)
        T = np.append(s, 1.0)  # the library scales times by their maximum: keep it at 1
        n, D = len(s), self._D
        mean = self._promp.mean_trajectory(T.copy())[:n]
        C = self._promp.cov_trajectory(T.copy())  # (D (n+1), D (n+1)), dimension-major
        blocks = C.reshape(D, n + 1, D, n + 1)
        latent_cov = np.stack([blocks[d, :n, d, :n] for d in range(D)])  # (D, n, n)
        latent_var = np.maximum(np.stack([np.diag(c) for c in latent_cov], axis=1), 0.0)
        noise = np.full_like(latent_var, self._noise)
        cov = None
        if full_cov:
            cov = latent_cov + np.stack([np.diag(noise[:, d]) for d in range(D)])
        return GaussianPrediction(mean=mean, var=latent_var + noise, latent_var=latent_var, noise_var=noise,
                                  cov=cov, latent_cov=latent_cov if full_cov else None, white_var=noise)

    def with_via_points(self, inputs: np.ndarray, outputs: np.ndarray, variance: np.ndarray) -> "ProMPPolicy":
        """A new ProMP conditioned on the via-points (Paraschos et al. 2013, eq. 5-6: the weight
        distribution given ``y(s_v) ~ N(y_v, diag(variance_v))``), one via-point after the other."""
        s = check_phase_inputs("promp via-points", inputs)
        outputs, variance = _via_arrays("promp", outputs, variance, self._D)
        promp = self._promp
        for sv, yv, vv in zip(s, outputs, variance):
            promp = promp.condition_position(yv, y_cov=np.diag(vv), t=float(sv), t_max=1.0)
        new = ProMPPolicy(self.n_weights, self.observation_noise, self.grid)
        new._D, new._promp, new._noise, new.input_schema = self._D, promp, self._noise, self.input_schema
        new.fit_info = dict(self.fit_info, via_points=len(s))
        return new

    def save(self, directory: str | Path) -> Path:
        return self._save(directory, {"noise_var": self._noise},
                          {"weight_mean": self._promp.weight_mean, "weight_cov": self._promp.weight_cov})

    def load_state(self, meta: Any, arrays: Any, build_kernel: Any) -> None:
        self._D = int(meta["state"]["output_dim"])
        self._noise = float(meta["state"]["noise_var"])
        mean, cov = self._array(arrays, "weight_mean", 1), self._array(arrays, "weight_cov", 2)
        if mean.shape != (self._D * self.n_weights,) or cov.shape != (mean.size, mean.size):
            raise DataError(f"weight arrays {mean.shape}, {cov.shape} do not fit {self._D} outputs x "
                            f"{self.n_weights} weights")
        self._promp = self._new(mean, cov)
        self.fit_info = dict(meta.get("fit_info") or {})


def _via_arrays(name: str, outputs: np.ndarray, variance: np.ndarray, D: int) -> tuple[np.ndarray, np.ndarray]:
    outputs = np.atleast_2d(np.asarray(outputs, dtype=np.float64))
    variance = np.broadcast_to(np.asarray(variance, dtype=np.float64), outputs.shape).copy()
    if outputs.shape[1] != D:
        raise DataError(f"{name}: via-points have {outputs.shape[1]} outputs, the policy {D}")
    if np.isnan(outputs).any():
        raise DataError(f"{name}: a via-point must give every output (no null): the method conditions "
                        "all outputs together")
    if np.any(~(variance > 0)):
        raise DataError(f"{name}: via-point variances must be > 0")
    return outputs, variance


# -------------------------------------------------------------------------------- DMP
class DMPPolicy(_PhasePolicy):
    """Dynamic movement primitive (thesis 4.1) with ``movement_primitives.dmp.DMP``, imitating
    the mean of the demonstrations on a common phase grid; deterministic: no variance."""

    type_name = "dmp"
    predicts_variance = False
    clamps_phase = True

    def __init__(self, n_weights: int = 30, grid: int | None = None):
        super().__init__()
        self.n_weights = int(n_weights)
        self.grid = grid
        self._T = np.zeros(0)
        self._Yrun = np.zeros((0, 0))
        self._weights = np.zeros(0)
        self._start = np.zeros(0)
        self._goal = np.zeros(0)

    def to_spec(self) -> dict[str, Any]:
        return {"type": "dmp", "n_weights": self.n_weights, "grid": self.grid}

    def _run(self, n: int) -> None:
        from movement_primitives.dmp import DMP

        dmp = DMP(n_dims=self._D, execution_time=1.0, dt=1.0 / (n - 1), n_weights_per_dim=self.n_weights)
        dmp.set_weights(self._weights)
        dmp.configure(start_y=self._start, goal_y=self._goal)
        self._T, self._Yrun = dmp.open_loop()

    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "DMPPolicy":
        from movement_primitives.dmp import DMP

        s, Y = self._check_fit(X, Y)
        grid, Ys = common_grid(split_by_group(s, Y, groups), self.grid)
        mean = Ys.mean(axis=0)
        self._D = Y.shape[1]
        dmp = DMP(n_dims=self._D, execution_time=1.0, dt=1.0 / (len(grid) - 1), n_weights_per_dim=self.n_weights)
        dmp.imitate(grid, mean)
        self._weights = np.asarray(dmp.get_weights(), dtype=np.float64)
        self._start, self._goal = mean[0].copy(), mean[-1].copy()
        self._run(len(grid))
        self.fit_info = {"demonstrations": len(Ys), "grid": len(grid)}
        return self

    def predict(self, Xs: Any, full_cov: bool = False) -> GaussianPrediction:
        """The DMP's run at the phases ``Xs``; ``var`` is 0 and ``cov`` None even with ``full_cov``
        (a DMP is deterministic: ``predicts_variance`` is False)."""
        s = self._query(Xs)
        mean = np.column_stack([np.interp(s, self._T, self._Yrun[:, d]) for d in range(self._D)])
        return self._prediction(mean, np.zeros_like(mean), None)

    def save(self, directory: str | Path) -> Path:
        return self._save(directory, {"steps": len(self._T)},
                          {"weights": self._weights, "start": self._start, "goal": self._goal})

    def load_state(self, meta: Any, arrays: Any, build_kernel: Any) -> None:
        self._D = int(meta["state"]["output_dim"])
        self._weights = self._array(arrays, "weights", 1)
        self._start, self._goal = self._array(arrays, "start", 1), self._array(arrays, "goal", 1)
        if self._weights.size != self._D * self.n_weights or self._start.size != self._D or self._goal.size != self._D:
            raise DataError("dmp: saved weights, start and goal do not fit the saved output count")
        self._run(int(meta["state"]["steps"]))
        self.fit_info = dict(meta.get("fit_info") or {})


# -------------------------------------------------------------------------------- GMR
class GMRPolicy(_PhasePolicy):
    """Gaussian mixture regression (thesis 4.2): a GMM on [phase, y] by EM (``gmr``), the
    conditional mean and covariance at each phase. No joint predictive: no via-points."""

    type_name = "gmr"

    def __init__(self, n_components: int = 5, seed: int = 0):
        super().__init__()
        self.n_components = int(n_components)
        self.seed = int(seed)
        self._model: Any = None

    def to_spec(self) -> dict[str, Any]:
        return {"type": "gmr", "n_components": self.n_components, "seed": self.seed}

    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "GMRPolicy":
        from lfdkit_baselines.gmr_model import GMRModel

        s, Y = self._check_fit(X, Y)
        self._model = GMRModel.fit(s[:, None], Y, self.n_components, seed=self.seed)
        self._D = Y.shape[1]
        self.fit_info = {"components": self.n_components}
        return self

    def predict(self, Xs: Any, full_cov: bool = False) -> GaussianPrediction:
        """GMR mean and variance at ``Xs``; ``cov`` is None even with ``full_cov`` (GMR gives no
        covariance between two phases, hence no via-point conditioning)."""
        s = self._query(Xs)
        mean, cov = self._model.predict(s[:, None])
        return self._prediction(mean, np.diagonal(cov, axis1=1, axis2=2).copy(), None)

    def save(self, directory: str | Path) -> Path:
        m = self._model
        return self._save(directory, {}, {"priors": m.priors, "means": m.means, "covariances": m.covariances})

    def load_state(self, meta: Any, arrays: Any, build_kernel: Any) -> None:
        from lfdkit_baselines.gmr_model import GMRModel

        self._D = int(meta["state"]["output_dim"])
        priors, means = self._array(arrays, "priors", 1), self._array(arrays, "means", 2)
        covs = self._array(arrays, "covariances", 3)
        K = self.n_components
        if priors.shape != (K,) or means.shape != (K, self._D + 1) or covs.shape != (K, self._D + 1, self._D + 1):
            raise DataError("gmr: saved mixture arrays do not fit n_components and the output count")
        self._model = GMRModel(priors, means, covs, 1)
        self.fit_info = dict(meta.get("fit_info") or {})


# -------------------------------------------------------------------------------- KMP
class KMPPolicy(_PhasePolicy):
    """Kernelized movement primitive (thesis 4.4): GMR reference at ``n_reference`` phases, then
    mean (4.69) and covariance (4.71) with the SE kernel; via-points extend the reference (4.73)."""

    type_name = "kmp"
    native_via_points = True

    def __init__(self, n_components: int = 5, n_reference: int = 100, lengthscale: float = 0.05,
                 lambda_mean: float = 1.0, lambda_cov: float | str = "auto", seed: int = 0,
                 standardize: bool = True):
        super().__init__()
        self.standardize = bool(standardize)
        self._offset = np.zeros(0)
        self._scale = np.zeros(0)
        self.n_components = int(n_components)
        self.n_reference = int(n_reference)
        self.lengthscale = float(lengthscale)
        self.lambda_mean = float(lambda_mean)
        self.lambda_cov = lambda_cov if lambda_cov == "auto" else float(lambda_cov)
        self.seed = int(seed)
        self._lambda_cov_used = float("nan")
        self._kmp: Any = None
        self._n_via = 0

    def to_spec(self) -> dict[str, Any]:
        return {"type": "kmp", "n_components": self.n_components, "n_reference": self.n_reference,
                "lengthscale": self.lengthscale, "lambda_mean": self.lambda_mean, "lambda_cov": self.lambda_cov,
                "seed": self.seed, "standardize": self.standardize}

    # The KMP's kernel k(x, x') I_D has unit signal variance and zero prior mean (4.68), so its
    # mean (4.69) shrinks the reference towards 0 by K (K + lambda_mean Sigma)^-1: lambda_mean
    # is in units of 1 / output^2 and a fixed value means something else for mm and for m
    # (on LASA in mm, Sigma ~ 10 mm^2 against k = 1 pulled the mean far towards the origin).
    # With ``standardize`` the KMP works on outputs centred on their training mean and divided
    # by their training standard deviation (per output), so lambda_mean = 1 means the same for
    # every unit; predictions are mapped back (mean c + s m', covariance S C' S).
    def _to_model(self, mu: np.ndarray, Sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inv = 1.0 / self._scale
        return (mu - self._offset) * inv, Sigma * inv[:, None] * inv[None, :]

    def _from_model(self, mean: np.ndarray, cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = self._scale
        return self._offset + mean * s, cov * s[:, None] * s[None, :]

    def _make(self, reference: Any, lambda_cov: float) -> Any:
        from lfdkit_baselines.kmp import KMP, se_kernel

        self._lambda_cov_used = float(lambda_cov)
        return KMP(reference, se_kernel(self.lengthscale), self.lambda_mean, lambda_cov)

    def fit(self, X: np.ndarray, Y: np.ndarray, groups: np.ndarray | None = None) -> "KMPPolicy":
        from lfdkit_baselines.kmp import gmr_reference

        s, Y = self._check_fit(X, Y)
        self._D = Y.shape[1]
        if self.standardize:
            sd = Y.std(axis=0)
            self._offset, self._scale = Y.mean(axis=0), np.where(sd > 0, sd, 1.0)
        else:
            self._offset, self._scale = np.zeros(self._D), np.ones(self._D)
        # the GMR reference is fitted on the standardised outputs as well: EM's k-means++ start on
        # [phase, y] in mm would see the outputs only, and differently in other units
        reference = gmr_reference(s[:, None], (Y - self._offset) / self._scale,
                                  np.linspace(0.0, 1.0, self.n_reference), self.n_components, seed=self.seed)
        lam = self.lambda_cov
        if lam == "auto":
            from lfdkit_baselines.kmp import calibrated_lambda_cov, se_kernel

            lam = calibrated_lambda_cov(reference, se_kernel(self.lengthscale), self.lambda_mean)
        self._kmp = self._make(reference, float(lam))
        self._n_via = 0
        self.fit_info = {"components": self.n_components, "reference_points": self.n_reference,
                         "lambda_cov": self._lambda_cov_used}
        return self

    def predict(self, Xs: Any, full_cov: bool = False) -> GaussianPrediction:
        s = self._query(Xs)
        n, D = len(s), self._D
        if full_cov:
            mean, C = self._kmp.predict(s[:, None], full_cov=True)
            mean = self._offset + mean * self._scale
            sc = np.tile(self._scale, n)  # point-major, as C
            C = C * sc[:, None] * sc[None, :]
            blocks = C.reshape(n, D, n, D)
            cov = np.stack([blocks[:, d, :, d] for d in range(D)])  # (D, n, n): per output
            var = np.stack([np.diag(c) for c in cov], axis=1)
            return self._prediction(mean, var, cov)
        mean, cov = self._from_model(*self._kmp.predict(s[:, None]))
        return self._prediction(mean, np.diagonal(cov, axis1=1, axis2=2).copy(), None)

    def with_via_points(self, inputs: np.ndarray, outputs: np.ndarray, variance: np.ndarray) -> "KMPPolicy":
        """A new KMP whose reference is extended by the via-points ``N(y_v, diag(variance_v))``
        (thesis 4.72-4.73)."""
        from lfdkit_baselines.kmp import Reference

        s = check_phase_inputs("kmp via-points", inputs)
        outputs, variance = _via_arrays("kmp", outputs, variance, self._D)
        via = Reference(s[:, None], *self._to_model(outputs, np.stack([np.diag(v) for v in variance])))
        new = KMPPolicy(self.n_components, self.n_reference, self.lengthscale, self.lambda_mean,
                        self.lambda_cov, self.seed, self.standardize)
        new._D, new.input_schema = self._D, self.input_schema
        new._offset, new._scale = self._offset, self._scale
        new._kmp = self._kmp.with_via_points(via)
        new._lambda_cov_used = self._lambda_cov_used
        new._n_via = self._n_via + len(s)
        new.fit_info = dict(self.fit_info, via_points=new._n_via)
        return new

    def save(self, directory: str | Path) -> Path:
        r = self._kmp.reference
        return self._save(directory, {"via_points": self._n_via, "lambda_cov": self._lambda_cov_used},
                          {"ref_x": r.x, "ref_mu": r.mu, "ref_Sigma": r.Sigma, "offset": self._offset,
                           "scale": self._scale})

    def load_state(self, meta: Any, arrays: Any, build_kernel: Any) -> None:
        from lfdkit_baselines.kmp import Reference

        self._D = int(meta["state"]["output_dim"])
        self._n_via = int(meta["state"]["via_points"])
        x, mu, S = (self._array(arrays, "ref_x", 2), self._array(arrays, "ref_mu", 2),
                    self._array(arrays, "ref_Sigma", 3))
        self._offset, self._scale = self._array(arrays, "offset", 1), self._array(arrays, "scale", 1)
        if mu.shape[1] != self._D or self._offset.shape != (self._D,) or self._scale.shape != (self._D,):
            raise DataError("kmp: the saved reference, offset or scale does not fit the saved output count")
        if np.any(self._scale <= 0):
            raise DataError("kmp: the saved output scales must be > 0")
        lam = float(meta["state"]["lambda_cov"])
        if not lam > 0:
            raise DataError(f"kmp: saved lambda_cov {lam} must be > 0")
        self._kmp = self._make(Reference(x, mu, S), lam)
        self.fit_info = dict(meta.get("fit_info") or {})
