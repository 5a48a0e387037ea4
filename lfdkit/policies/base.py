"""What the exact GP policies (:mod:`~lfdkit.policies.gp`, :mod:`~lfdkit.policies.derivative`,
:mod:`~lfdkit.policies.lmc`) share: the optimiser settings, the training data and output
standardisation, query checks and the save/load boilerplate.

:func:`query_design` (query inputs as a checked design matrix, a mapping encoded with the
policy's ``input_schema``) is shared with the adapted policies of :mod:`lfdkit.adaptation`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import torch

from lfdkit.gp.optimize import maximize
from lfdkit.gp.params import DEFAULT_BOUNDS, Parameter
from lfdkit.gp.scaling import standardise_outputs
from lfdkit.inputs import InputError, InputSchema, as_design
from lfdkit.persist import saves_input_schema


def as_2d(a: np.ndarray, name: str, cols: int | None = None, nan_marks: str | None = None) -> np.ndarray:
    """``a`` as a finite float64 (N, k) array ((N,) becomes (N, 1)); with ``nan_marks`` NaN is
    allowed (it marks e.g. "a missing output"), with ``cols`` the number of columns is checked."""
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (N, k), got {a.shape}")
    if np.any(np.isinf(a) if nan_marks else ~np.isfinite(a)):
        raise ValueError(f"{name} has non-finite values" + (f" (NaN marks {nan_marks})" if nan_marks else ""))
    if cols is not None and a.shape[1] != cols:
        raise ValueError(f"{name} must have {cols} columns, got {a.shape[1]}")
    return a


def query_design(policy: Any, Xs: Any) -> np.ndarray:
    """Query inputs of ``policy`` as a finite (n*, d) design matrix: an array as it is ((n*,)
    is one column), a mapping name -> values encoded with ``policy.input_schema``; with a
    schema an array is checked like a mapping (category codes, integers). Bad inputs are a
    :class:`~lfdkit.inputs.InputError` (a ``DataError``) naming the input (or column) and the expected shape."""
    A = as_design(policy, Xs)
    if A.ndim == 1:
        A = A[:, None]
    if A.ndim != 2:
        raise InputError(f"query inputs must have shape (n, d), got {A.shape}")
    d = int(getattr(policy, "input_dim", 0) or 0)
    if d and A.shape[1] != d:
        schema = getattr(policy, "input_schema", None)
        names = f" ({', '.join(schema.column_names())})" if schema is not None and schema.width == d else ""
        raise InputError(f"query inputs have shape {A.shape}, but the policy takes {d} input columns{names}: "
                         f"give shape (n, {d})")
    return as_2d(A, "Xs")


def query_noise_var(noise_var: Any, ns: int, m: int) -> np.ndarray:
    """Extra noise variances at n* query points (R** of thesis 6.102), original units squared:
    a number, (n*,), (n*, 1) or (n*, m), broadcast to (n*, m) float64. Variances are finite and
    >= 0: anything else is an :class:`~lfdkit.inputs.InputError`. With the latent variances
    clipped at 0 (:meth:`lfdkit.gp.exact.Posterior.predict`), a learnt noise > 0 and a checked
    standardisation, a predictive variance (latent + noise + these) is then never negative."""
    try:
        a = np.asarray(noise_var, dtype=np.float64)
        a = as_2d(a.reshape(1, 1) if a.ndim == 0 else a, "noise_var")
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc)) from None
    if a.shape[0] not in (1, ns) or a.shape[1] not in (1, m):
        raise InputError(f"noise_var has shape {np.shape(noise_var)}, expected a number, ({ns},), ({ns}, 1) "
                         f"or ({ns}, {m}) (n*, m)")
    if (a < 0).any():
        raise InputError(f"noise_var must be >= 0 (variances), got {float(a.min()):g}")
    return np.broadcast_to(a, (ns, m)).astype(np.float64)


def pack_raw(params: Iterable[Parameter]) -> np.ndarray:
    """The raw values of ``params`` in one vector (exact, so that a reload predicts bit for bit the same)."""
    return np.concatenate([p.get_raw() for p in params] or [np.zeros(0)])


def unpack_raw(params: Iterable[Parameter], raw: np.ndarray) -> None:
    """Set ``params`` from a vector written by :func:`pack_raw`."""
    raw = np.asarray(raw, dtype=np.float64)
    i = 0
    for p in params:
        p.set_raw(raw[i:i + p.size])
        i += p.size


def add_noise_diag(lcov: np.ndarray, nvar: np.ndarray) -> np.ndarray:
    """(m, n*, n*) covariances of y*: the latent ``lcov`` plus diag of the noise ``nvar`` (n*, m)."""
    cov = lcov.copy()
    idx = np.arange(lcov.shape[1])
    cov[:, idx, idx] += nvar.T
    return cov


class GPPolicyBase:
    """Settings, data and save/load shared by the exact GP policies (see :class:`lfdkit.policies.gp.GPPolicy`
    for the arguments). A subclass sets ``type_name`` and ``_label`` (its name in messages)."""

    type_name = ""
    _label = ""
    #: whether ``fit`` takes NaN in Y as "a missing output" (a saved Y may then hold NaN)
    missing_outputs = False
    #: whether ``fit`` takes ``groups`` (N,), the demonstration of each row (lfdkit.contracts.Policy)
    takes_groups = False
    #: whether ``predict``'s variance is a predictive variance (metrics that need one use it)
    predicts_variance = True
    #: whether the policy adapts to via-points by its own rule (``with_via_points``); the GP
    #: policies are conditioned by the via-point operator (thesis 6.4.1)
    native_via_points = False
    #: whether ``fit`` takes derivative observations ``dY``, ``dX``, ``derivative_dim``
    takes_derivatives = False
    #: typed inputs (set by the pipeline, restored by ``lfdkit.load_policy``): lets ``predict``
    #: take a mapping name -> values; ``save`` writes it to ``inputs.json``
    input_schema: InputSchema | None = None

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """A subclass's own ``save`` also writes the input schema (:func:`lfdkit.persist.saves_input_schema`)."""
        super().__init_subclass__(**kwargs)
        if "save" in cls.__dict__:
            cls.save = saves_input_schema(cls.__dict__["save"])  # type: ignore[attr-defined]

    def __init__(
        self,
        optimize: bool,
        restarts: int,
        normalize_y: bool,
        replication: str,
        seed: int,
        maxiter: int,
        noise_bounds: tuple[float, float] | None,
        noise_fixed: bool,
    ):
        if replication not in ("auto", "off"):
            raise ValueError(f"replication must be 'auto' or 'off', got {replication!r}")
        self.optimize = bool(optimize)
        self.restarts = int(restarts)
        self.normalize_y = bool(normalize_y)
        self.replication = replication
        self.seed = int(seed)
        self.maxiter = int(maxiter)
        self.noise_bounds = None if noise_bounds is None else (float(noise_bounds[0]), float(noise_bounds[1]))
        self.noise_fixed = bool(noise_fixed)
        self.fit_info: dict[str, Any] = {}
        self._X: np.ndarray | None = None
        self._Y: np.ndarray | None = None
        self._noise_var: np.ndarray | None = None
        self._y_mean = np.zeros(0)
        self._y_std = np.ones(0)

    @property
    def is_fitted(self) -> bool:
        return bool(self.gps)  # type: ignore[attr-defined]  # one GP per output (LMCPolicy overrides)

    @property
    def input_dim(self) -> int:
        return 0 if self._X is None else int(self._X.shape[1])

    @property
    def output_dim(self) -> int:
        return 0 if self._Y is None else int(self._Y.shape[1])

    def __call__(self, Xs: np.ndarray) -> np.ndarray:
        """The predictive mean (n*, m)."""
        return self.predict(Xs).mean  # type: ignore[attr-defined]

    # ------------------------------------------------------------------ fit
    def _new_noise(self, value: Any) -> Parameter:
        return Parameter(value, bounds=self.noise_bounds, fixed=self.noise_fixed)

    @staticmethod
    def _check_noise_var(noise_var: np.ndarray | None, Y: np.ndarray) -> np.ndarray | None:
        """Per-sample noise variances (N, m) or (N, 1) as (N, m), checked against Y."""
        if noise_var is None:
            return None
        noise_var = as_2d(noise_var, "noise_var")
        if noise_var.shape[1] == 1 and Y.shape[1] > 1:
            noise_var = np.repeat(noise_var, Y.shape[1], axis=1)
        if noise_var.shape != Y.shape or np.any(noise_var < 0):
            raise ValueError(f"noise_var must be >= 0 with the shape of Y {Y.shape}, got {noise_var.shape}")
        return noise_var

    def _set_scaling(self, Y: np.ndarray) -> None:
        """Output standardisation (mean 0, std 1 per output; NaN = missing) if ``normalize_y``,
        scale-aware (:func:`lfdkit.gp.scaling.standardise_outputs`: a relative rule for constant
        outputs; an output whose variances float64 cannot hold is a DataError naming it)."""
        self._y_mean, self._y_std = standardise_outputs(Y, self.normalize_y)

    def _optimize(self, gp: Any, rng: np.random.Generator) -> tuple[dict[str, Any], Any]:
        """Fit gp's hyperparameters (if ``optimize``): its fit info and the optimiser's result (or None)."""
        if self.optimize:
            res = maximize(gp.objective, gp.parameters(), restarts=self.restarts, seed=rng, maxiter=self.maxiter)
            return res.to_dict(), res
        with torch.no_grad():
            return {"lml": float(gp.log_marginal_likelihood())}, None

    # -------------------------------------------------------------- predict
    def _query(self, Xs: np.ndarray, noise_var: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Checked query inputs Xs (n*, d) and the extra noise variances at them (n*, m)."""
        if not self.is_fitted:
            raise RuntimeError(f"{self._label}.predict before fit")
        Xs = query_design(self, Xs)  # a mapping name -> values uses the input schema
        if Xs.shape[1] != self.input_dim:
            raise ValueError(f"Xs has {Xs.shape[1]} columns, the policy was fitted on {self.input_dim}")
        ns, m = Xs.shape[0], self.output_dim
        extra = np.zeros((ns, m))
        if noise_var is not None:
            extra = query_noise_var(noise_var, ns, m)
        return Xs, extra

    # ----------------------------------------------------------- save/load
    def _settings_spec(self, **extra: Any) -> dict[str, Any]:
        """The optimiser settings of :meth:`to_spec`, ``extra`` before ``maxiter`` and ``seed``."""
        return {
            "optimize": self.optimize,
            "restarts": self.restarts,
            "normalize_y": self.normalize_y,
            "replication": self.replication,
            "noise_fixed": self.noise_fixed,
            "noise_bounds": list(self.noise_bounds or DEFAULT_BOUNDS),
            **extra,
            "maxiter": self.maxiter,
            "seed": self.seed,
        }

    def _data_arrays(self, **extra: np.ndarray) -> dict[str, np.ndarray]:
        """The training data and scaling for ``arrays.npz`` (``extra`` before ``noise_var``)."""
        if not self.is_fitted or self._X is None or self._Y is None:
            raise RuntimeError(f"{self._label}.save before fit")
        arrays: dict[str, np.ndarray] = {"X": self._X, "Y": self._Y, "y_mean": self._y_mean, "y_std": self._y_std}
        arrays.update(extra)
        if self._noise_var is not None:
            arrays["noise_var"] = self._noise_var
        return arrays

    def _fit_info_json(self) -> dict[str, Any]:
        return json.loads(json.dumps(self.fit_info, default=float))

    def _load_data(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore the training data and scaling written by :meth:`_data_arrays`; ``Y`` may hold
        NaN (a missing output) only for a policy whose ``fit`` takes it (``missing_outputs``),
        otherwise it must be finite as ``fit`` requires (a :class:`DataError` naming the file)."""
        self._X = np.asarray(arrays["X"], dtype=np.float64)
        self._Y = np.asarray(arrays["Y"], dtype=np.float64)
        if not self.missing_outputs and np.isnan(self._Y).any():
            from lfdkit.errors import DataError
            from lfdkit.persist import ARRAYS_FILE

            raise DataError(f"{getattr(arrays, 'source', '') or ARRAYS_FILE}: array 'Y' (training outputs) "
                            f"has NaN values, which a {self.type_name!r} policy never fits on")
        self._noise_var = np.asarray(arrays["noise_var"], dtype=np.float64) if "noise_var" in arrays else None
        self._y_mean = np.asarray(arrays["y_mean"], dtype=np.float64)
        self._y_std = np.asarray(arrays["y_std"], dtype=np.float64)

    @classmethod
    def load(cls, directory: str | Path) -> Any:
        """Load a policy saved by :meth:`save` (through ``lfdkit.build``)."""
        from lfdkit.persist import load_policy

        policy = load_policy(directory)
        if not isinstance(policy, cls):
            raise TypeError(f"{directory} holds a {type(policy).__name__}, not a {cls.__name__}")
        return policy
