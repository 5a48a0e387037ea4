"""From what the capture page sends to an lfdkit demonstration (no I/O, no HTTP).

The page sends one JSON object per demonstration::

    {"variables": {"letter": "C", "size": 3},
     "pointer_type": "pen",
     "strokes": [[[x, y, t, pressure, tilt_x, tilt_y], ...], ...]}

* ``x``, ``y``: CSS pixels from the canvas' top-left corner (``y`` down);
* ``t``: the event's ``timeStamp`` in ms (``DOMHighResTimeStamp``), coalesced events included;
* ``pressure`` in [0, 1] (0.5 while a mouse button is down, as Pointer Events define it);
* ``tilt_x``, ``tilt_y`` in degrees, [-90, 90] (0 where the device has no tilt).

:func:`to_demonstration` turns it into a demonstration with channels ``x``, ``y`` (mm, ``y`` up,
origin at the last sample: the letter ends at the origin, as LASA's letters do), ``pressure``,
``tilt_x``, ``tilt_y`` (deg) and ``stroke`` (0, 1, ... per pen-down), times in s from the
first sample, and the task variables as attributes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lfdkit.plugin import DataError, Demonstration

#: CSS reference pixel: 1/96 inch, so 96 / 25.4 px per mm (the default scale; a device whose
#: screen is not at the CSS reference density needs ``--px-per-mm``).
CSS_PX_PER_MM = 96.0 / 25.4
#: Most strokes and samples in one demonstration (a letter has a few strokes; a pen gives
#: about 240 samples/s).
MAX_STROKES = 64
MAX_SAMPLES = 200_000
#: Fields of one sample, in order.
SAMPLE_FIELDS = ("x", "y", "t", "pressure", "tilt_x", "tilt_y")
POINTER_TYPES = ("pen", "mouse", "touch")
#: Attribute that marks a demonstration as captured by this plugin.
SOURCE = "lfdkit-tablet"


@dataclass(frozen=True)
class Variable:
    """A task variable the page asks for: its name and the values it may take."""

    name: str
    choices: tuple[str | int, ...]

    @property
    def is_integer(self) -> bool:
        return all(isinstance(c, int) for c in self.choices)


def parse_variable(text: str) -> Variable:
    """``"size=2,3,4"`` -> ``Variable("size", (2, 3, 4))`` (integers when every value is one).

    Names and values are letters, digits, ``_`` and ``.`` (they become parts of file names)."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not _plain(name) or not values.strip():
        raise DataError(f"--var {text!r}: expected NAME=VALUE[,VALUE...] with a name of letters, digits or _")
    items = [v.strip() for v in values.split(",")]
    if any(not _plain(v) for v in items):
        raise DataError(f"--var {text!r}: values may hold only letters, digits, '_' and '.'")
    if len(set(items)) != len(items):
        raise DataError(f"--var {text!r}: a value is listed twice")
    if all(_is_int(v) for v in items):
        return Variable(name, tuple(int(v) for v in items))
    return Variable(name, tuple(items))


def _plain(text: str) -> bool:
    return bool(text) and len(text) <= 64 and all(c.isascii() and (c.isalnum() or c in "_.") for c in text)


def _is_int(text: str) -> bool:
    return text.lstrip("-").isdigit() and len(text) <= 18


def check_variables(given: Any, variables: tuple[Variable, ...]) -> dict[str, str | int]:
    """The page's ``variables`` object checked against the declared ones (all present, each
    one of its choices, nothing else)."""
    if not isinstance(given, Mapping):
        raise DataError("'variables' must be an object")
    names = {v.name for v in variables}
    extra = sorted(str(k) for k in given if k not in names)
    if extra:
        raise DataError(f"unknown variable(s) {', '.join(extra)}; this page asks for {', '.join(sorted(names))}")
    out: dict[str, str | int] = {}
    for var in variables:
        if var.name not in given:
            raise DataError(f"variable {var.name!r} is missing")
        value = given[var.name]
        if var.is_integer and isinstance(value, str) and _is_int(value):
            value = int(value)
        if isinstance(value, bool) or value not in var.choices:
            raise DataError(f"variable {var.name!r}: {value!r} is not one of {list(var.choices)}")
        out[var.name] = value
    return out


def _strokes(payload: Mapping[str, Any]) -> list[np.ndarray]:
    strokes = payload.get("strokes")
    if not isinstance(strokes, list) or not strokes:
        raise DataError("'strokes' must be a non-empty list of strokes")
    if len(strokes) > MAX_STROKES:
        raise DataError(f"{len(strokes)} strokes; at most {MAX_STROKES}")
    total = 0
    arrays = []
    for i, stroke in enumerate(strokes):
        if not isinstance(stroke, list) or not stroke:
            raise DataError(f"stroke {i}: must be a non-empty list of samples")
        total += len(stroke)
        if total > MAX_SAMPLES:
            raise DataError(f"more than {MAX_SAMPLES} samples")
        for j, sample in enumerate(stroke):
            if (not isinstance(sample, list) or len(sample) != len(SAMPLE_FIELDS)
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                               for v in sample)):
                raise DataError(f"stroke {i} sample {j}: expected {len(SAMPLE_FIELDS)} finite numbers "
                                f"({', '.join(SAMPLE_FIELDS)})")
        a = np.asarray(stroke, dtype=np.float64)
        if np.any((a[:, 3] < 0) | (a[:, 3] > 1)):
            raise DataError(f"stroke {i}: pressure outside [0, 1]")
        if np.any(np.abs(a[:, 4:6]) > 90):
            raise DataError(f"stroke {i}: tilt outside [-90, 90] degrees")
        arrays.append(a)
    return arrays


def to_demonstration(payload: Any, variables: tuple[Variable, ...], name: str,
                     px_per_mm: float = CSS_PX_PER_MM) -> tuple[Demonstration, int]:
    """The demonstration ``name`` from one page payload, and how many samples were dropped.

    Samples are put in time order across strokes; a sample whose time is not after the one
    before (two events with one timestamp) is dropped and counted. Raises ``DataError`` (one
    line) for anything malformed or with fewer than 2 samples left.
    """
    if not isinstance(payload, Mapping):
        raise DataError("the request body must be a JSON object")
    values = check_variables(payload.get("variables"), variables)
    pointer = payload.get("pointer_type", "mouse")
    if pointer not in POINTER_TYPES:
        raise DataError(f"pointer_type {pointer!r} is not one of {', '.join(POINTER_TYPES)}")
    if not (isinstance(px_per_mm, (int, float)) and px_per_mm > 0):
        raise DataError(f"px_per_mm must be > 0, got {px_per_mm!r}")
    arrays = _strokes(payload)
    stroke_index = np.concatenate([np.full(len(a), i, dtype=np.float64) for i, a in enumerate(arrays)])
    samples = np.concatenate(arrays)
    order = np.argsort(samples[:, 2], kind="stable")
    samples, stroke_index = samples[order], stroke_index[order]
    keep = np.ones(len(samples), dtype=bool)
    last = -np.inf
    for k, t in enumerate(samples[:, 2]):  # strictly increasing times
        if t <= last:
            keep[k] = False
        else:
            last = t
    dropped = int((~keep).sum())
    samples, stroke_index = samples[keep], stroke_index[keep]
    if len(samples) < 2:
        raise DataError(f"{len(samples)} usable sample(s); a demonstration needs at least 2")
    t = (samples[:, 2] - samples[0, 2]) / 1000.0
    x = (samples[:, 0] - samples[-1, 0]) / px_per_mm
    y = -(samples[:, 1] - samples[-1, 1]) / px_per_mm
    attrs: dict[str, str | int | float] = dict(values)
    attrs.update(source=SOURCE, pointer_type=str(pointer), strokes=len(arrays), px_per_mm=float(px_per_mm),
                 dropped_samples=dropped)
    demo = Demonstration(
        name=name, t=t,
        channels={"x": x, "y": y, "pressure": samples[:, 3], "tilt_x": samples[:, 4], "tilt_y": samples[:, 5],
                  "stroke": stroke_index},
        attrs=attrs,
        units={"t": "s", "x": "mm", "y": "mm", "tilt_x": "deg", "tilt_y": "deg"},
    )
    return demo, dropped
