"""The letters dataset of thesis 6.6.2 ("learning to write", Table 6.1), built from LASA.

The thesis' own recordings (letters written on a tablet, extracted from screen videos) are not
available, so lfdkit builds a dataset with the same structure from the LASA handwriting data
(:mod:`lfdkit.data.lasa`): 4 letters × 5 sizes × 5 demonstrations = 100 demonstrations.

* **letter** ``kappa`` (categorical, attr ``letter``): a LASA shape that is a letter
  (:data:`LETTER_SHAPES`; default ``C, G, N, S`` standing in for the thesis' A-D);
* **size** ``iota`` (integer, attr ``size``, default ``{2, 3, 4, 5, 6}``): the height of the
  letter is ``iota × 8 mm`` (``unit_height``). LASA letters are all about 30-50 mm high, so
  **the sizes are made by scaling**: each recorded demonstration is scaled uniformly (x and y
  by the same factor, about its end point, which LASA puts at the origin) so that its height
  ``max(y) - min(y)`` is exactly ``iota × 8 mm``; velocities are scaled by the same factor and
  the times are kept. The 5 replicates of one (letter, size) are LASA demonstrations ``demos``
  (default 0-4) of that shape, so replicate ``k`` at one size is replicate ``k`` at another
  size rescaled — the variability between replicates is the teacher's, the size is exact;
* **phase** ``rho``: ``(t - t0) / (t_end - t0)`` (the design's ``"phase"`` input);
* outputs ``x``, ``y`` in mm (and ``dx``, ``dy`` in mm/s).

Names ``<letter>-<size>-<demo>`` (e.g. ``"G-4-2"``); attrs ``letter`` (str), ``size`` (int),
``demo`` (LASA demo index, int) and ``shape`` (the LASA shape name).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.data.lasa import load_demo
from lfdkit.errors import DataError

#: Letter -> LASA shape name, for every LASA shape that is a letter.
LETTER_SHAPES: dict[str, str] = {
    "C": "CShape", "G": "GShape", "J": "JShape", "L": "LShape", "N": "NShape",
    "P": "PShape", "R": "RShape", "S": "Sshape", "W": "WShape", "Z": "Zshape",
}
#: Defaults of the thesis' layout: 4 letters, sizes 2-6, 5 replicates.
DEFAULT_LETTERS: tuple[str, ...] = ("C", "G", "N", "S")
DEFAULT_SIZES: tuple[int, ...] = (2, 3, 4, 5, 6)
DEFAULT_DEMOS: tuple[int, ...] = (0, 1, 2, 3, 4)
#: Height of one size unit, mm (thesis: height = iota × 8 mm).
UNIT_HEIGHT_MM = 8.0


def scale_to_height(demo: Demonstration, height: float, name: str | None = None) -> Demonstration:
    """``demo`` scaled uniformly about the origin so that ``ptp(y) == height`` (mm).

    Channels ``x``, ``y``, ``dx``, ``dy``, ``ddx``, ``ddy`` (whichever exist) are multiplied by
    the same factor; times and attrs are kept.
    """
    span = float(np.ptp(demo["y"]))
    if not span > 0:
        raise DataError(f"demonstration {demo.name!r}: zero height, cannot scale")
    factor = height / span
    channels = {k: (v * factor if k in ("x", "y", "dx", "dy", "ddx", "ddy") else v)
                for k, v in demo.channels.items()}
    return demo.replace(name=name or demo.name, channels=channels)


def load_letters(letters: Sequence[str] = DEFAULT_LETTERS, sizes: Sequence[int] = DEFAULT_SIZES,
                 demos: Sequence[int] = DEFAULT_DEMOS, unit_height: float = UNIT_HEIGHT_MM,
                 subsample: int = 1, resample: int | None = None) -> Dataset:
    """The letters dataset: for each letter, size and demo, a scaled LASA demonstration.

    Ordered letter by letter, then size, then demo; ``len == len(letters) * len(sizes) *
    len(demos)`` (100 with the defaults). ``subsample``/``resample`` as in
    :func:`lfdkit.data.lasa.load_lasa`.
    """
    unknown = [c for c in letters if c not in LETTER_SHAPES]
    if unknown:
        raise DataError(f"letters {unknown} are not LASA letters; choose from "
                        f"{', '.join(LETTER_SHAPES)}")
    for name, values in (("letters", letters), ("sizes", sizes), ("demos", demos)):
        if not values or len(set(values)) != len(values):
            raise DataError(f"load_letters: {name} must be a non-empty list without repeats")
    if any(not isinstance(s, (int, np.integer)) or s < 1 for s in sizes):
        raise DataError(f"load_letters: sizes must be positive integers, got {list(sizes)}")
    if not unit_height > 0:
        raise DataError(f"load_letters: unit_height must be > 0 mm, got {unit_height}")
    out = []
    for letter in letters:
        shape = LETTER_SHAPES[letter]
        base = {k: load_demo(shape, k) for k in demos}
        for size in sizes:
            for k in demos:
                d = scale_to_height(base[k], int(size) * unit_height, f"{letter}-{int(size)}-{k}")
                d = d.replace(attrs={"letter": letter, "size": int(size), "demo": int(k),
                                     "shape": shape})
                if resample is not None:
                    d = d.resample(resample)
                elif subsample != 1:
                    d = d.subsample(subsample)
                out.append(d)
    return Dataset(out)


__all__ = ["DEFAULT_DEMOS", "DEFAULT_LETTERS", "DEFAULT_SIZES", "LETTER_SHAPES",
           "UNIT_HEIGHT_MM", "load_letters", "scale_to_height"]
