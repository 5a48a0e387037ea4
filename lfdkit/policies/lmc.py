"""Multi-output GP policy with the linear model of coregionalisation (thesis 6.1.1, (6.14)-(6.15)).

pi(x) ~ GP(0, sum_q B_q k_q(x, x')) over the m outputs jointly, B_q = L_q L_q^T + diag(kappa_q)
learnt together with the latent kernels' hyperparameters and one noise variance per output by
maximising the log marginal likelihood (thesis 3.61) of the stacked outputs with the shared
L-BFGS-B optimiser (:func:`lfdkit.gp.optimize.maximize`). Numerics in :mod:`lfdkit.gp.multioutput`.

Units: with ``normalize_y`` (default) each output is standardised before fitting (as
:class:`lfdkit.policies.gp.GPPolicy`), so B_q, kappa_q and ``noise`` refer to standardised
outputs; predictions are in the original units. NaN in Y marks a missing output value.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.errors import SpecError
from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.multioutput import LMCGP, LMCKernel, init_from_data
from lfdkit.inputs import as_design
from lfdkit.gp.optimize import bound_hits
from lfdkit.policies.base import GPPolicyBase, add_noise_diag, as_2d, pack_raw, unpack_raw
from lfdkit.policies.gp import Prediction, convergence_info, fit_warnings, kernel_parameter_names


@dataclass
class LMCPrediction(Prediction):
    """:class:`Prediction` plus the covariance between outputs (original units).

    Attributes:
        output_cov: (n*, m, m) covariance of y*(x) between the outputs at each input (its
            diagonal is ``var``), only with ``output_cov=True``.
        latent_output_cov: (n*, m, m) the same for the latent f*.
        joint_latent_cov: (m n*, m n*) full latent covariance, output-major (rows of output 0
            first), only with ``full_cov=True``.
    """

    output_cov: np.ndarray | None = None
    latent_output_cov: np.ndarray | None = None
    joint_latent_cov: np.ndarray | None = None


class LMCPolicy(GPPolicyBase):
    """Exact multi-output GP policy, linear model of coregionalisation.

    Args:
        kernels: the Q latent kernels k_q (built :class:`Kernel` objects); their values are the
            starting point when ``optimize``. Fix their ``variance`` (B_q carries the scale).
        rank: columns of each L_q (B_q = L_q L_q^T + diag(kappa_q)); at most m is useful.
        noise: per-output noise variance (one float for all outputs, or one per output),
            standardised units if ``normalize_y``.
        coregionalization: optional Q mappings ``{"L": (m, rank) nested lists, "kappa": (m,)}``
            of starting (or, with ``optimize=False``, final) values; ``None`` starts from the
            empirical output covariance (:func:`lfdkit.gp.multioutput.init_from_data`).
        optimize, restarts, normalize_y, replication, seed, maxiter, noise_bounds, noise_fixed:
            as :class:`lfdkit.policies.gp.GPPolicy`.
        kappa_bounds: bounds of the kappa_q entries.

    Sizes that do not fit the number of outputs (``noise``, ``L``, ``kappa``) are a
    :class:`~lfdkit.errors.SpecError` naming the setting, when built (against the ``kappa`` of
    ``coregionalization``) or at ``fit`` (against the columns of Y).
    """

    type_name = "lmc"
    _label = "LMCPolicy"
    missing_outputs = True  # fit takes NaN in Y as a missing output

    def __init__(
        self,
        kernels: Sequence[Kernel],
        rank: int = 1,
        noise: float | Sequence[float] = 0.01,
        coregionalization: Sequence[dict[str, Any]] | None = None,
        optimize: bool = True,
        restarts: int = 2,
        normalize_y: bool = True,
        replication: str = "auto",
        seed: int = 0,
        maxiter: int = 200,
        noise_bounds: tuple[float, float] | None = None,
        noise_fixed: bool = False,
        kappa_bounds: tuple[float, float] = (1e-6, 1e5),
    ):
        super().__init__(optimize, restarts, normalize_y, replication, seed, maxiter, noise_bounds, noise_fixed)
        self.kernels = list(kernels)
        if not self.kernels:
            raise ValueError("LMCPolicy needs at least one latent kernel")
        self.rank = int(rank)
        self.noise = [float(v) for v in np.atleast_1d(np.asarray(noise, dtype=np.float64))]
        self.coregionalization = None if coregionalization is None else [dict(c) for c in coregionalization]
        if self.coregionalization is not None and len(self.coregionalization) != len(self.kernels):
            raise SpecError([f"lmc policy setting 'coregionalization': {len(self.coregionalization)} entries given "
                             f"for {len(self.kernels)} kernels; expected {len(self.kernels)} (one per latent kernel)"])
        if self.coregionalization:  # the number of outputs the values are for, known before the data
            sizes = {len(np.atleast_1d(c.get("kappa", []))) for c in self.coregionalization}
            if len(sizes) == 1:
                self._check_sizes(sizes.pop(), "as many as each coregionalization kappa has")
        self.kappa_bounds = (float(kappa_bounds[0]), float(kappa_bounds[1]))
        self.gp: LMCGP | None = None

    # ------------------------------------------------------------ properties
    @property
    def is_fitted(self) -> bool:
        return self.gp is not None

    @property
    def lmc_kernel(self) -> LMCKernel:
        if self.gp is None:
            raise RuntimeError("LMCPolicy is not fitted")
        return self.gp.lmc

    def coregionalization_matrices(self) -> np.ndarray:
        """The learnt B_q, (Q, m, m), in standardised units (if ``normalize_y``)."""
        return self.lmc_kernel.B_numpy()

    def output_covariance(self, X: np.ndarray | None = None) -> np.ndarray:
        """Prior covariance between the outputs, (m, m), original units: sum_q B_q k_q(x, x)
        averaged over the rows of X (default: the training inputs). For stationary latent
        kernels it is the same at every x; the correlation it implies is what the LMC learnt."""
        Xe = self._X if X is None else as_2d(as_design(self, X), "X")
        assert Xe is not None
        with torch.no_grad():
            C = self.lmc_kernel.cross_output_diag(torch.as_tensor(Xe, dtype=torch.float64)).mean(0).numpy()
        return C * np.outer(self._y_std, self._y_std)

    def output_correlation(self, X: np.ndarray | None = None) -> np.ndarray:
        """Correlation matrix (m, m) of :meth:`output_covariance` (NaN where a variance is 0)."""
        C = self.output_covariance(X)
        s = np.sqrt(np.clip(np.diag(C), 0.0, None))
        with np.errstate(divide="ignore", invalid="ignore"):
            return C / np.outer(s, s)

    # ------------------------------------------------------------------ fit
    def _setup(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None) -> None:
        X = as_2d(X, "X")
        Y = as_2d(Y, "Y", nan_marks="a missing output")
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
        noise_var = self._check_noise_var(noise_var, Y)
        self._check_sizes(Y.shape[1], f"Y has {Y.shape[1]} columns")
        self._X, self._Y, self._noise_var = X, Y, noise_var
        self._set_scaling(Y)

    def _standardised(self) -> tuple[np.ndarray, np.ndarray | None]:
        assert self._Y is not None
        Ys = (self._Y - self._y_mean) / self._y_std
        nv = None if self._noise_var is None else self._noise_var / self._y_std**2
        return Ys, nv

    def _make_gp(self, kernels: list[Kernel], L: list[np.ndarray] | None, kappa: list[np.ndarray] | None) -> LMCGP:
        m = self.output_dim
        lmc = LMCKernel(kernels, m, rank=self.rank, L=L, kappa=kappa, kappa_bounds=self.kappa_bounds)
        noise = self._new_noise(np.broadcast_to(np.asarray(self.noise, dtype=np.float64), (m,)).copy())
        gp = LMCGP(lmc, noise, replication=self.replication)
        Ys, nv = self._standardised()
        assert self._X is not None
        gp.set_outputs(self._X, Ys, noise_var=nv)
        return gp

    def _check_sizes(self, m: int, source: str) -> None:
        """A :class:`SpecError` naming each setting whose size does not fit ``m`` outputs (``source``
        says where m comes from): ``noise`` (1 or m values), each ``coregionalization[q]`` ``L``
        (m rows of ``rank`` columns) and ``kappa`` (m values)."""
        problems = []
        if len(self.noise) not in (1, m):
            problems.append(f"lmc policy setting 'noise': {len(self.noise)} values given for {m} outputs ({source}); "
                            f"expected 1 (for every output) or {m} (one per output)")
        for q, c in enumerate(self.coregionalization or []):
            at = f"lmc policy setting 'coregionalization[{q}].L'"
            try:
                L = np.asarray(c.get("L", []), dtype=np.float64)
            except ValueError:  # rows of different lengths
                L = None
            if L is None or L.ndim > 2:
                problems.append(f"{at}: not a matrix; expected {m} rows (one per output) of {self.rank} columns (rank)")
            elif L.ndim == 2 and L.shape[0] != m:
                problems.append(f"{at}: {L.shape[0]} rows given for {m} outputs ({source}); "
                                f"expected {m} (one per output)")
            elif L.ndim == 2 and L.shape[1] != self.rank:
                problems.append(f"{at}: {L.shape[1]} columns given; expected {self.rank} (rank)")
            elif L.ndim < 2 and L.size != m * self.rank:  # flat values, row by row
                problems.append(f"{at}: {L.size} values given for {m} outputs ({source}); expected {m} rows "
                                f"of {self.rank} columns (rank)")
            kappa = np.atleast_1d(np.asarray(c.get("kappa", []), dtype=np.float64))
            if kappa.ndim != 1 or kappa.shape[0] != m:
                problems.append(f"lmc policy setting 'coregionalization[{q}].kappa': {kappa.size} values given for "
                                f"{m} outputs ({source}); expected {m} (one per output)")
        if problems:
            raise SpecError(problems)

    def _coreg_arrays(self) -> tuple[list[np.ndarray], list[np.ndarray]] | tuple[None, None]:
        if self.coregionalization is None:
            return None, None
        self._check_sizes(self.output_dim, f"Y has {self.output_dim} columns")
        L = [np.asarray(c["L"], dtype=np.float64).reshape(self.output_dim, self.rank) for c in self.coregionalization]
        kappa = [np.asarray(c["kappa"], dtype=np.float64).reshape(self.output_dim) for c in self.coregionalization]
        return L, kappa

    def fit(self, X: np.ndarray, Y: np.ndarray, noise_var: np.ndarray | None = None) -> "LMCPolicy":
        """Fit on X (N, d), Y (N, m) (NaN = missing value); optional per-sample noise
        variances (N, m) or (N, 1) in original units, added to the per-output noise."""
        t0 = time.perf_counter()
        self._setup(X, Y, noise_var)
        rng = np.random.default_rng(self.seed)
        L, kappa = self._coreg_arrays()
        if L is None:
            Ys, _ = self._standardised()
            L, kappa = init_from_data(Ys, self.rank, len(self.kernels), rng, self.kappa_bounds)
        gp = self._make_gp([k.copy() for k in self.kernels], L, kappa)
        _, res = self._optimize(gp, rng)
        gp.fit_posterior()
        self.gp = gp
        info = convergence_info(gp, res)
        B = gp.lmc.B_numpy()
        assert self._X is not None and gp.X is not None and gp.noise is not None
        self.fit_info = {
            "N": int(self._X.shape[0]),
            "rows": int(gp.X.shape[0]),
            "n_unique": int(gp.replicates.n) if gp.replicates is not None else int(gp.X.shape[0]),
            "replicated": gp.replicates is not None,
            "optimized": self.optimize,
            **info,
            "kernels": [k.to_spec() for k in gp.lmc.kernels],
            "B": B.tolist(),
            "output_correlation": np.where(np.isfinite(corr := self.output_correlation()), corr, 0.0).tolist(),
            "noise": gp.noise.tolist(),
            "fit_time_s": time.perf_counter() - t0,
        }
        if res is not None:
            self.fit_info["at_bounds"] = bound_hits(kernel_parameter_names(gp.kernel) + [("noise", gp.noise)])
        self.fit_info["warnings"] = fit_warnings(self.fit_info)
        return self

    def log_marginal_likelihood(self) -> float:
        """log p(y | X) of the stacked (standardised) outputs at the current hyperparameters."""
        if self.gp is None:
            raise RuntimeError("LMCPolicy is not fitted")
        with torch.no_grad():
            return float(self.gp.log_marginal_likelihood())

    # -------------------------------------------------------------- predict
    def predict(
        self, Xs: np.ndarray, full_cov: bool = False, noise_var: np.ndarray | None = None, output_cov: bool = False
    ) -> LMCPrediction:
        """Predictive distribution of all outputs at Xs (n*, d), original units.

        Args:
            full_cov: also ``cov``/``latent_cov`` (m, n*, n*) per output and ``joint_latent_cov``.
            noise_var: optional extra noise variances at Xs, (n*, m) or (n*, 1), original units.
            output_cov: also the (n*, m, m) covariance between outputs at each input.
        """
        Xs, extra = self._query(Xs, noise_var)
        ns, m = extra.shape
        assert self.gp is not None
        out = self.gp.predict_outputs(Xs, full_cov=full_cov, output_cov=output_cov)
        s, mu = self._y_std, self._y_mean
        assert self.gp.noise is not None
        mean = out["mean"] * s + mu
        lvar = out["var"] * s**2
        nvar = self.gp.noise.numpy()[None, :] * s**2 + extra
        pred = LMCPrediction(mean=mean, var=lvar + nvar, latent_var=lvar, noise_var=nvar, white_var=nvar.copy())
        if output_cov:
            lc = out["output_cov"] * np.outer(s, s)[None]
            oc = lc.copy()
            idx = np.arange(m)
            oc[:, idx, idx] += nvar
            pred.latent_output_cov, pred.output_cov = lc, oc
        if full_cov:
            sv = np.repeat(s, ns)
            J = out["joint_cov"] * np.outer(sv, sv)
            pred.joint_latent_cov = J
            lcov = np.stack([J[j * ns:(j + 1) * ns, j * ns:(j + 1) * ns] for j in range(m)])
            pred.latent_cov, pred.cov = lcov, add_noise_diag(lcov, nvar)
        return pred

    # ----------------------------------------------------------- save/load
    def to_spec(self) -> dict[str, Any]:
        """The task-file mapping; after fit, with the learnt kernels, L_q, kappa_q and noise."""
        spec: dict[str, Any] = {"type": self.type_name}
        if self.gp is not None:
            assert self.gp.noise is not None
            spec.update(self.gp.lmc.to_spec())
            spec["noise"] = self.gp.noise.tolist()
        else:
            spec.update({"kernels": [k.to_spec() for k in self.kernels], "rank": self.rank,
                         "coregionalization": self.coregionalization,
                         "noise": self.noise[0] if len(self.noise) == 1 else list(self.noise)})
        spec.update(self._settings_spec(kappa_bounds=list(self.kappa_bounds)))
        return spec

    def save(self, directory: str | Path) -> Path:
        """Write ``policy.json`` and ``arrays.npz`` (no pickle) into ``directory``."""
        from lfdkit.persist import write_policy

        arrays = self._data_arrays()
        assert self.gp is not None and self.gp.noise is not None and self._X is not None
        # exact raw values (latent kernels, L_q, kappa_q), so that a reload predicts bit for bit the same
        arrays["raw_kernel"] = pack_raw(p for _, p in self.gp.lmc.named_parameters())
        arrays["raw_noise"] = self.gp.noise.get_raw()
        meta = {
            "policy": self.to_spec(),
            "shapes": {"N": int(self._X.shape[0]), "input_dim": self.input_dim, "output_dim": self.output_dim},
            "has_noise_var": self._noise_var is not None,
            "fit_info": self._fit_info_json(),
        }
        return write_policy(directory, meta, arrays)

    def load_state(self, meta: dict[str, Any], arrays: dict[str, np.ndarray], build_kernel: Any) -> None:
        """Restore a fitted state written by :meth:`save` (called by :func:`lfdkit.persist.load_policy`).

        The kernels were already built from the saved spec (``meta["policy"]``); the exact raw
        values come from the arrays (checked by :func:`lfdkit.persist.saved_raw`; ``load_policy``
        has checked the arrays against each other)."""
        from lfdkit.persist import saved_raw

        self._load_data(arrays)
        L, kappa = self._coreg_arrays()
        gp = self._make_gp([k.copy() for k in self.kernels], L, kappa)
        params = [p for _, p in gp.lmc.named_parameters()]
        unpack_raw(params, saved_raw(arrays, "raw_kernel", params))
        assert gp.noise is not None
        gp.noise.set_raw(saved_raw(arrays, "raw_noise", [gp.noise]))
        gp.fit_posterior()
        self.gp = gp
        self.fit_info = dict(meta.get("fit_info", {}))
