"""Typed policy inputs: which design-matrix columns hold which task variable.

A task declares its inputs (``phase`` real, ``size`` integer, ``letter``
categorical with levels, ``pose`` SE(3), ...). :class:`InputSchema` turns a
mapping ``{variable name: values}`` into the float design matrix a policy
works on, so that policies accept both plain ``(n, D)`` arrays and mappings::

    schema.encode({"phase": s, "size": 4, "letter": "G"})   # -> (len(s), 3)

Columns follow the order of the variables; a categorical value is replaced
by its index in the levels, exactly as the demonstrations' attributes are
(:func:`level_index`: a number matches the level written as it, ``0 -> "0"``);
an SE(3) pose takes 6 columns (axis-angle in rad, then translation), read from
the channels ``<name>_rx, <name>_ry, <name>_rz, <name>_x, <name>_y, <name>_z``
of the demonstrations.

This is the one encoder of task inputs: learning, evaluation, adaptation, the
plots and the kernel check all make design matrices through it —
:meth:`InputSchema.design` from demonstrations, :meth:`InputSchema.encode`
from values, :meth:`InputSchema.example` for a dry run, and
:meth:`InputSchema.describe` back to ``name=value`` text
(:meth:`lfdkit.data.demonstration.Dataset.design` builds a schema from column
names and calls it). Numerics only.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from lfdkit.errors import DataError


class Demonstration(Protocol):
    """What the encoder reads of a demonstration (:class:`lfdkit.data.demonstration.Demonstration`,
    which imports this module, so it is described here rather than imported)."""

    name: str
    channels: Mapping[str, np.ndarray]
    attrs: Mapping[str, Any]

    def __len__(self) -> int: ...

    def column(self, key: str, levels: Sequence[str] | None = None) -> np.ndarray: ...


Dataset = Sequence[Demonstration]  #: a sequence of demonstrations (a :class:`~lfdkit.data.demonstration.Dataset`)

SE3_SUFFIXES: tuple[str, ...] = ("_rx", "_ry", "_rz", "_x", "_y", "_z")


def level_index(value: object, levels: Sequence[str]) -> int | None:
    """Index of ``value`` in the categorical ``levels``, or None when it matches none of them.

    A string matches itself; a number matches the level written as it: an int by ``str``
    (``2 -> "2"``), a float by ``repr`` (``0.5 -> "0.5"``) or, when integral, like an int
    (``2.0 -> "2"`` or ``"2.0"``). Booleans match nothing. Numpy scalars count as Python ones.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str):
        forms = [value]
    elif isinstance(value, bool):
        return None
    elif isinstance(value, int):
        forms = [str(value)]
    elif isinstance(value, float):
        forms = ([str(int(value))] if value.is_integer() else []) + [repr(value)]
    else:
        return None
    levels = list(levels)
    for form in forms:
        if form in levels:
            return levels.index(form)
    return None


class InputError(DataError, ValueError):
    """Policy inputs that do not fit the policy (shape, non-finite values, a category code or an
    integer input that is not one): a :class:`DataError` naming the input, and a ``ValueError``
    as the shape errors of the policies always were."""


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

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, InputSchema):
            return NotImplemented
        return self.variables == other.variables

    __hash__ = None  # type: ignore[assignment]  # mutable list of variables

    @classmethod
    def from_specs(cls, variables: Sequence[Any]) -> "InputSchema":
        """The schema of a task's ``inputs`` (objects with ``name``, ``type``, ``levels``)."""
        return cls([Variable(v.name, getattr(v, "type", "real"),
                             tuple(v.levels) if getattr(v, "levels", None) else None) for v in variables])

    def column_variables(self) -> list[Variable]:
        """The variable behind each of the ``width`` design columns (an SE(3) pose fills 6)."""
        return [v for v in self.variables for _ in range(v.width)]

    def __repr__(self) -> str:
        return f"InputSchema({self.variables!r})"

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

    def missing_columns(self, demo: Any, outputs: Sequence[str]) -> list[str]:
        """Every problem of ``demo`` (channels/attrs) for these inputs and ``outputs``, one text per
        variable or output that lacks a column: an SE(3) input names all six of its channels
        (``<name>_rx, _ry, _rz, _x, _y, _z``) and which of them are missing. Empty when complete."""
        have = set(demo.channels) | set(demo.attrs) | {"t", "phase"}
        problems: list[str] = []
        for v in self.variables:
            lacking = [c for c in v.columns if c not in have]
            if not lacking:
                continue
            if v.type == "se3":
                problems.append(f"the channels {', '.join(v.columns)} of se3 input {v.name!r} "
                                f"(axis-angle in rad, then translation), missing {', '.join(lacking)}")
            else:
                problems.append(f"a channel or attribute for input {v.name!r}")
        problems += [f"a channel for output {o!r}" for o in outputs if o not in have]
        return problems

    def levels(self) -> dict[str, list[str]]:
        return {v.name: list(v.levels) for v in self.variables if v.levels}

    def design(self, data: Dataset, outputs: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``X (N, D)``, ``Y (N, m)`` of ``data`` (rows demonstration by demonstration, as
        :meth:`Dataset.groups`): inputs by :meth:`encode_demonstration`, outputs the named
        channels (``t``, ``phase`` or numeric attrs also work). float64."""
        demos = list(data)
        if not demos:
            raise DataError("design: the dataset is empty")
        X = np.concatenate([self.encode_demonstration(d) for d in demos]) if self.variables \
            else np.zeros((sum(len(d) for d in demos), 0))
        Y = np.column_stack([np.concatenate([_numeric(d, o, "output") for d in demos]) for o in outputs]) \
            if len(outputs) else np.zeros((len(X), 0))
        return X, Y

    def encode_demonstration(self, demo: Demonstration) -> np.ndarray:
        """``(T, D)`` float64 design rows of one demonstration, one column per design column:

        - a real input: a channel, ``t``, ``phase`` or a numeric attr (repeated on every sample);
          a text attr is a :class:`DataError` (declare the input categorical);
        - an integer input: the same, every value a whole number;
        - a categorical input: an attr mapped to its index in the levels (:func:`level_index`),
          or a channel of level codes ``0 .. m-1``;
        - an SE(3) input: the six channels ``<name>_rx, _ry, _rz, _x, _y, _z``.

        Every problem is a :class:`DataError` naming the demonstration and the input."""
        cols: list[np.ndarray] = []
        for v in self.variables:
            if v.type == "categorical":
                cols.append(_categorical(demo, v))
            elif v.type == "se3":
                cols += [_numeric(demo, c, f"se3 input {v.name!r} channel") for c in v.columns]
            else:
                values = _numeric(demo, v.name, f"{v.type} input")
                if v.type == "integer":
                    _whole(demo, v.name, values)
                cols.append(values)
        return np.column_stack(cols) if cols else np.zeros((len(demo), 0))

    def example(self, n: int | None = None) -> np.ndarray:
        """``(n, D)`` valid, varied inputs for a dry run (the kernel check builds each kernel
        on them): reals in ``[0.1, 0.9]``, integers ``1..3``, every level code of a categorical
        input, small SE(3) poses (rad, m). ``n``: at least 3 and the largest number of levels."""
        n = n or max([3] + [len(v.levels or ()) for v in self.variables if v.type == "categorical"])
        i = np.arange(n, dtype=np.float64)
        cols: list[np.ndarray] = []
        for v in self.variables:
            if v.type == "integer":
                cols.append(1.0 + i % 3)
            elif v.type == "categorical":
                cols.append(i % max(len(v.levels or ()), 1))
            elif v.type == "se3":
                small = 0.1 * (1 + i % 3)
                cols += [small, 0.5 * small, 0 * i, small, -small, 0 * i]
            else:
                cols.append(np.linspace(0.1, 0.9, n))
        return np.column_stack(cols) if cols else np.zeros((n, 0))

    def describe(self, row: Any, skip: Sequence[str] = ()) -> str:
        """``"name=value, ..."`` of one encoded design row ``(D,)``, the inverse of the encoding
        for reading: a categorical code as its level, an integer as a whole number, an SE(3)
        pose as its six numbers; the variables named in ``skip`` left out."""
        row = np.asarray(row, dtype=np.float64)
        parts = []
        for v, sl in zip(self.variables, self.slices().values()):
            if v.name in skip:
                continue
            vals = row[sl]
            if v.type == "categorical" and v.levels:
                text = v.levels[int(round(float(vals[0])))]
            elif v.type == "se3":
                text = "(" + ", ".join(f"{float(a):.3g}" for a in vals) + ")"
            elif v.type == "integer":
                text = str(int(round(float(vals[0]))))
            else:
                text = f"{float(vals[0]):.4g}"
            parts.append(f"{v.name}={text}")
        return ", ".join(parts)

    @classmethod
    def of_columns(cls, names: Sequence[str], levels: Mapping[str, Sequence[str]] | None = None,
                   integers: Collection[str] = ()) -> InputSchema:
        """A schema with one column per name (:meth:`Dataset.design`): categorical where
        ``levels`` lists the name, integer where ``integers`` does, else real."""
        levels = levels or {}
        return cls([Variable(n, "categorical", tuple(levels[n])) if n in levels
                    else Variable(n, "integer" if n in integers else "real") for n in names])

    def encode(self, X: Any) -> np.ndarray:
        """``(n, D)`` float64 design matrix from an array or a mapping name -> values.

        In a mapping, a scalar is repeated on every row; a categorical variable
        takes its levels, strings or numbers matching them as in the training data
        (``0`` or ``"0"`` for the level ``"0"``), or, where no level is a number,
        level indices ``0 .. m-1``; an SE(3) pose takes an ``(n, 6)`` array (or one
        ``(6,)`` pose).
        """
        if not isinstance(X, Mapping):
            try:
                A = np.asarray(X, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"inputs must be numbers of shape (n, {self.width}) for {self.names} "
                                f"(or a mapping input name -> values), got {type(X).__name__}") from None
            if A.ndim == 1 and self.width == 1:
                A = A[:, None]
            if A.ndim != 2 or A.shape[1] != self.width:
                raise InputError(f"inputs must have shape (n, {self.width}) for {self.names}, got {A.shape}")
            return self.check_design(A)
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
        return self.check_design(np.concatenate(cols, axis=1).astype(np.float64))

    def check_design(self, A: np.ndarray) -> np.ndarray:
        """``A`` (n, D), returned when every column holds valid values of its variable, else a
        :class:`DataError` naming the input and the design column: finite values everywhere,
        whole numbers for an integer input, level codes ``0 .. m-1`` for a categorical one
        (what a mapping is encoded to, so that an array and a mapping are checked alike)."""
        names = self.column_names()
        for v, sl in zip(self.variables, self.slices().values()):
            for c in range(sl.start, sl.stop):
                col = A[:, c]
                where = f"input {v.name!r}" + (f" column {names[c]!r}" if v.width > 1 else "") + f" (design column {c})"
                bad = ~np.isfinite(col)
                if bad.any():
                    raise InputError(f"{where} has non-finite values {_few(col[bad])} "
                                     f"at row(s) {_few(np.flatnonzero(bad))}")
                if v.type == "integer":
                    bad = col != np.round(col)
                    if bad.any():
                        raise InputError(f"{where} is an integer variable, got {_few(col[bad])} "
                                         f"at row(s) {_few(np.flatnonzero(bad))}")
                elif v.type == "categorical":
                    m = len(v.levels or ())
                    bad = (col != np.round(col)) | (col < 0) | (col >= m)
                    if bad.any():
                        raise InputError(f"{where} is categorical with levels {list(v.levels or ())}: an array "
                                         f"holds their codes 0..{m - 1}, got {_few(col[bad])} at row(s) "
                                         f"{_few(np.flatnonzero(bad))}")
        return A

    @staticmethod
    def _encode_one(v: Variable, value: Any) -> np.ndarray:
        if v.type == "se3":
            a = np.asarray(value, dtype=np.float64)
            a = a[None, :] if a.ndim == 1 else a
            if a.ndim != 2 or a.shape[1] != 6:
                raise DataError(f"input {v.name!r}: an SE(3) pose needs 6 values (axis-angle, translation)")
            return a
        values = np.atleast_1d(np.asarray(value))
        if values.ndim != 1:
            raise InputError(f"input {v.name!r}: expected one value or a 1-D sequence of n values, "
                             f"got shape {values.shape}")
        if v.type == "categorical":
            levels = list(v.levels or ())
            # numbers name levels like "0", "2"; only where no level is a number are they indices
            by_index = not any(_is_number(level) for level in levels)
            codes = []
            for x in values.tolist():
                code = level_index(x, levels)
                if (code is None and by_index and isinstance(x, (int, float)) and not isinstance(x, bool)
                        and float(x).is_integer() and 0 <= x < len(levels)):
                    code = int(x)
                if code is None:
                    what = "one of the levels" if isinstance(x, str) or not by_index else "a level or level index of"
                    raise DataError(f"input {v.name!r}: {x!r} is not {what} {levels}")
                codes.append(code)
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


def _numeric(demo: Demonstration, key: str, what: str) -> np.ndarray:
    """``(T,)`` values of ``key`` in ``demo`` (:meth:`Demonstration.column`) for a numeric
    column; a text attr is a :class:`DataError` saying so (it used to be given codes from the
    dataset at hand, which differ between a training and a test set)."""
    value = demo.attrs.get(key) if key not in demo.channels and key not in ("t", "phase") else None
    if isinstance(value, str):
        raise DataError(f"demonstration {demo.name!r}: {what} {key!r} is a number, but its attr is the "
                        f"text {value!r}; declare the input categorical with its levels")
    return np.asarray(demo.column(key), dtype=np.float64)


def _whole(demo: Demonstration, key: str, values: np.ndarray) -> None:
    """Raise :class:`DataError` unless every value of the integer input ``key`` is integral."""
    bad = np.flatnonzero(values != np.round(values))
    if not bad.size:
        return
    i = int(bad[0])
    where = (f"attr value {demo.attrs[key]!r}" if key in demo.attrs
             else f"value {float(values[i])!r} at sample {i}")
    raise DataError(f"demonstration {demo.name!r}: integer input {key!r} has the non-integer {where}")


def _categorical(demo: Demonstration, v: Variable) -> np.ndarray:
    """``(T,)`` level codes of the categorical input ``v`` in ``demo``: its attr mapped through
    the levels, or a channel that already holds codes ``0 .. m-1``."""
    levels = list(v.levels or ())
    if v.name in demo.attrs and v.name not in demo.channels:
        return np.asarray(demo.column(v.name, levels), dtype=np.float64)
    values = np.asarray(demo.column(v.name), dtype=np.float64)
    bad = np.flatnonzero((values != np.round(values)) | (values < 0) | (values >= len(levels)))
    if bad.size:
        i = int(bad[0])
        raise DataError(f"demonstration {demo.name!r}: categorical input {v.name!r} is read from a channel "
                        f"of level codes 0..{len(levels) - 1} ({levels}), got {float(values[i])!r} at sample {i}")
    return values


def _few(values: np.ndarray, k: int = 5) -> str:
    """Up to ``k`` of ``values`` as plain numbers, for messages."""
    items = [int(x) if float(x).is_integer() else float(x) for x in np.asarray(values).tolist()[:k]]
    return str(items)[:-1] + (", ...]" if len(values) > k else "]")


def _is_number(level: str) -> bool:
    """Whether a categorical level is written as a finite number (``"0"``, ``"2.5"``)."""
    try:
        return math.isfinite(float(level))
    except ValueError:
        return False


def as_design(policy: Any, X: Any) -> np.ndarray:
    """``X`` as a design matrix for ``policy``: arrays pass through, mappings are encoded
    with the policy's ``input_schema`` (set by the pipeline and restored by ``load_policy``)."""
    schema = getattr(policy, "input_schema", None)
    if X is None:
        raise InputError("no inputs given (None): pass an (n, d) array" +
                         (f" or a mapping input name -> values ({', '.join(schema.names)})" if schema else ""))
    if isinstance(X, Mapping):
        if schema is None:
            raise InputError("this policy has no input schema: pass a plain (n, d) array")
        return schema.encode(X)
    if schema is not None:  # checked like a mapping: codes of categorical inputs, integers
        return schema.encode(X)
    try:
        A = np.asarray(X, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"inputs must be numbers in an (n, d) array, got {type(X).__name__}") from None
    if A.ndim in (1, 2) and not np.all(np.isfinite(A)):
        rows, cols = np.nonzero(~np.isfinite(A if A.ndim == 2 else A[:, None]))
        raise InputError(f"inputs have non-finite values in column(s) {sorted(set(cols.tolist()))} "
                         f"at row(s) {_few(np.unique(rows))}")
    return A
