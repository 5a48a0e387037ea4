"""Orientation outputs learnt in the tangent space of a reference rotation.

A task may declare an orientation output ``NAME`` recorded as four quaternion channels
(``orientation_outputs:`` of the task file, docs/orientation.md). Learning those four channels
as independent outputs gives predictions that are not unit quaternions (norms 0.999-1.0003 on
``tasks/orientation.yaml``). Instead, for each training set:

1. the reference rotation ``R_ref`` is the Karcher mean of every recorded sample of the
   *training* demonstrations (:func:`lfdkit.lie.so3.karcher_mean`, started from the chordal
   mean; refitted on each evaluation fold, so a test demonstration never shapes it);
2. every sample gets three derived channels ``NAME_tx, NAME_ty, NAME_tz`` (rad), the tangent
   coordinates ``xi = log(R_ref^T R)`` (thesis 6.26-6.28: the logarithmic map, at the
   reference instead of the identity), which the policy learns like any other output;
3. a prediction ``xi* ~ N(mu, Sigma)`` maps back with the exponential map,
   ``R* = R_ref exp(mu)``: an exact rotation, returned as a unit quaternion (norm 1 to
   rounding, ~1e-16) and as an axis-angle vector;
4. the predictive uncertainty is a covariance in the tangent space at the *predicted* rotation:
   with ``R = R_ref exp(mu + e)``, ``e ~ N(0, Sigma)``, to first order
   ``R = R* exp(J_r(mu) e)``, so the perturbation ``delta`` in ``R = R* exp(delta)`` has
   covariance ``J_r(mu) Sigma J_r(mu)^T`` (rad^2; :func:`lfdkit.lie.so3.right_jacobian`).
   ``Sigma`` is ``diag(var)`` of the three tangent outputs (the policies report per-output
   marginal variances; cross-covariances between outputs are not available and taken as 0).

Quaternion sign: ``q`` and ``-q`` are the same rotation; the log map and the chordal mean are
invariant to the sign, so recordings may flip sign from sample to sample. Predicted quaternions
are returned in the hemisphere of the reference's quaternion (``<q*, q_ref> >= 0``), so they vary
continuously along a trajectory.

Limit near pi: the log map at ``R_ref`` is continuous only for rotations less than pi from it
(the cut locus). A recorded sample more than :data:`MAX_ANGLE` (0.9 pi = 162 deg) from the
reference is a :class:`DataError` naming the demonstration and sample: the tangent coordinates
would jump there and the policy would average across the jump. Orientations that spread that
far need several tasks (or outputs with other references).

Numerics only: numpy and :mod:`lfdkit.lie`, nothing from the plumbing.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.errors import DataError
from lfdkit.lie import so3

#: Largest angle (rad) between a recorded rotation and the reference (0.9 pi); see the module docstring.
MAX_ANGLE = 0.9 * np.pi

#: Suffixes of the derived tangent channels of an orientation output ``NAME``.
TANGENT_SUFFIXES = ("_tx", "_ty", "_tz")

#: File written beside a saved policy that learns orientation outputs.
FRAME_FILE = "orientation.json"


class OrientationDeclaration(Protocol):
    """What a task declares per orientation output (``lfdkit.spec.task.OrientationOutputSpec``)."""

    name: str
    quaternion: Sequence[str]
    scalar_first: bool


def tangent_channels(name: str) -> list[str]:
    """The derived channels ``[NAME_tx, NAME_ty, NAME_tz]`` of the orientation output ``name``."""
    return [name + s for s in TANGENT_SUFFIXES]


def recorded_outputs(outputs: Sequence[str], declared: Sequence[OrientationDeclaration]) -> list[str]:
    """``outputs`` with each orientation's tangent channels replaced by its quaternion channels:
    the channels the recorded demonstrations must hold."""
    derived = {c: d for d in declared for c in tangent_channels(d.name)}
    out: list[str] = []
    for o in outputs:
        names = list(derived[o].quaternion) if o in derived else [o]
        out += [n for n in names if n not in out]
    return out


def with_tangent_units(data: Dataset, declared: Sequence[OrientationDeclaration]) -> Dataset:
    """``data`` with the unit ``rad`` recorded for every tangent channel (added later, per fold,
    by :meth:`OrientationFrame.apply`), so that reports and plots give the unit of those outputs."""
    if not declared:
        return data
    rad = {c: "rad" for decl in declared for c in tangent_channels(decl.name)}
    return data.map(lambda d: d.replace(units={**d.units, **rad}))


def _quaternions(d: Demonstration, decl: OrientationDeclaration) -> np.ndarray:
    """``(T, 4)`` (x, y, z, w) unit quaternions of ``decl`` in ``d``; zero ones are a DataError."""
    missing = [c for c in decl.quaternion if c not in d.channels]
    if missing:
        raise DataError(f"demonstration {d.name!r}: orientation output {decl.name!r} needs quaternion "
                        f"channels {', '.join(decl.quaternion)}; missing {', '.join(missing)}")
    q = np.stack([d.channels[c] for c in decl.quaternion], axis=-1)
    if decl.scalar_first:
        q = q[:, [1, 2, 3, 0]]
    n = np.linalg.norm(q, axis=-1)
    bad = np.flatnonzero(~(n > 1e-6))
    if bad.size:
        raise DataError(f"demonstration {d.name!r}: orientation output {decl.name!r}: quaternion "
                        f"({', '.join(decl.quaternion)}) of norm {float(n[bad[0]]):.3g} at sample {int(bad[0])}; "
                        "a rotation needs a non-zero quaternion")
    return q / n[:, None]


@dataclass(frozen=True)
class RotationPrediction:
    """Predicted rotations of one orientation output at ``n`` query inputs.

    Attributes:
        quaternion: ``(n, 4)`` unit quaternions, (x, y, z, w) (or (w, x, y, z) with
            ``scalar_first``), in the hemisphere of the reference (``<q, q_ref> >= 0``).
        rotvec: ``(n, 3)`` axis-angle vectors (rad) of the same rotations, angle in [0, pi].
        tangent: ``(n, 3)`` predicted tangent coordinates ``mu`` at the reference (rad).
        cov: ``(n, 3, 3)`` covariance (rad^2) of ``delta`` in ``R = R* exp(delta)``:
            ``J_r(mu) diag(var) J_r(mu)^T`` (module docstring, point 4).
    """

    quaternion: np.ndarray
    rotvec: np.ndarray
    tangent: np.ndarray
    cov: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """``(n, 3, 3)`` rotation matrices."""
        return so3.exp_map(self.rotvec)


@dataclass(frozen=True)
class OrientationFrame:
    """The reference rotations of a task's orientation outputs, fitted on a training set.

    Attributes:
        names: orientation output names, in declaration order.
        quaternions: per output the four quaternion channel names, as recorded.
        scalar_first: per output, whether the channels are (w, x, y, z).
        references: ``(k, 3)`` axis-angle (rad) reference rotation per output.
        columns: per output the three indices of its tangent channels in the policy's outputs.
    """

    names: tuple[str, ...]
    quaternions: tuple[tuple[str, str, str, str], ...]
    scalar_first: tuple[bool, ...]
    references: np.ndarray
    columns: tuple[tuple[int, int, int], ...]

    @classmethod
    def fit(cls, data: Dataset, outputs: Sequence[str], declared: Sequence[OrientationDeclaration]
            ) -> OrientationFrame:
        """The Karcher mean of every sample of ``data`` (the training demonstrations) per output."""
        refs, cols = [], []
        for decl in declared:
            q = np.concatenate([_quaternions(d, decl) for d in data])
            refs.append(so3.karcher_mean(so3.quat_to_axis_angle(q)))
            cols.append(tuple(list(outputs).index(c) for c in tangent_channels(decl.name)))
        return cls(names=tuple(d.name for d in declared),
                   quaternions=tuple(tuple(d.quaternion) for d in declared),  # type: ignore[misc]
                   scalar_first=tuple(bool(d.scalar_first) for d in declared),
                   references=np.array(refs, dtype=np.float64).reshape(-1, 3), columns=tuple(cols))  # type: ignore[arg-type]

    def _declarations(self) -> list[Any]:
        return [_Decl(n, q, s) for n, q, s in zip(self.names, self.quaternions, self.scalar_first)]

    def apply(self, data: Dataset, max_angle: float = MAX_ANGLE) -> Dataset:
        """``data`` with the tangent channels ``NAME_tx, _ty, _tz`` (rad) of every orientation
        output added: ``log(R_ref^T R)`` per sample. A sample farther than ``max_angle`` from
        the reference is a :class:`DataError` (module docstring, limit near pi)."""
        def add(d: Demonstration) -> Demonstration:
            channels, units = dict(d.channels), dict(d.units)
            for decl, ref in zip(self._declarations(), self.references):
                xi = so3.relative_log(ref, so3.quat_to_axis_angle(_quaternions(d, decl)))
                angle = np.linalg.norm(xi, axis=-1)
                far = np.flatnonzero(angle > max_angle)
                if far.size:
                    i = int(far[0])
                    raise DataError(
                        f"demonstration {d.name!r}: orientation output {decl.name!r}: sample {i} is "
                        f"{np.degrees(angle[i]):.1f} deg from the reference rotation (the mean of the training "
                        f"demonstrations); tangent coordinates are used up to {np.degrees(max_angle):.0f} deg "
                        "(docs/orientation.md, limit near pi)")
                for j, c in enumerate(tangent_channels(decl.name)):
                    channels[c] = xi[:, j]
                    units[c] = "rad"
            return d.replace(channels=channels, units=units)

        return data.map(add)

    def rotations(self, mean: np.ndarray, var: np.ndarray) -> dict[str, RotationPrediction]:
        """Rotations of a policy's prediction: ``mean``, ``var`` ``(n, m)`` over the policy's
        outputs (``Prediction.mean`` / ``.var``); one :class:`RotationPrediction` per output name."""
        mean = np.asarray(mean, dtype=np.float64)
        var = np.asarray(var, dtype=np.float64)
        out: dict[str, RotationPrediction] = {}
        for name, ref, cols, first in zip(self.names, self.references, self.columns, self.scalar_first):
            mu = mean[:, list(cols)]
            sigma = np.zeros(mu.shape + (3,))
            sigma[:, [0, 1, 2], [0, 1, 2]] = var[:, list(cols)]
            R = so3.exp_map(ref) @ so3.exp_map(mu)  # R* = R_ref exp(mu), exact
            q = so3.matrix_to_quat(R)
            q_ref = so3.axis_angle_to_quat(ref)
            q = q * np.where(q @ q_ref < 0, -1.0, 1.0)[:, None]
            J = so3.right_jacobian(mu)
            cov = J @ sigma @ np.swapaxes(J, -1, -2)
            out[name] = RotationPrediction(quaternion=q[:, [3, 0, 1, 2]] if first else q,
                                           rotvec=so3.log_map(R), tangent=mu, cov=cov)
        return out

    # ------------------------------------------------------------------ persistence
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (:meth:`from_dict`)."""
        return {"format": 1, "outputs": [
            {"name": n, "quaternion": list(q), "scalar_first": s, "reference_rotvec": r.tolist(), "columns": list(c)}
            for n, q, s, r, c in zip(self.names, self.quaternions, self.scalar_first, self.references, self.columns)]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = FRAME_FILE) -> OrientationFrame:
        """Read :meth:`to_dict`'s form; anything malformed is a :class:`DataError` naming ``where``."""
        try:
            entries = list(data["outputs"])
            names = tuple(str(e["name"]) for e in entries)
            quats = tuple(tuple(str(c) for c in e["quaternion"]) for e in entries)
            first = tuple(bool(e["scalar_first"]) for e in entries)
            refs = np.array([[float(v) for v in e["reference_rotvec"]] for e in entries], dtype=np.float64)
            cols = tuple(tuple(int(c) for c in e["columns"]) for e in entries)
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"{where}: malformed orientation frame ({type(exc).__name__}: {exc})") from None
        if (any(len(q) != 4 for q in quats) or any(len(c) != 3 or min(c) < 0 for c in cols)
                or refs.reshape(-1, 3).shape[0] != len(names) or not np.all(np.isfinite(refs))):
            raise DataError(f"{where}: malformed orientation frame (4 quaternion channels, 3 columns >= 0 "
                            "and a finite reference_rotvec of 3 numbers per output)")
        return cls(names, quats, first, refs.reshape(-1, 3), cols)  # type: ignore[arg-type]

    def save(self, directory: str | Path) -> Path:
        """Write ``directory/orientation.json``."""
        path = Path(directory) / FRAME_FILE
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return path


@dataclass(frozen=True)
class _Decl:
    name: str
    quaternion: tuple[str, ...]
    scalar_first: bool


def read_frame(policy_dir: str | Path) -> OrientationFrame | None:
    """The orientation frame saved beside a policy (``policy_dir/orientation.json``), or None."""
    from lfdkit.safeio import read_json  # bounded reading of an untrusted file

    path = Path(policy_dir) / FRAME_FILE
    if not path.exists():
        return None
    return OrientationFrame.from_dict(read_json(path), where=str(path))


def predict_rotations(policy: Any, X: Any, frame: OrientationFrame | None = None) -> dict[str, RotationPrediction]:
    """Rotations predicted by ``policy`` at the inputs ``X`` (a design matrix ``(n, D)``, or a
    mapping name -> values that the policy's input schema encodes): one
    :class:`RotationPrediction` per orientation output. ``frame`` defaults to the one the
    pipeline attached to the policy (``policy.orientation_frame``); for a saved policy pass
    :func:`read_frame` of its folder."""
    frame = frame if frame is not None else getattr(policy, "orientation_frame", None)
    if frame is None:
        raise DataError("predict_rotations: no orientation frame: pass frame=read_frame(POLICY_DIR) "
                        "(a policy learnt with orientation_outputs saves orientation.json)")
    schema = getattr(policy, "input_schema", None)
    if schema is not None:
        X = schema.encode(X)  # names or a design matrix, checked against the inputs
    elif isinstance(X, Mapping):
        raise DataError("predict_rotations: inputs by name need the policy's input schema; pass a design matrix")
    pred = policy.predict(np.asarray(X, dtype=np.float64))
    return frame.rotations(pred.mean, pred.var)


__all__ = ["FRAME_FILE", "MAX_ANGLE", "OrientationFrame", "RotationPrediction", "TANGENT_SUFFIXES",
           "predict_rotations", "read_frame", "recorded_outputs", "tangent_channels", "with_tangent_units"]
