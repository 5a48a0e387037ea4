"""Typed policy inputs: which design-matrix columns hold which task variable.

A task declares its inputs (``phase`` real, ``size`` integer, ``letter``
categorical with levels, ``pose`` SE(3), ...). :class:`InputSchema` turns a
mapping ``{variable name: values}`` into the float design matrix a policy
works on, so that policies accept both plain ``(n, D)`` arrays and mappings::

    schema.encode({"phase": s, "size": 4, "letter": "G"})   # -> (len(s), 3)

Columns follow the order of the variables; a categorical value is replaced
by its index in the levels; an SE(3) pose takes 6 columns (axis-angle in rad,
then translation), read from the channels ``<name>_rx, <name>_ry, <name>_rz,
<name>_x, <name>_y, <name>_z`` of the demonstrations. Numerics only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfdkit.errors import DataError

SE3_SUFFIXES: tuple[str, ...] = ("_rx", "_ry", "_rz", "_x", "_y", "_z")


@dataclass(frozen=True)
class Variable:
    """One policy input variable."""

    name: str
    type: str = "real"  #: real | integer | categorical | se3
    levels: tuple[str, ...] | None = None

    @property
    def width(self) -> int:
        """Number of design-matrix columns (6 for an SE(3) pose, else 1)."""
        return 6 if self.type == "se3" else 1

    @property
    def columns(self) -> list[str]:
        """Demonstration channel/attribute names that fill this variable's columns."""
        return [self.name + s for s in SE3_SUFFIXES] if self.type == "se3" else [self.name]


class InputSchema:
    """The typed input variables of a policy, in column order."""

    def __init__(self, variables: Sequence[Variable]):
        self.variables = list(variables)
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise DataError(f"input variables must have distinct names, got {names}")
        self.width = sum(v.width for v in self.variables)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.variables]

    def column_names(self) -> list[str]:
        """The ``D`` demonstration columns behind the design matrix, in order."""
        return [c for v in self.variables for c in v.columns]

    def slices(self) -> dict[str, slice]:
        """Variable name -> its columns in the design matrix."""
        out, start = {}, 0
        for v in self.variables:
            out[v.name] = slice(start, start + v.width)
            start += v.width
        return out

    def levels(self) -> dict[str, list[str]]:
        return {v.name: list(v.levels) for v in self.variables if v.levels}

    def encode(self, X: Any) -> np.ndarray:
        """``(n, D)`` float64 design matrix from an array or a mapping name -> values.

        In a mapping, a scalar is repeated on every row; a categorical variable
        takes level strings (or their integer codes); an SE(3) pose takes an
        ``(n, 6)`` array (or one ``(6,)`` pose).
        """
        if not isinstance(X, Mapping):
            A = np.asarray(X, dtype=np.float64)
            if A.ndim == 1 and self.width == 1:
                A = A[:, None]
            if A.ndim != 2 or A.shape[1] != self.width:
                raise DataError(f"inputs must have shape (n, {self.width}) for {self.names}, got {A.shape}")
            return A
        unknown = sorted(set(X) - set(self.names))
        missing = [n for n in self.names if n not in X]
        if unknown or missing:
            raise DataError(f"input mapping: unknown {unknown}, missing {missing}; variables are {self.names}")
        parts = [self._encode_one(v, X[v.name]) for v in self.variables]
        n = max(len(p) for p in parts)
        cols = []
        for v, p in zip(self.variables, parts):
            if len(p) not in (1, n):
                raise DataError(f"input {v.name!r}: {len(p)} rows, others have {n}")
            cols.append(np.broadcast_to(p, (n, v.width)))
        return np.concatenate(cols, axis=1).astype(np.float64)

    @staticmethod
    def _encode_one(v: Variable, value: Any) -> np.ndarray:
        if v.type == "se3":
            a = np.asarray(value, dtype=np.float64)
            a = a[None, :] if a.ndim == 1 else a
            if a.ndim != 2 or a.shape[1] != 6:
                raise DataError(f"input {v.name!r}: an SE(3) pose needs 6 values (axis-angle, translation)")
            return a
        values = np.atleast_1d(np.asarray(value))
        if v.type == "categorical":
            levels = list(v.levels or ())
            codes = []
            for x in values.tolist():
                if isinstance(x, str):
                    if x not in levels:
                        raise DataError(f"input {v.name!r}: {x!r} is not one of the levels {levels}")
                    codes.append(levels.index(x))
                elif isinstance(x, (int, float)) and float(x).is_integer() and 0 <= x < len(levels):
                    codes.append(int(x))
                else:
                    raise DataError(f"input {v.name!r}: {x!r} is not a level or level index of {levels}")
            return np.asarray(codes, dtype=np.float64)[:, None]
        try:
            a = values.astype(np.float64)[:, None]
        except ValueError:
            raise DataError(f"input {v.name!r}: expected numbers, got {values.tolist()!r}") from None
        if v.type == "integer" and not np.all(np.equal(np.round(a), a)):
            raise DataError(f"input {v.name!r} is an integer variable, got {values.tolist()!r}")
        return a

    def to_json(self) -> list[dict[str, Any]]:
        return [{"name": v.name, "type": v.type, **({"levels": list(v.levels)} if v.levels else {})}
                for v in self.variables]

    @classmethod
    def from_json(cls, items: Sequence[Mapping[str, Any]]) -> InputSchema:
        return cls([Variable(d["name"], d.get("type", "real"), tuple(d["levels"]) if d.get("levels") else None)
                    for d in items])


def as_design(policy: Any, X: Any) -> np.ndarray:
    """``X`` as a design matrix for ``policy``: arrays pass through, mappings are encoded
    with the policy's ``input_schema`` (set by the pipeline and restored by ``load_policy``)."""
    if isinstance(X, Mapping):
        schema = getattr(policy, "input_schema", None)
        if schema is None:
            raise DataError("this policy has no input schema: pass a plain (n, d) array")
        return schema.encode(X)
    return np.asarray(X, dtype=np.float64)
