"""Containers of recorded demonstrations: :class:`Demonstration` and :class:`Dataset`.

A *demonstration* is one recording of a task: sample times ``t`` (shape ``(T,)``, seconds,
strictly increasing), named *channels* (each ``(T,)`` float64, e.g. ``"x"``, ``"y"``,
``"dx"``, ``"dy"``) and per-demonstration constants *attrs* (e.g. ``shape="GShape"``,
``size=3``, ``radius=0.8``). A :class:`Dataset` is an ordered, immutable sequence of
demonstrations with unique names; :meth:`Dataset.design` stacks their samples into the
``(X, Y)`` arrays a policy is fitted on.

Names a design may ask for (``Dataset.design(inputs, outputs)``):

* a channel name: that channel, sample by sample;
* ``"t"``: the sample time in seconds;
* ``"phase"``: ``s = (t - t0) / (t_end - t0)`` in ``[0, 1]`` (:func:`phase`);
* an attr name: the constant repeated on every sample of the demonstration. With a levels
  list (``levels={"letter": [...]}``) the attr is categorical and every value, string or
  number, is mapped to its index in the levels (:func:`level_index`: a number matches the level
  written as it, ``2`` and ``2.0`` match ``"2"``); a string attr without levels uses the sorted
  distinct values in the dataset; a number without levels is used as it is.

Numerics only: this module imports numpy and nothing from the plumbing. Every problem with
the data raises :class:`lfdkit.errors.DataError` naming the demonstration, the channel and
the sample index.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Union, overload

import numpy as np

from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema, level_index  # the one input encoder; level_index re-exported here

#: Value of a per-demonstration constant.
AttrValue = Union[float, int, str]

#: Names with a fixed meaning in a design; a channel or attr may not use them.
RESERVED_NAMES: frozenset[str] = frozenset({"t", "phase"})

#: Relative tolerance on the time steps under which sampling counts as uniform in :func:`phase`.
UNIFORM_RTOL = 1e-9

#: Largest magnitude a channel value may have: the policies standardise outputs with their
#: variance (squares of the values), which overflows float64 beyond about 1e154.
MAX_ABS_VALUE = 1e150


def phase(t: np.ndarray) -> np.ndarray:
    """Phase ``s = (t - t0) / (t_end - t0)`` of sample times ``t`` (``(T,)`` s), in ``[0, 1]``.

    The first sample has phase 0 and the last phase 1; needs ``T >= 2`` and ``t_end > t0``.
    Uniformly sampled times (every step within ``UNIFORM_RTOL`` of the mean step, relative)
    give exactly ``np.linspace(0, 1, T)``, so demonstrations with the same number of uniform
    samples share bit-identical phases and their inputs replicate exactly (thesis 6.5).
    """
    t = np.asarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise DataError(f"phase needs a 1-D time array of at least 2 samples, got shape {t.shape}")
    span = t[-1] - t[0]
    if not span > 0:
        raise DataError(f"phase needs t_end > t0, got t0={float(t[0])}, t_end={float(t[-1])}")
    steps = np.diff(t)
    mean_step = span / (t.size - 1)
    if np.all(np.abs(steps - mean_step) <= UNIFORM_RTOL * mean_step):
        return np.linspace(0.0, 1.0, t.size)
    s = (t - t[0]) / span
    s[0], s[-1] = 0.0, 1.0  # exact end points despite rounding
    return s


def _first_nonfinite(a: np.ndarray) -> int | None:
    bad = np.flatnonzero(~np.isfinite(a))
    return int(bad[0]) if bad.size else None


def _first_too_large(a: np.ndarray) -> int | None:
    bad = np.flatnonzero(np.abs(a) > MAX_ABS_VALUE)
    return int(bad[0]) if bad.size else None


def _as_attr(demo: str, key: str, value: object) -> AttrValue:
    """Normalise an attr value (numpy scalars -> Python scalars) and check it."""
    if isinstance(value, (bool, np.bool_)):
        raise DataError(f"demonstration {demo!r}: attr {key!r}: booleans are not supported "
                        f"(use 0/1 or a string)")
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise DataError(f"demonstration {demo!r}: attr {key!r}: non-finite value {value!r}")
        return float(value)
    raise DataError(f"demonstration {demo!r}: attr {key!r}: value {value!r} of type "
                    f"{type(value).__name__} is not a number or a string")


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One recorded demonstration.

    Attributes:
        name: unique name within its dataset (e.g. ``"GShape/3"``).
        t: ``(T,)`` float64 sample times in seconds, strictly increasing, ``T >= 2``.
        channels: name -> ``(T,)`` float64 values (finite, magnitude at most
            :data:`MAX_ABS_VALUE`), e.g. ``"x"`` in mm.
        attrs: name -> per-demonstration constant (``float``, ``int`` or ``str``).
        units: name (channel, attr or ``"t"``) -> unit string, e.g. ``{"x": "mm", "t": "s"}``.

    The arrays are converted to float64 and validated on construction (``DataError`` naming the
    demonstration, channel and sample index on the first problem). Treat instances as immutable:
    the methods return new demonstrations.
    """

    name: str
    t: np.ndarray
    channels: dict[str, np.ndarray]
    attrs: dict[str, AttrValue] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise DataError(f"a demonstration needs a non-empty string name, got {self.name!r}")
        name = self.name
        try:
            t = np.array(self.t, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise DataError(f"demonstration {name!r}: time 't' is not numeric: {exc}") from None
        channels: dict[str, np.ndarray] = {}
        for key, values in dict(self.channels).items():
            if not isinstance(key, str) or not key:
                raise DataError(f"demonstration {name!r}: channel names must be non-empty "
                                f"strings, got {key!r}")
            try:
                channels[key] = np.array(values, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise DataError(f"demonstration {name!r}: channel {key!r} is not numeric: "
                                f"{exc}") from None
        attrs = {str(k): _as_attr(name, str(k), v) for k, v in dict(self.attrs).items()}
        units = {str(k): str(v) for k, v in dict(self.units).items()}
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "attrs", attrs)
        object.__setattr__(self, "units", units)
        self.validate()
        t.flags.writeable = False
        for values in channels.values():
            values.flags.writeable = False

    # ------------------------------------------------------------------ checks
    def validate(self) -> None:
        """Raise :class:`DataError` on the first problem: shapes, NaN/inf, time order, names."""
        name, t = self.name, self.t
        if t.ndim != 1:
            raise DataError(f"demonstration {name!r}: time 't' must be 1-D, got shape {t.shape}")
        if t.size < 2:
            raise DataError(f"demonstration {name!r}: needs at least 2 samples, got {t.size}")
        i = _first_nonfinite(t)
        if i is not None:
            raise DataError(f"demonstration {name!r}: time 't': non-finite value {float(t[i])} "
                            f"at sample {i}")
        steps = np.diff(t)
        bad = np.flatnonzero(~(steps > 0))
        if bad.size:
            i = int(bad[0]) + 1
            raise DataError(f"demonstration {name!r}: time 't' is not strictly increasing at "
                            f"sample {i} (t[{i - 1}]={float(t[i - 1])}, t[{i}]={float(t[i])})")
        if not self.channels:
            raise DataError(f"demonstration {name!r}: has no channels")
        for key, values in self.channels.items():
            if key in RESERVED_NAMES:
                raise DataError(f"demonstration {name!r}: channel name {key!r} is reserved "
                                f"({', '.join(sorted(RESERVED_NAMES))})")
            if values.ndim != 1 or values.shape[0] != t.shape[0]:
                raise DataError(f"demonstration {name!r}: channel {key!r} has shape "
                                f"{values.shape}, expected ({t.shape[0]},) like 't'")
            i = _first_nonfinite(values)
            if i is not None:
                raise DataError(f"demonstration {name!r}: channel {key!r}: non-finite value "
                                f"{float(values[i])} at sample {i}")
            i = _first_too_large(values)
            if i is not None:
                raise DataError(f"demonstration {name!r}: channel {key!r}: value {float(values[i])} "
                                f"at sample {i} is too large (magnitude above {MAX_ABS_VALUE:g}, "
                                f"where the standardisation of a policy overflows); rescale the "
                                f"channel, e.g. use another unit")
        for key in self.attrs:
            if key in RESERVED_NAMES or key in self.channels:
                raise DataError(f"demonstration {name!r}: attr {key!r} clashes with a "
                                f"{'reserved name' if key in RESERVED_NAMES else 'channel'}")

    # ------------------------------------------------------------------ access
    def __len__(self) -> int:
        """Number of samples ``T``."""
        return int(self.t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of samples ``T``."""
        return len(self)

    @property
    def duration(self) -> float:
        """``t_end - t0`` in seconds."""
        return float(self.t[-1] - self.t[0])

    @property
    def phase(self) -> np.ndarray:
        """``(T,)`` phase ``(t - t0) / (t_end - t0)`` in ``[0, 1]``."""
        return phase(self.t)

    def __getitem__(self, key: str) -> np.ndarray:
        """A channel, ``"t"`` or ``"phase"`` as a ``(T,)`` array."""
        return self.column(key)

    def column(self, key: str, levels: Sequence[str] | None = None) -> np.ndarray:
        """``(T,)`` float64 values of ``key``: a channel, ``"t"``, ``"phase"`` or an attr.

        An attr is repeated on every sample. With ``levels`` (a categorical attr) its value,
        string or number, is replaced by its index in ``levels`` (:func:`level_index`; a value
        matching no level is a :class:`DataError`); without, a number is used as it is and a
        string is an error.
        """
        if key == "t":
            return self.t
        if key == "phase":
            return self.phase
        if key in self.channels:
            return self.channels[key]
        if key in self.attrs:
            value = self.attrs[key]
            if levels is not None:
                levels = list(levels)
                code = level_index(value, levels)
                if code is None:
                    hint = ("" if isinstance(value, str)
                            else " (a number matches the level written as it, e.g. 2 -> '2')")
                    raise DataError(f"demonstration {self.name!r}: categorical input {key!r}: attr value "
                                    f"{value!r} is not one of the levels {levels}{hint}")
                value = code
            elif isinstance(value, str):
                raise DataError(f"demonstration {self.name!r}: attr {key!r} is categorical "
                                f"({value!r}); give its levels")
            return np.full(len(self), float(value))
        raise DataError(f"demonstration {self.name!r} has no channel or attr {key!r} "
                        f"(channels: {sorted(self.channels)}, attrs: {sorted(self.attrs)})")

    # ------------------------------------------------------------------ transforms
    def replace(self, **changes: object) -> Demonstration:
        """A copy with some fields replaced (``name``, ``t``, ``channels``, ``attrs``, ``units``)."""
        fields = {"name": self.name, "t": self.t, "channels": self.channels,
                  "attrs": self.attrs, "units": self.units}
        unknown = set(changes) - set(fields)
        if unknown:
            raise TypeError(f"unknown Demonstration fields: {sorted(unknown)}")
        fields.update(changes)
        return Demonstration(**fields)  # type: ignore[arg-type]

    def take(self, index: np.ndarray | slice | Sequence[int]) -> Demonstration:
        """The samples at ``index`` (an index array, mask or slice), in that order."""
        t = self.t[index]
        return self.replace(t=t, channels={k: v[index] for k, v in self.channels.items()})

    def subsample(self, every_k: int, keep_last: bool = False) -> Demonstration:
        """Every ``every_k``-th sample from the first (``[::k]``); ``keep_last`` appends the last."""
        if not isinstance(every_k, (int, np.integer)) or every_k < 1:
            raise DataError(f"subsample: every_k must be an integer >= 1, got {every_k!r}")
        index = np.arange(0, len(self), int(every_k))
        if keep_last and index[-1] != len(self) - 1:
            index = np.append(index, len(self) - 1)
        if index.size < 2:
            raise DataError(f"demonstration {self.name!r}: subsample({every_k}) leaves "
                            f"{index.size} sample of {len(self)}")
        return self.take(index)

    def resample(self, n: int) -> Demonstration:
        """``n >= 2`` samples at evenly spaced times from ``t0`` to ``t_end``, linear interpolation."""
        if not isinstance(n, (int, np.integer)) or n < 2:
            raise DataError(f"resample: n must be an integer >= 2, got {n!r}")
        t_new = np.linspace(self.t[0], self.t[-1], int(n))
        return self.interpolate(t_new)

    def interpolate(self, t_new: np.ndarray) -> Demonstration:
        """Channels linearly interpolated at times ``t_new`` (``(n,)`` s, inside ``[t0, t_end]``)."""
        t_new = np.asarray(t_new, dtype=np.float64)
        if t_new.ndim != 1 or t_new.size and (t_new.min() < self.t[0] or t_new.max() > self.t[-1]):
            raise DataError(f"demonstration {self.name!r}: interpolation times must be 1-D and "
                            f"inside [{self.t[0]}, {self.t[-1]}] s")
        channels = {k: np.interp(t_new, self.t, v) for k, v in self.channels.items()}
        return self.replace(t=t_new, channels=channels)

    def __repr__(self) -> str:
        return (f"Demonstration(name={self.name!r}, T={len(self)}, "
                f"channels={list(self.channels)}, attrs={self.attrs})")


class Dataset(Sequence[Demonstration]):
    """An ordered, immutable sequence of demonstrations with unique names.

    Indexing with an int gives a :class:`Demonstration`, with a slice a :class:`Dataset`.
    Transformations (``subsample``, ``resample``, ``split`` ...) return new datasets.
    """

    def __init__(self, demos: Iterable[Demonstration] = ()):
        self._demos: tuple[Demonstration, ...] = tuple(demos)
        seen: set[str] = set()
        for d in self._demos:
            if not isinstance(d, Demonstration):
                raise DataError(f"a Dataset holds Demonstration objects, got {type(d).__name__}")
            if d.name in seen:
                raise DataError(f"two demonstrations are named {d.name!r}; names must be unique")
            seen.add(d.name)

    # ------------------------------------------------------------------ sequence
    @overload
    def __getitem__(self, i: int) -> Demonstration: ...
    @overload
    def __getitem__(self, i: slice) -> Dataset: ...

    def __getitem__(self, i: int | slice) -> Demonstration | Dataset:
        if isinstance(i, slice):
            return Dataset(self._demos[i])
        return self._demos[i]

    def __len__(self) -> int:
        return len(self._demos)

    def __iter__(self) -> Iterator[Demonstration]:
        return iter(self._demos)

    def __repr__(self) -> str:
        return f"Dataset({len(self)} demonstrations: {self.names[:5]}{' ...' if len(self) > 5 else ''})"

    @property
    def names(self) -> list[str]:
        """Names of the demonstrations, in order."""
        return [d.name for d in self._demos]

    @property
    def n_samples(self) -> int:
        """Total number of samples over all demonstrations (the ``N`` of :meth:`design`)."""
        return sum(len(d) for d in self._demos)

    def by_name(self, name: str) -> Demonstration:
        """The demonstration called ``name``."""
        for d in self._demos:
            if d.name == name:
                return d
        raise DataError(f"no demonstration named {name!r} (have {self.names})")

    def channel_names(self) -> list[str]:
        """Channels present in every demonstration, in the order of the first one."""
        if not self._demos:
            return []
        common = set.intersection(*(set(d.channels) for d in self._demos))
        return [k for k in self._demos[0].channels if k in common]

    def attr_levels(self, key: str) -> list[AttrValue]:
        """Sorted distinct values of attr ``key`` over the dataset (every demo must have it)."""
        values = set()
        for d in self._demos:
            if key not in d.attrs:
                raise DataError(f"demonstration {d.name!r} has no attr {key!r}")
            values.add(d.attrs[key])
        try:
            return sorted(values)  # type: ignore[type-var]
        except TypeError:
            raise DataError(f"attr {key!r} mixes strings and numbers: {values}") from None

    # ------------------------------------------------------------------ design
    def design(self, inputs: Sequence[str], outputs: Sequence[str],
               levels: Mapping[str, Sequence[str]] | None = None,
               integers: Collection[str] = ()) -> tuple[np.ndarray, np.ndarray]:
        """Stack the samples of all demonstrations into ``X (N, d)`` and ``Y (N, m)``.

        Args:
            inputs: ``d`` names, each a channel, ``"t"``, ``"phase"`` or an attr.
            outputs: ``m`` names, same rules (usually channels).
            levels: for categorical attrs, name -> ordered levels; every value (a string, or a
                number matching the level written as it, see :func:`level_index`) maps to its
                index. Default for a string attr not listed: :meth:`attr_levels` of this dataset
                (pass the levels explicitly when train and test sets must agree).
            integers: names of ``inputs`` that must hold integers (integer variables): a
                non-integral value is a :class:`DataError` naming the demonstration.

        Returns:
            ``X`` of shape ``(N, d)`` and ``Y`` of shape ``(N, m)``, float64, rows ordered
            demonstration by demonstration (``N = self.n_samples``); see :meth:`groups`.
        """
        if not self._demos:
            raise DataError("design: the dataset is empty")
        levels = dict(levels or {})
        for key in inputs:  # a text attr without levels: the sorted distinct values of this dataset
            first = next((d.attrs[key] for d in self._demos if key in d.attrs and key not in d.channels), None)
            if key not in levels and isinstance(first, str):
                levels[key] = [str(v) for v in self.attr_levels(key)]
        return InputSchema.of_columns(list(inputs), levels, integers).design(self, list(outputs))

    def groups(self) -> np.ndarray:
        """``(N,)`` int: for each row of :meth:`design`, the index of its demonstration."""
        return np.concatenate([np.full(len(d), i) for i, d in enumerate(self._demos)]) \
            if self._demos else np.zeros(0, dtype=int)

    # ------------------------------------------------------------------ transforms
    def map(self, fn: Callable[[Demonstration], Demonstration]) -> Dataset:
        """Apply ``fn`` to every demonstration."""
        return Dataset(fn(d) for d in self._demos)

    def subsample(self, every_k: int, keep_last: bool = False) -> Dataset:
        """:meth:`Demonstration.subsample` on every demonstration."""
        return self.map(lambda d: d.subsample(every_k, keep_last))

    def resample(self, n: int) -> Dataset:
        """:meth:`Demonstration.resample` (``n`` evenly spaced samples) on every demonstration."""
        return self.map(lambda d: d.resample(n))

    def filter(self, predicate: Callable[[Demonstration], bool]) -> Dataset:
        """The demonstrations for which ``predicate`` is true."""
        return Dataset(d for d in self._demos if predicate(d))

    def where(self, **attrs: AttrValue | Sequence[AttrValue]) -> Dataset:
        """Demonstrations whose attrs equal the given values (a list means "any of")."""
        def keep(d: Demonstration) -> bool:
            for k, v in attrs.items():
                allowed = list(v) if isinstance(v, (list, tuple, set)) else [v]
                if k not in d.attrs or d.attrs[k] not in allowed:
                    return False
            return True
        return self.filter(keep)

    # ------------------------------------------------------------------ splits
    def split(self, test_names: Iterable[str]) -> tuple[Dataset, Dataset]:
        """``(train, test)``: ``test`` holds the named demonstrations, ``train`` the others."""
        test_names = list(test_names)
        missing = [n for n in test_names if n not in self.names]
        if missing:
            raise DataError(f"split: no demonstrations named {missing} (have {self.names})")
        chosen = set(test_names)
        return (Dataset(d for d in self._demos if d.name not in chosen),
                Dataset(d for d in self._demos if d.name in chosen))

    def leave_one_out(self) -> Iterator[tuple[Demonstration, Dataset]]:
        """For each demonstration in order: ``(held_out, the others as a Dataset)``."""
        for i, d in enumerate(self._demos):
            yield d, Dataset(self._demos[:i] + self._demos[i + 1:])

    def random_split(self, test_fraction: float, rng: np.random.Generator,
                     stratify: str | None = None) -> tuple[Dataset, Dataset]:
        """``(train, test)`` with ``round(test_fraction * n)`` random demonstrations in test.

        With ``stratify="attr"`` the fraction is applied within each value of that attr.
        Order within each part follows the dataset order.
        """
        if not 0.0 < test_fraction < 1.0:
            raise DataError(f"random_split: test_fraction must be in (0, 1), got {test_fraction}")
        if stratify is None:
            buckets = [list(range(len(self)))]
        else:
            by: dict[AttrValue, list[int]] = {}
            for i, d in enumerate(self._demos):
                if stratify not in d.attrs:
                    raise DataError(f"demonstration {d.name!r} has no attr {stratify!r}")
                by.setdefault(d.attrs[stratify], []).append(i)
            buckets = list(by.values())
        test: set[int] = set()
        for b in buckets:
            k = int(round(test_fraction * len(b)))
            test.update(int(i) for i in rng.choice(b, size=k, replace=False))
        return self.split([self._demos[i].name for i in sorted(test)])


__all__ = ["AttrValue", "Dataset", "Demonstration", "MAX_ABS_VALUE", "RESERVED_NAMES", "UNIFORM_RTOL",
           "level_index", "phase"]
