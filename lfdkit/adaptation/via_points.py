"""Via-point constraints (thesis 6.4.1, 6.77-6.90): a new policy through given points.

A via-point ``(x_v, y_v)`` with variance ``sigma_v^2`` asks the policy to give ``y_v`` at ``x_v``
with that precision (6.80); a set of them is the constraint distribution ``N(y_v, Sigma_v)`` with
``Sigma_v = k_v(X_v, X_v)``, ``k_v(x, x') = sigma_v(x) sigma_v(x') c(x, x')`` (6.81, 6.85). The
adapted policy is the normalised product of the policy's predictive distribution with the
constraint (6.79, 6.87-6.89). Because the product is taken over the *joint* predictive of the
query inputs and the via-point inputs, it is computed exactly as Gaussian conditioning
(:func:`lfdkit.adaptation.gaussian.condition`). Nothing is refitted.

**What is constrained: the smooth part.** The policy's output is ``y = s + w``: a smooth part
``s`` (the latent function f and any *correlated* task noise, e.g. the SE-correlated
uncertainty of the heteroscedastic model) and a white part ``w`` (homoscedastic noise, white
task noise, White kernel terms: independent between any two samples), declared by the
prediction's ``white_var`` (:class:`~lfdkit.policies.gp.Prediction`). The via-point conditions
``s(x_v)``; ``w`` cannot be predicted from anything, so it is kept, unchanged, in the adapted
predictive (``cov = S' + diag(white_var)``). Conditioning the noisy ``y(x_v)`` instead would mostly
use up that one sample's own noise: a one-sample spike at ``x_v`` and hardly any change beside
it. The constraint moves the policy at the via-points and, through the covariance of ``s``,
everywhere nearby (along the lengthscale of the kernel; with an SE task-noise correlation also
along its lengthscale). A query at ``x_v`` is the same random variable ``s(x_v)`` (plus its own
white noise).

``sigma_v`` is given per point (one value, or one per output), or as a smooth variance profile
``sigma_v^2(x)`` (log-linear interpolation over input column 0, evaluated at the via-points),
which the thesis recommends so that the adapted mean has no peaks. An output of a via-point
given as NaN is left unconstrained (constrain x and z but not theta, say).

Inputs are numbers (one per design column; a categorical column holds its level code), or, as
the policies' ``predict`` takes them, with level names: rows mixing numbers and level names
(``[[1.0, 0.25, "right"]]``, one entry per design column) or a mapping ``{input name: values}``.
Those are encoded with the ``input_schema`` of the policy the operator is applied to
(:func:`encode_inputs`), which checks the names against the input's levels.

The adapted policy keeps the ``input_schema`` of the policy it adapts, so that, like the base
policies, it predicts from a mapping ``{input name: values}`` as well as from an array.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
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


def white_only(kernel: Any) -> bool:
    """Whether ``kernel`` (a :class:`~lfdkit.gp.kernels.base.Kernel`) is white noise only: every
    term of it index dependent (White), so that a policy with it has no smooth part for a
    via-point to condition beyond the via-point's own input. A product is white when one of its
    factors is, a sum or other combination when all of its children are."""
    from lfdkit.gp.kernels.combination import Product

    children = kernel.children()
    if not children:
        return bool(kernel.index_dependent)
    if isinstance(kernel, Product):
        return any(white_only(k) for k in children)
    return all(white_only(k) for k in children)


def numeric_inputs(inputs: Any) -> np.ndarray | None:
    """``inputs`` as a float (M, d) array when they are plain numbers, else None (a mapping, or
    rows holding level names, which need the policy's input schema: :func:`encode_inputs`)."""
    if isinstance(inputs, Mapping):
        return None
    try:
        A = np.asarray(inputs, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return _as_2d(A, "inputs")


def _row_values(row: Any) -> list[Any]:
    if isinstance(row, (str, bytes, int, float, np.generic)):
        return [row]
    return list(np.asarray(row, dtype=object).reshape(-1).tolist()) if isinstance(row, np.ndarray) else list(row)


def row_problems(schema: InputSchema, row: Any) -> list[tuple[int, str]]:
    """``(design column, message)`` for each entry of one via-point input ``row`` (one entry per
    design column: a number, or a level name in a categorical column) that its input does not
    take; empty when the row encodes (rows of the wrong width are :func:`width_problem`'s)."""
    values = _row_values(row)
    if len(values) != schema.width:
        return []
    problems: list[tuple[int, str]] = []
    start = 0
    for v in schema.variables:
        part = values[start:start + v.width]
        one = InputSchema([v])
        if v.type != "categorical" and any(isinstance(x, str) for x in part):
            word = next(x for x in part if isinstance(x, str))
            problems.append((start, f"{word!r} is a name, but input {v.name!r} is {v.type}: give a number"))
        else:
            try:
                one.encode({v.name: np.asarray(part, dtype=np.float64)[None, :] if v.type == "se3" else part[0]})
            except (DataError, ValueError) as exc:
                problems.append((start, str(exc)))
        start += v.width
    return problems


def encode_inputs(schema: InputSchema | None, inputs: Any, count: int) -> np.ndarray:
    """The (M, D) design matrix of ``count`` via-point inputs given as numbers, as rows mixing
    numbers and level names (one entry per design column), or as a mapping name -> values,
    encoded and checked with ``schema`` (level names against the levels, codes 0..m-1, integers).

    Raises:
        DataError: naming the via-point and the input when an entry is not a value of its input,
            when a row is not one entry per design column, or when names are given and the
            policy has no input schema.
    """
    A = numeric_inputs(inputs)
    if schema is None:
        if A is None:
            raise DataError("the via-point inputs name categorical levels (or are a mapping input name -> "
                            "values), but the policy has no input schema to encode them with: give the "
                            "inputs as numbers (level codes)")
        return A
    if isinstance(inputs, Mapping):
        X = schema.encode(inputs)
    elif A is not None:
        if A.shape[1] != schema.width:
            return A  # the width check names the via-point and the columns
        X = schema.encode(A)
    else:
        rows = list(inputs) if not isinstance(inputs, (str, bytes)) else [inputs]
        out = []
        for i, row in enumerate(rows):
            values = _row_values(row)
            if len(values) != schema.width:
                msg = width_problem(i, len(rows), "input", len(values), schema.width,
                                    f"input column(s) ({', '.join(schema.column_names())})")
                raise DataError(msg or "")
            found = row_problems(schema, row)
            if found:
                raise DataError("; ".join(f"via-point {i}: input entry {k}: {m}" for k, m in found))
            cols = []
            start = 0
            for v in schema.variables:
                part = values[start:start + v.width]
                cols.append(np.asarray(part, dtype=np.float64)[None, :] if v.type == "se3" else part[0])
                start += v.width
            out.append(schema.encode(dict(zip(schema.names, cols))))
        X = np.vstack(out) if out else np.zeros((0, schema.width))
    if X.shape[0] != count:
        raise DataError(f"{X.shape[0]} via-point inputs but {count} outputs")
    return X


class ViaPoints:
    """The via-point operator; :meth:`apply` returns a :class:`ViaPointPolicy`.

    Args:
        inputs: (M, d) via-point inputs ``X_v`` (a 1-D array is one column; level codes in a
            categorical column), or with level names: M rows of one entry per design column
            (``[[1.0, 0.25, "right"]]``) or a mapping input name -> values (M rows); these are
            encoded with the policy's ``input_schema`` when the operator is applied
            (``inputs`` is None until then).
        outputs: (M, m) desired outputs ``y_v``; NaN leaves an output unconstrained.
        variance: ``sigma_v^2``: a float, (M,) or (M, m) (output units squared). Ignored where
            ``profile`` is given.
        profile: optional smooth variance profile ``(x (P,), variance (P,))`` over input column 0.
        correlation: ``c(x, x')`` between via-points (default white, 6.44; SE 6.45 couples them).
    """

    def __init__(self, inputs: Any, outputs: Any, variance: Any = 1e-6,
                 profile: tuple[Sequence[float], Sequence[float]] | None = None, correlation: Any = None):
        self.outputs = _as_2d(outputs, "outputs")
        M, m = self.outputs.shape
        self.given_inputs = inputs
        self.inputs: np.ndarray | None = numeric_inputs(inputs)
        if self.inputs is not None and self.inputs.shape[0] != M:
            raise ValueError(f"{self.inputs.shape[0]} via-point inputs but {M} outputs")
        self._variance_given, self._profile = variance, profile
        if profile is not None:
            px, pv = (np.asarray(a, dtype=np.float64) for a in profile)
            if px.ndim != 1 or px.shape != pv.shape or np.any(pv <= 0) or np.any(np.diff(px) <= 0):
                raise ValueError("profile must be (x increasing, variance > 0) of equal length")
            self._profile = (px, pv)
            var = None if self.inputs is None else self._profile_variance(self.inputs)
        else:
            v = np.asarray(variance, dtype=np.float64)
            if v.ndim == 1:  # one value per via-point
                if v.shape[0] != M:
                    raise ValueError(f"variance has {v.shape[0]} values for {M} via-points")
                v = v[:, None]
            elif v.ndim == 2 and v.shape != (M, m):
                raise ValueError(f"variance must have shape ({M}, {m}), got {v.shape}")
            var = np.broadcast_to(v, (M, m)).copy()
        if var is not None and (np.any(~np.isfinite(var)) or np.any(var <= 0)):
            raise ValueError("via-point variances must be finite and > 0")
        #: (M, m) sigma_v^2; None while the inputs wait to be encoded (with a profile)
        self.variance: np.ndarray | None = var
        self.correlation = correlation if correlation is not None else WhiteCorrelation()

    def _profile_variance(self, inputs: np.ndarray) -> np.ndarray:
        assert self._profile is not None
        px, pv = self._profile
        m = self.outputs.shape[1]
        return np.exp(np.interp(inputs[:, 0], px, np.log(pv)))[:, None] * np.ones((1, m))

    def encoded(self, schema: InputSchema | None) -> "ViaPoints":
        """These via-points with numeric inputs, encoded and checked with ``schema`` (a policy's
        ``input_schema``; :func:`encode_inputs`): ``self`` when there is nothing to encode, else a
        new operator (this one is left as it is)."""
        if self.inputs is not None and schema is None:
            return self
        X = encode_inputs(schema, self.given_inputs, self.outputs.shape[0])
        if self.inputs is not None and np.array_equal(X, self.inputs):
            return self
        variance = self._variance_given if self._profile is None else 1e-6
        return ViaPoints(X, self.outputs, variance=variance, profile=self._profile, correlation=self.correlation)

    def apply(self, policy: Any, context: Any = None) -> "ViaPointPolicy":
        """A new policy: ``policy`` (deep-copied, untouched) times the via-point constraint
        (``context``, the run's as every adaptation takes it, is not used).

        Raises:
            DataError: the via-points' inputs or outputs are not as wide as the (fitted)
                policy's inputs and outputs.
        """
        return self.apply_to(copy.deepcopy(policy))

    def apply_to(self, policy: Any) -> Any:
        """Like :meth:`apply`, but wrapping ``policy`` itself (no copy).

        A policy that declares ``native_via_points = True`` (a movement primitive with its own
        via-point rule: ProMP conditioning, KMP's extended reference; :class:`lfdkit.contracts.Policy`)
        is asked for the adapted policy itself, ``policy.with_via_points(inputs, outputs,
        variance)``, with white (independent) via-points; a correlation between them is refused."""
        via = self.encoded(policy.input_schema)
        via.check_widths(policy)
        if policy.native_via_points:
            if not isinstance(via.correlation, WhiteCorrelation):
                raise DataError(f"via-points: a {type(policy).__name__} conditions on independent via-points; "
                                "its own rule takes no correlation between them (leave 'correlation' out)")
            assert via.inputs is not None and via.variance is not None
            return policy.with_via_points(via.inputs, via.outputs, via.variance)
        assert via.inputs is not None
        if policy.predict(via.inputs, full_cov=True).cov is None:  # e.g. GMR: no joint predictive
            raise DataError(f"via-points: a {type(policy).__name__} gives no covariance between two inputs "
                            "(predict(full_cov=True).cov is None), which conditioning on via-points needs; "
                            "use a GP policy, or a movement primitive with its own via-point rule (promp, kmp)")
        return ViaPointPolicy(policy, via)

    def check_widths(self, policy: Any) -> None:
        """A :class:`DataError` naming the via-point and the widths when ``policy`` (fitted, with
        ``input_dim`` / ``output_dim``) has other numbers of input columns or outputs."""
        schema = getattr(policy, "input_schema", None)
        assert self.inputs is not None, "check_widths of encoded via-points (ViaPoints.encoded)"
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
        assert self.inputs is not None and self.variance is not None
        sd = np.sqrt(self.variance[rows, j])
        return sd[:, None] * sd[None, :] * self.correlation(self.inputs[rows], self.inputs[rows])


class ViaPointPolicy(AdaptedPolicy):
    """A policy adapted through via-points (returned by :meth:`ViaPoints.apply`).

    ``predict(Xs, full_cov=False)`` gives a :class:`~lfdkit.policies.gp.Prediction`: the smooth
    part of the base policy conditioned on the via-points plus the base policy's white part,
    unchanged (see the module docstring). ``latent_var``/``latent_cov`` hold the conditioned
    smooth part (the latent function and any correlated task noise), ``noise_var`` and
    ``white_var`` the white part. ``Xs`` may be a mapping name -> values, encoded with
    ``input_schema`` (the base policy's). Can itself be adapted again.
    """

    def __init__(self, base: Any, via: ViaPoints):
        self.base = base
        self.via = via
        self.input_schema: InputSchema | None = getattr(base, "input_schema", None)

    @property
    def input_dim(self) -> int:
        return int(getattr(self.base, "input_dim", 0) or (0 if self.via.inputs is None else self.via.inputs.shape[1]))

    @property
    def output_dim(self) -> int:
        return int(getattr(self.base, "output_dim", 0) or self.via.outputs.shape[1])

    def predict(self, Xs: Any, full_cov: bool = False) -> Prediction:
        Xs = query_design(self, Xs)  # a mapping name -> values uses the input schema
        n = Xs.shape[0]
        v = self.via
        assert v.inputs is not None
        # a query at a via-point input is the same random variable s(x_v) (6.80): predict the
        # joint distribution over the distinct inputs of queries and via-points
        Z, inv = np.unique(np.vstack([Xs, v.inputs]), axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        q, vidx = inv[:n], inv[n:]
        joint = self.base.predict(Z, full_cov=True)
        m = joint.mean.shape[1]
        white = np.zeros_like(joint.mean) if joint.white_var is None else np.asarray(joint.white_var, float)
        mean = np.empty((n, m))
        svar = np.empty((n, m))
        scov = np.empty((m, n, n)) if full_cov else None
        idx = np.arange(Z.shape[0])
        for j in range(m):
            rows = np.flatnonzero(np.isfinite(v.outputs[:, j]))
            smooth = np.array(joint.cov[j], dtype=np.float64, copy=True)
            smooth[idx, idx] -= white[:, j]  # the covariance of the smooth part s
            mu_j, S_j = condition(joint.mean[:, j], smooth, vidx[rows], v.outputs[rows, j],
                                  v.constraint_cov(j, rows))
            mean[:, j] = mu_j[q]
            svar[:, j] = np.clip(np.diag(S_j)[q], 0.0, None)
            if scov is not None:
                scov[j] = S_j[np.ix_(q, q)]
        return self._prediction(mean, svar, scov, white[q])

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
