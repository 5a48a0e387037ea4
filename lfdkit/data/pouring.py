"""A model of a person pouring from a bottle, giving demonstrations with an orientation output.

Used by ``tasks/orientation.yaml`` (orientation outputs learnt in the tangent space of a reference
rotation, docs/orientation.md). The files this module writes have the format of a real recording
(docs/data-format.md): position channels and a unit quaternion per sample.

**The pour.** At normalised time ``u = t / T`` in ``[0, 1]``, with the minimum-jerk profile
``mj(u) = 10u^3 - 15u^4 + 6u^5`` (:func:`lfdkit.data.reaching.minimum_jerk`), the hand's rotation is::

    R(u) = Rz(beta(u)) R0 exp(alpha(u) a) exp(n(u)),   alpha(u) = tilt mj(u),   beta(u) = twist sin(pi u)

a tilt about the bottle's axis ``a`` (unit, in the hand frame, :data:`TILT_AXIS`) from the
upright grasp ``R0`` (:data:`GRASP`, a rotation of 0.5 rad) to ``tilt`` rad, while the wrist
turns about the vertical by ``twist`` and back, and ``n(u)`` is white rotation noise of standard
deviation ``rot_noise`` rad per axis. The hand moves ``x(u) = 0.15 mj(u)`` m towards the cup and
lifts ``z(u) = 0.05 sin(pi mj(u))`` m, with white noise of ``noise`` m. Per demonstration the
duration is ``T = duration * exp(N(0, 0.1^2))`` s and ``twist = 0.15 (1 + N(0, 0.2^2))`` rad;
samples at ``rate`` Hz over ``[0, T]``.

Channels ``x``, ``z`` (m) and ``qx, qy, qz, qw`` (the unit quaternion of ``R``, scalar last, its
sign kept continuous from sample to sample as a tracker would record it); attr ``tilt`` (rad).
This is a stand-in teacher, not measured human data.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lfdkit.data.demonstration import Demonstration
from lfdkit.data.reaching import minimum_jerk
from lfdkit.errors import DataError
from lfdkit.lie import so3

#: Upright grasp ``R0`` as an axis-angle vector (rad).
GRASP = np.array([0.3, -0.2, 0.35])

#: Tilt axis ``a`` of the bottle in the hand frame (unit).
TILT_AXIS = np.array([0.2, 1.0, 0.1]) / math.sqrt(1.05)


def pour(tilt: float, rng: np.random.Generator, name: str, duration: float = 2.0, noise: float = 5e-4,
         rot_noise: float = 0.004, rate: float = 50.0) -> Demonstration:
    """One pouring demonstration to the tilt angle ``tilt`` (rad, in (0, 2.8]); see the module docstring.

    Returns a :class:`Demonstration` with ``t`` (s), channels ``x``, ``z`` (m), ``qx, qy, qz, qw``
    (unit quaternion, scalar last), attr ``tilt`` (rad) and units.
    """
    if not (math.isfinite(tilt) and 0.0 < tilt <= 2.8):
        raise DataError(f"pour: tilt {tilt!r} must be in (0, 2.8] rad")
    if duration <= 0 or rate <= 0 or noise < 0 or rot_noise < 0:
        raise DataError("pour: duration and rate must be > 0, noise and rot_noise >= 0")
    total = duration * math.exp(0.1 * rng.standard_normal())
    twist = 0.15 * (1.0 + 0.2 * rng.standard_normal())
    n = max(int(round(total * rate)) + 1, 2)
    t = np.linspace(0.0, total, n)
    u = t / total
    s = minimum_jerk(u)
    Rz = so3.exp_map(np.outer(twist * np.sin(np.pi * u), [0.0, 0.0, 1.0]))
    R = Rz @ so3.exp_map(GRASP) @ so3.exp_map(np.outer(tilt * s, TILT_AXIS)) \
        @ so3.exp_map(rot_noise * rng.standard_normal((n, 3)))
    q = so3.matrix_to_quat(R)
    flips = np.cumprod(np.r_[1.0, np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0)])
    q = q * flips[:, None]  # continuous sign, as recorded
    x = 0.15 * s + noise * rng.standard_normal(n)
    z = 0.05 * np.sin(np.pi * s) + noise * rng.standard_normal(n)
    channels = {"x": x, "z": z, "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3]}
    units = {"t": "s", "x": "m", "z": "m", "qx": "1", "qy": "1", "qz": "1", "qw": "1", "tilt": "rad"}
    return Demonstration(name, t, channels, attrs={"tilt": float(tilt)}, units=units)


#: The tilt angles (rad) of ``tasks/orientation.yaml``'s files: 60 to 150 degrees in steps of 15.
TASK_TILTS: list[float] = [round(math.radians(a), 4) for a in (60, 75, 90, 105, 120, 135, 150)]


def pouring_demonstrations(tilts: list[float], seed: int = 0, prefix: str = "pour") -> list[Demonstration]:
    """One demonstration per tilt, named ``<prefix>-<k>`` (k from 1), from one seeded generator."""
    rng = np.random.default_rng(seed)
    return [pour(a, rng, f"{prefix}-{k + 1}") for k, a in enumerate(tilts)]


def write_task_files(folder: str | Path, overwrite: bool = False) -> list[Path]:
    """Write the recordings of ``tasks/orientation.yaml`` (:data:`TASK_TILTS`, seed 0) as CSV files.

    ``python -c "from lfdkit.data.pouring import write_task_files; write_task_files('tasks/data/orientation')"``
    regenerates the bundled files; existing files are replaced only with ``overwrite``.
    """
    from lfdkit.data.formats import write_many

    return write_many(pouring_demonstrations(TASK_TILTS, seed=0), folder, "csv", overwrite=overwrite)


__all__ = ["GRASP", "TASK_TILTS", "TILT_AXIS", "pour", "pouring_demonstrations", "write_task_files"]
