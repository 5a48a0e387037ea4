"""A model of a person reaching for a goal on a table, giving planar reaching demonstrations.

Used by ``lfdkit init`` (two example CSV files) and ``tasks/reaching.yaml`` (a task that learns
from recorded files, ``type: files``). No recording is needed to try lfdkit: the files this
module writes have the same format as a real recording would (docs/data-format.md).

**The reach.** The hand starts at the origin and ends at the goal ``g = (g_x, g_y)`` (m). Its
position at normalised time ``u = t / T`` in ``[0, 1]`` is::

    p(u) = mj(u) g + h sin(pi mj(u)) n,      mj(u) = 10u^3 - 15u^4 + 6u^5

the minimum-jerk profile (Flash and Hogan 1985: bell-shaped speed, at rest at both ends) along
the straight line, plus a sideways arc of height ``h`` (m) along the unit normal ``n`` of the
line (people reach in slightly curved paths). Per demonstration the duration is
``T = duration * exp(N(0, 0.15^2))`` s, the arc height ``h = arc * (1 + N(0, 0.1^2))`` m, and
the positions carry white sensor noise of standard deviation ``noise`` (m). Samples are taken at
``rate`` Hz over ``[0, T]``.

Channels ``x``, ``y`` (m); attrs ``goal_x``, ``goal_y`` (m). This is a stand-in teacher, not
measured human data.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lfdkit.data.demonstration import Demonstration
from lfdkit.errors import DataError


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile ``10u^3 - 15u^4 + 6u^5`` for ``u`` in [0, 1] (any shape)."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def reach(goal: tuple[float, float], rng: np.random.Generator, name: str, duration: float = 1.5,
          arc: float = 0.05, noise: float = 5e-4, rate: float = 50.0) -> Demonstration:
    """One reaching demonstration from the origin to ``goal`` (m); see the module docstring.

    Returns a :class:`Demonstration` with ``t`` (s), channels ``x``, ``y`` (m), attrs
    ``goal_x``, ``goal_y`` (m) and units.
    """
    gx, gy = float(goal[0]), float(goal[1])
    length = math.hypot(gx, gy)
    if not (math.isfinite(length) and length > 0.0):
        raise DataError(f"reach: goal {goal!r} must be a finite point other than the start (0, 0)")
    if duration <= 0 or rate <= 0 or noise < 0:
        raise DataError("reach: duration and rate must be > 0 and noise >= 0")
    total = duration * math.exp(0.15 * rng.standard_normal())
    height = arc * (1.0 + 0.1 * rng.standard_normal())
    n = max(int(round(total * rate)) + 1, 2)
    t = np.linspace(0.0, total, n)
    s = minimum_jerk(t / total)
    normal = np.array([-gy, gx]) / length
    side = height * np.sin(np.pi * s)
    x = s * gx + side * normal[0] + noise * rng.standard_normal(n)
    y = s * gy + side * normal[1] + noise * rng.standard_normal(n)
    return Demonstration(name, t, {"x": x, "y": y}, attrs={"goal_x": gx, "goal_y": gy},
                         units={"t": "s", "x": "m", "y": "m", "goal_x": "m", "goal_y": "m"})


def reaching_demonstrations(goals: list[tuple[float, float]], seed: int = 0, prefix: str = "reach"
                            ) -> list[Demonstration]:
    """One demonstration per goal, named ``<prefix>-<k>`` (k from 1), from one seeded generator."""
    rng = np.random.default_rng(seed)
    return [reach(g, rng, f"{prefix}-{k + 1}") for k, g in enumerate(goals)]


#: The goals (m) of ``tasks/reaching.yaml``'s files: six on an arc in front of the person.
TASK_GOALS: list[tuple[float, float]] = [
    (round(0.45 * math.cos(a), 4), round(0.45 * math.sin(a), 4))
    for a in np.deg2rad([-40.0, -24.0, -8.0, 8.0, 24.0, 40.0])
]


def write_task_files(folder: str | Path, overwrite: bool = False) -> list[Path]:
    """Write the recordings of ``tasks/reaching.yaml`` (:data:`TASK_GOALS`, seed 0) as CSV files.

    ``python -c "from lfdkit.data.reaching import write_task_files; write_task_files('tasks/data/reaching')"``
    regenerates the bundled files; existing files are replaced only with ``overwrite``.
    """
    from lfdkit.data.formats import write_many

    return write_many(reaching_demonstrations(TASK_GOALS, seed=0), folder, "csv", overwrite=overwrite)
