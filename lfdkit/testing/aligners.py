"""Aligner contract checks (:class:`lfdkit.contracts.Aligner`), reusable by any plugin package::

    from lfdkit.testing import check_aligner

    def test_my_aligner():
        check_aligner({"type": "my_aligner"})

:func:`check_aligner` (each failure an ``AssertionError`` saying which) aligns example
demonstrations of different durations and time warps (or ``demos``) and checks:

1. ``align(demos=..., channels=...)`` returns a list of valid ``Demonstration`` objects, as many
   as were given, in the same order, with the same names;
2. the given demonstrations and list are not modified;
3. every phase is non-decreasing in [0, 1], from 0 to 1; a ``source_time`` channel (the original
   time of each sample) is non-decreasing inside the original time range;
4. every channel and attr of each given demonstration is kept (attrs may be added);
5. with ``fit``, ``fit(...).demos`` is what ``align`` returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lfdkit.testing._common import as_spec, example_demonstrations, spec_label


def _snapshot(demos: Sequence[Any]) -> list[tuple[Any, ...]]:
    return [(d.name, d.t.copy(), {k: v.copy() for k, v in d.channels.items()}, dict(d.attrs)) for d in demos]


def check_aligned(given: Sequence[Any], aligned: Any, where: str) -> None:
    """Checks 1, 3 and 4 of ``aligned`` (the aligner's output) against ``given`` (its input)."""
    from lfdkit.data.demonstration import Demonstration

    assert isinstance(aligned, (list, tuple)) or hasattr(aligned, "__iter__"), \
        f"{where}: align() returned a {type(aligned).__name__}, not a list of demonstrations"
    aligned = list(aligned)
    assert len(aligned) == len(given), \
        f"{where}: align() returned {len(aligned)} demonstrations for {len(given)} (it must keep every one)"
    names_in, names_out = [d.name for d in given], [getattr(d, "name", None) for d in aligned]
    assert names_out == names_in, f"{where}: align() changed the order or names: {names_in} -> {names_out}"
    for before, d in zip(given, aligned):
        assert isinstance(d, Demonstration), f"{where}: align() returned a {type(d).__name__} for {before.name!r}"
        d.validate()
        s = np.asarray(d.phase)
        assert np.all(np.diff(s) >= 0) and abs(s[0]) < 1e-12 and abs(s[-1] - 1.0) < 1e-12, \
            f"{where}: the phase of {d.name!r} is not non-decreasing from 0 to 1"
        missing = sorted(set(before.channels) - set(d.channels))
        assert not missing, f"{where}: align() dropped the channel(s) {missing} of {d.name!r}"
        changed = sorted(k for k, v in before.attrs.items() if d.attrs.get(k, object()) != v)
        assert not changed, f"{where}: align() dropped or changed the attr(s) {changed} of {d.name!r}"
        if "source_time" in d.channels and "source_time" not in before.channels:
            st = d.channels["source_time"]
            assert np.all(np.diff(st) >= -1e-12), f"{where}: source_time of {d.name!r} goes back in time"
            tol = 1e-9 * max(1.0, before.duration)
            assert st.min() >= before.t[0] - tol and st.max() <= before.t[-1] + tol, \
                f"{where}: source_time of {d.name!r} leaves the original time range"


def check_aligner(spec: Any, demos: Sequence[Any] | None = None,
                  channels: Sequence[str] | None = ("x", "y")) -> list[Any]:
    """Run the aligner contract on the aligner ``spec`` builds (a spec object, class or mapping).

    ``demos`` (default: :func:`~lfdkit.testing._common.example_demonstrations`, channels ``x``,
    ``y``, ``z``) and ``channels`` (the task's outputs) are passed by keyword, as the pipeline
    does. Returns the aligned demonstrations."""
    from lfdkit.contracts import Aligner

    spec = as_spec("aligner", spec)
    where = spec_label(spec)
    aligner = spec.build()
    assert isinstance(aligner, Aligner), f"{where}: build() returned a {type(aligner).__name__} without align()"
    given = list(demos) if demos is not None else example_demonstrations()
    before = _snapshot(given)
    arg = list(given)
    aligned = aligner.align(demos=arg, channels=None if channels is None else list(channels))
    assert [d.name for d in arg] == [d.name for d in given], f"{where}: align() modified the list it was given"
    for (name, t, chans, attrs), d in zip(before, given):
        same = np.array_equal(t, d.t) and chans.keys() == d.channels.keys() and all(
            np.array_equal(v, d.channels[k]) for k, v in chans.items()) and attrs == d.attrs
        assert same, f"{where}: align() modified the given demonstration {name!r}"
    check_aligned(given, aligned, where)
    from lfdkit.contracts import FittingAligner

    if isinstance(aligner, FittingAligner):  # declared by having fit (lfdkit.contracts)
        fitted = aligner.fit(demos=list(given), channels=None if channels is None else list(channels))
        again = list(fitted.demos)
        check_aligned(given, again, f"{where} (fit)")
        for a, b in zip(aligned, again):
            assert np.array_equal(a.t, b.t) and all(np.array_equal(v, b.channels[k]) for k, v in a.channels.items()), \
                f"{where}: fit(...).demos differs from align(...) for {a.name!r}"
    return list(aligned)
