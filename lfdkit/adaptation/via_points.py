"""Via-point constraints (thesis 6.4.1, 6.77-6.90): a new policy through given points.

A via-point ``(x_v, y_v)`` with variance ``sigma_v^2`` asks the policy to give ``y_v`` at ``x_v``
with that precision (6.80); a set of them is the constraint distribution ``N(y_v, Sigma_v)`` with
``Sigma_v = k_v(X_v, X_v)``, ``k_v(x, x') = sigma_v(x) sigma_v(x') c(x, x')`` (6.81, 6.85). The
adapted policy is the normalised product of the policy's predictive distribution with the
constraint (6.79, 6.87-6.89). A via-point constrains the policy's output at ``x_v`` itself (a
query at ``x_v`` is the same random variable). Because the product is taken over the *joint*
predictive of the query inputs and the via-point inputs, it is computed exactly as Gaussian
conditioning
(:func:`lfdkit.adaptation.gaussian.condition`): the constraint moves the policy at the via-points
and, through the policy's covariance (the correlation of the mean and, with an SE task-noise
correlation, of the task uncertainty), everywhere nearby. Nothing is refitted.

``sigma_v`` is given per point (one value, or one per output), or as a smooth variance profile
``sigma_v^2(x)`` (log-linear interpolation over input column 0, evaluated at the via-points),
which the thesis recommends so that the adapted mean has no peaks. An output of a via-point
given as NaN is left unconstrained (constrain x and z but not theta, say).

The adapted policy keeps the ``input_schema`` of the policy it adapts, so that, like the base
policies, it predicts from a mapping ``{input name: values}`` as well as from an array.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lfdkit.adaptation.adapted import AdaptedPolicy
from lfdkit.adaptation.gaussian import condition
from lfdkit.errors import DataError, LfdkitError
from lfdkit.inputs import InputSchema
from lfdkit.persist import saves_input_schema, write_adapted
from lfdkit.policies.base import query_design
from lfdkit.policies.gp import Prediction
from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation


def _as_2d(a: Any, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must have shape (M, k), got {a.shape}")
    return a


def width_problem(index: int, count: int, field: str, given: int, expected: int, what: str) -> str | None:
    """The message when via-point ``index``'s ``field`` (``input`` or ``output``) has ``given``
    values where the policy has ``expected`` (``what`` names them), else None."""
    if given == expected:
        return None
    every = " (as every via-point: they all have the same width)" if count > 1 else ""
    fix = "one value per input column" if field == "input" else "one value per output (null leaves an output free)"
    return (f"via-point {index}: its {field} has {given} value(s), but the policy has {expected} {what}{every}; "
            f"give {fix}")


class ViaPoints:
    """The via-point operator; :meth:`apply` returns a :class:`ViaPointPolicy`.

    Args:
        inputs: (M, d) via-point inputs ``X_v`` (a 1-D array is one column).
        outputs: (M, m) desired outputs ``y_v``; NaN leaves an output unconstrained.
        variance: ``sigma_v^2``: a float, (M,) or (M, m) (output units squared). Ignored where
            ``profile`` is given.
        profile: optional smooth variance profile ``(x (P,), variance (P,))`` over input column 0.
        correlation: ``c(x, x')`` between via-points (default white, 6.44; SE 6.45 couples them).
    """

    def __init__(self, inputs: Any, outputs: Any, variance: Any = 1e-6,
                 profile: tuple[Sequence[float], Sequence[float]] | None = None, correlation: Any = None):
        self.inputs = _as_2d(inputs, "inputs")
        self.outputs = _as_2d(outputs, "outputs")
        M, m = self.outputs.shape
        if self.inputs.shape[0] != M:
            raise ValueError(f"{self.inputs.shape[0]} via-point inputs but {M} outputs")
        if profile is not None:
            px, pv = (np.asarray(a, dtype=np.float64) for a in profile)
            if px.ndim != 1 or px.shape != pv.shape or np.any(pv <= 0) or np.any(np.diff(px) <= 0):
                raise ValueError("profile must be (x increasing, variance > 0) of equal length")
            var = np.exp(np.interp(self.inputs[:, 0], px, np.log(pv)))[:, None] * np.ones((1, m))
        else:
            v = np.asarray(variance, dtype=np.float64)
            if v.ndim == 1:  # one value per via-point
                if v.shape[0] != M:
                    raise ValueError(f"variance has {v.shape[0]} values for {M} via-points")
                v = v[:, None]
            elif v.ndim == 2 and v.shape != (M, m):
                raise ValueError(f"variance must have shape ({M}, {m}), got {v.shape}")
            var = np.broadcast_to(v, (M, m)).copy()
        if np.any(~np.isfinite(var)) or np.any(var <= 0):
            raise ValueError("via-point variances must be finite and > 0")
        self.variance = var
        self.correlation = correlation if correlation is not None else WhiteCorrelation()

    def apply(self, policy: Any) -> "ViaPointPolicy":
        """A new policy: ``policy`` (deep-copied, untouched) times the via-point constraint.

        Raises:
            DataError: the via-points' inputs or outputs are not as wide as the (fitted)
                policy's inputs and outputs.
        """
        return self.apply_to(copy.deepcopy(policy))

    def apply_to(self, policy: Any) -> "ViaPointPolicy":
        """Like :meth:`apply`, but wrapping ``policy`` itself (no copy)."""
        self.check_widths(policy)
        return ViaPointPolicy(policy, self)

    def check_widths(self, policy: Any) -> None:
        """A :class:`DataError` naming the via-point and the widths when ``policy`` (fitted, with
        ``input_dim`` / ``output_dim``) has other numbers of input columns or outputs."""
        schema = getattr(policy, "input_schema", None)
        M = self.inputs.shape[0]
        problems = []
        d = int(getattr(policy, "input_dim", 0) or 0)
        if d:
            cols = f" ({', '.join(schema.column_names())})" if schema is not None and schema.width == d else ""
            problems.append(width_problem(0, M, "input", self.inputs.shape[1], d, f"input column(s){cols}"))
        m = int(getattr(policy, "output_dim", 0) or 0)
        if m:
            problems.append(width_problem(0, M, "output", self.outputs.shape[1], m, "output(s)"))
        found = [p for p in problems if p]
        if found:
            raise DataError("; ".join(found))

    def constraint_cov(self, j: int, rows: np.ndarray) -> np.ndarray:
        """``Sigma_v`` (k, k) of output ``j`` for the via-points ``rows`` (6.85)."""
        sd = np.sqrt(self.variance[rows, j])
        return sd[:, None] * sd[None, :] * self.correlation(self.inputs[rows], self.inputs[rows])


class ViaPointPolicy(AdaptedPolicy):
    """A policy adapted through via-points (returned by :meth:`ViaPoints.apply`).

    ``predict(Xs, full_cov=False)`` gives a :class:`~lfdkit.policies.gp.Prediction` whose
    ``var``/``cov`` is the adapted predictive (co)variance; after conditioning on the policy
    value the split into latent and task uncertainty no longer applies, so ``latent_var`` holds
    the same values and ``noise_var`` zeros. ``Xs`` may be a mapping name -> values, encoded
    with ``input_schema`` (the base policy's). Can itself be adapted again.
    """

    def __init__(self, base: Any, via: ViaPoints):
        self.base = base
        self.via = via
        self.input_schema: InputSchema | None = getattr(base, "input_schema", None)

    @property
    def input_dim(self) -> int:
        return int(getattr(self.base, "input_dim", 0) or self.via.inputs.shape[1])

    @property
    def output_dim(self) -> int:
        return int(getattr(self.base, "output_dim", 0) or self.via.outputs.shape[1])

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction:
        Xs = query_design(self, Xs)  # a mapping name -> values uses the input schema
        n = Xs.shape[0]
        v = self.via
        # a query at a via-point input is the same random variable pi(x_v) (6.80): predict the
        # joint distribution over the distinct inputs of queries and via-points
        Z, inv = np.unique(np.vstack([Xs, v.inputs]), axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        q, vidx = inv[:n], inv[n:]
        joint = self.base.predict(Z, full_cov=True)
        m = joint.mean.shape[1]
        mean = np.empty((n, m))
        var = np.empty((n, m))
        cov = np.empty((m, n, n)) if full_cov else None
        for j in range(m):
            rows = np.flatnonzero(np.isfinite(v.outputs[:, j]))
            mu_j, S_j = condition(joint.mean[:, j], joint.cov[j], vidx[rows], v.outputs[rows, j],
                                  v.constraint_cov(j, rows))
            mean[:, j] = mu_j[q]
            var[:, j] = np.clip(np.diag(S_j)[q], 0.0, None)
            if cov is not None:
                cov[j] = S_j[np.ix_(q, q)]
        return self._prediction(mean, var, cov)

    @saves_input_schema
    def save(self, directory: str | Path) -> Path:
        """Save into ``directory``: the base policy in ``base/`` (its own format, recursively) and
        the via-points (``via_inputs``, ``via_outputs`` with NaN for free outputs, ``via_variance``
        in ``arrays.npz``; the correlation in ``policy.json``); :func:`lfdkit.load_policy` reads it."""
        to_spec = getattr(self.via.correlation, "to_spec", None)
        if to_spec is None:
            raise LfdkitError(f"cannot save the via-point policy: its correlation "
                              f"{type(self.via.correlation).__name__} has no to_spec()")
        return write_adapted(directory, {"type": "via_points", "correlation": to_spec()},
                             {"via_inputs": self.via.inputs, "via_outputs": self.via.outputs,
                              "via_variance": self.via.variance}, {"base": self.base})

    @classmethod
    def from_saved(cls, spec: Any, arrays: Any, parts: list[Any]) -> "ViaPointPolicy":
        """The policy written by :meth:`save` (``parts``: the loaded base policy)."""
        if len(parts) != 1:
            raise DataError(f"'parts' must name one base policy, got {len(parts)}")
        corr = spec["correlation"]
        if not isinstance(corr, dict) or corr.get("type") not in ("white", "se"):
            raise DataError(f"adapted.correlation must be {{type: white}} or {{type: se, lengthscale}}, "
                            f"got {corr!r}")
        correlation = (WhiteCorrelation() if corr["type"] == "white"
                       else SECorrelation(corr.get("lengthscale", 0.1)))
        inputs, outputs, variance = arrays["via_inputs"], arrays["via_outputs"], arrays["via_variance"]
        for key in ("via_inputs", "via_outputs", "via_variance"):
            if arrays[key].ndim != 2:
                raise DataError(f"{arrays.source}: array {key!r} has shape {arrays[key].shape}, expected 2-D")
        if not np.isfinite(inputs).all() or np.isinf(outputs).any():
            raise DataError(f"{arrays.source}: the via-point inputs must be finite and the outputs "
                            f"finite or NaN (free)")
        via = ViaPoints(inputs, outputs, variance=variance, correlation=correlation)
        return via.apply_to(parts[0])
