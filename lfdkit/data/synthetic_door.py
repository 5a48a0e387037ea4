"""A model of a human teacher opening doors, giving door-opening demonstrations.

No door-opening trajectory dataset installs here, so lfdkit simulates the recordings of thesis
6.6.1 (figs. 6.25-6.27): a teacher wearing a motion-capture suit pulls doors of different
radii open; the right hand's pose is recorded relative to its pose at the grasp on the closed
door. The motion is planar, so the pose is ``(x, z, theta)``.

**Frame and kinematics.** The origin is the hand at the grasp with the door closed; ``x`` is the
initial pulling direction (horizontal, out of the closed door's plane), ``y`` points up (not
recorded: the motion is planar), ``z`` lies horizontally in the closed door's plane, pointing
towards the hinge. A door with its handle at distance ``r`` from the hinge axis, opened by the
angle ``phi``, puts a rigidly grasping hand at (:func:`door_pose`)::

    x = r sin(phi),   z = r (1 - cos(phi)),   theta = phi

``theta`` (rad) is the hand's rotation about the vertical axis relative to the initial grasp,
counted positive in the opening direction (it equals the door angle for a rigid grasp).

**The teacher.** One demonstration on a door of nominal radius ``r``:

1. *effective radius* ``r + N(0, radius_jitter^2)``: the hand does not hold the handle exactly
   on its axis;
2. *final angle* ``target_angle + N(0, angle_jitter^2)``;
3. *duration* ``T = duration * exp(N(0, duration_jitter^2))`` of motion, plus a pause;
4. *speed profile*: the door angle is ``phi(t) = phi_end * mj(w(t / T_total))`` with the
   minimum-jerk profile ``mj(u) = 10u^3 - 15u^4 + 6u^5`` (bell-shaped speed, at rest at both
   ends) and a random smooth monotone time warp ``w`` with ``w' = exp(warp * f) * (1 - p)``:
   ``f`` is a random cosine series of 4 terms with unit standard deviation (human-like
   variable speed) and ``p`` a smooth plateau equal to 1 during the pause (with probability
   ``pause_probability`` a pause of ``pause_duration`` s, centred at a random time between 30%
   and 70% of the recording: the teacher stops, the door stands still);
5. *tremor*: physiological tremor, a sum of 3 sinusoids at ``N(tremor_hz, 1 Hz)`` with random
   phases, standard deviation ``tremor`` (m) on ``x`` and ``z`` and ``tremor_angle`` (rad) on
   ``theta``, independent per coordinate;
6. *sensor noise*: white, standard deviation ``noise`` (m) and ``noise_angle`` (rad);
7. sampled at ``samples`` evenly spaced times over ``[0, T_total]`` (no anti-alias filter:
   with few samples the tremor aliases, as it would in a recording).

Channels ``x``, ``z`` (m), ``theta`` (rad) and ``door_angle`` (rad, the true, noise-free
``phi(t)`` that a door encoder would give); attrs ``radius`` (nominal, m), ``demo`` (index
within its radius), ``target_angle`` (rad). Names ``door-r<radius>-<k>``, e.g. ``door-r0.55-1``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lfdkit.data.demonstration import Demonstration
from lfdkit.errors import DataError

_FINE = 4001  # grid of the time warp


def door_pose(radius: float, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hand pose ``(x, z, theta)`` on a door of ``radius`` (m) opened by ``angle`` (rad, any shape).

    ``x = r sin(phi)``, ``z = r (1 - cos(phi))`` in m, ``theta = phi`` in rad.
    """
    phi = np.asarray(angle, dtype=np.float64)
    return radius * np.sin(phi), radius * (1.0 - np.cos(phi)), phi.copy()


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """``10u^3 - 15u^4 + 6u^5`` on ``u`` in [0, 1]: 0 -> 1 with zero speed and acceleration at the ends."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def random_time_warp(rng: np.random.Generator, warp: float, pause: tuple[float, float] | None = None,
                     n: int = _FINE) -> tuple[np.ndarray, np.ndarray]:
    """A random smooth monotone map ``w: [0, 1] -> [0, 1]`` on a grid; returns ``(u, w)``.

    ``w' = exp(warp * f(u)) * (1 - plateau(u))``, ``f(u) = sum_k a_k cos(k pi u + c_k) * sqrt(2/4)``,
    ``k = 1..4``, ``a_k ~ N(0, 1)``, ``c_k ~ U(0, 2 pi)``. ``pause = (start, end)`` in ``u`` makes
    ``w`` constant there (a plateau with raised-cosine flanks of 0.03 each side). ``w`` is
    non-decreasing, ``w(0) = 0``, ``w(1) = 1``.
    """
    u = np.linspace(0.0, 1.0, n)
    k = np.arange(1, 5)[:, None]
    f = (rng.standard_normal((4, 1)) * np.cos(k * np.pi * u + rng.uniform(0, 2 * np.pi, (4, 1)))
         ).sum(axis=0) * math.sqrt(2.0 / 4.0)
    rate = np.exp(warp * f)
    if pause is not None:
        a, b = pause
        ramp = 0.03
        plateau = np.zeros_like(u)
        plateau[(u >= a) & (u <= b)] = 1.0
        left = (u > a - ramp) & (u < a)
        plateau[left] = 0.5 - 0.5 * np.cos(np.pi * (u[left] - (a - ramp)) / ramp)
        right = (u > b) & (u < b + ramp)
        plateau[right] = 0.5 + 0.5 * np.cos(np.pi * (u[right] - b) / ramp)
        rate = rate * (1.0 - plateau)
    w = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(u))])
    return u, w / w[-1]


def _tremor(rng: np.random.Generator, t: np.ndarray, sd: float, hz: float) -> np.ndarray:
    """Sum of 3 sinusoids at ``N(hz, 1)`` Hz with random phases, standard deviation ``sd``."""
    if sd == 0.0:
        return np.zeros_like(t)
    freqs = np.abs(rng.normal(hz, 1.0, 3))
    phases = rng.uniform(0.0, 2 * np.pi, 3)
    s = np.sin(2 * np.pi * freqs[:, None] * t + phases[:, None]).sum(axis=0)
    return sd * s / math.sqrt(1.5)  # each sinusoid has variance 1/2


@dataclass(frozen=True)
class DoorTeacher:
    """The teacher model of the module docstring; lengths in m, angles in rad, times in s."""

    radii: tuple[float, ...] = (0.35, 0.55, 0.75)
    demos_per_radius: int = 2
    target_angle: float = math.radians(80.0)
    angle_jitter: float = math.radians(3.0)
    radius_jitter: float = 0.005
    samples: int = 200
    duration: float = 4.0
    duration_jitter: float = 0.15
    warp: float = 0.4
    pause_probability: float = 0.5
    pause_duration: float = 0.5
    tremor: float = 0.001
    tremor_angle: float = 0.004
    tremor_hz: float = 9.0
    noise: float = 0.0005
    noise_angle: float = 0.002
    seed: int | None = None

    def __post_init__(self) -> None:
        if not self.radii or any(not (r > 0 and math.isfinite(r)) for r in self.radii):
            raise DataError(f"synthetic_door: radii must be positive, got {self.radii}")
        if self.demos_per_radius < 1 or self.samples < 2:
            raise DataError("synthetic_door: need demos_per_radius >= 1 and samples >= 2")
        if not 0 < self.target_angle < math.pi:
            raise DataError(f"synthetic_door: target_angle must be in (0, pi) rad, "
                            f"got {self.target_angle}")
        if not 0 <= self.pause_probability <= 1:
            raise DataError("synthetic_door: pause_probability must be in [0, 1]")
        if self.duration <= 0 or self.pause_duration < 0:
            raise DataError("synthetic_door: need duration > 0 and pause_duration >= 0")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer))
                                      or self.seed < 0):
            raise DataError(f"synthetic_door: seed must be a whole number >= 0, got {self.seed!r}")

    def demonstrate(self, radius: float, rng: np.random.Generator, name: str,
                    demo: int = 0) -> Demonstration:
        """One demonstration on a door of nominal ``radius`` (m)."""
        r_eff = radius + self.radius_jitter * rng.standard_normal()
        phi_end = self.target_angle + self.angle_jitter * rng.standard_normal()
        t_motion = self.duration * math.exp(self.duration_jitter * rng.standard_normal())
        pauses = rng.random() < self.pause_probability and self.pause_duration > 0
        total = t_motion + (self.pause_duration if pauses else 0.0)
        pause = None
        if pauses:
            frac = self.pause_duration / total
            centre = rng.uniform(0.3, 0.7)
            pause = (centre - frac / 2, centre + frac / 2)
        u, w = random_time_warp(rng, self.warp, pause)
        t = np.linspace(0.0, total, self.samples)
        phi = phi_end * minimum_jerk(np.interp(t / total, u, w))
        x, z, theta = door_pose(r_eff, phi)
        x = x + _tremor(rng, t, self.tremor, self.tremor_hz) + self.noise * rng.standard_normal(t.size)
        z = z + _tremor(rng, t, self.tremor, self.tremor_hz) + self.noise * rng.standard_normal(t.size)
        theta = (theta + _tremor(rng, t, self.tremor_angle, self.tremor_hz)
                 + self.noise_angle * rng.standard_normal(t.size))
        return Demonstration(
            name, t, {"x": x, "z": z, "theta": theta, "door_angle": phi},
            attrs={"radius": float(radius), "demo": int(demo), "target_angle": float(self.target_angle)},
            units={"t": "s", "x": "m", "z": "m", "theta": "rad", "door_angle": "rad",
                   "radius": "m", "target_angle": "rad"},
        )

    def load(self, rng: np.random.Generator | None = None, base_dir: object = None
             ) -> list[Demonstration]:
        """``demos_per_radius`` demonstrations per radius, radius by radius.

        Randomness comes from ``seed`` when set, else from ``rng`` (the task's generator), else
        from seed 0. Each demonstration draws from its own child generator (``rng.spawn``), so
        appending radii leaves the demonstrations of the earlier ones unchanged. ``base_dir``
        is unused.
        """
        if self.seed is not None or rng is None:
            rng = np.random.default_rng(0 if self.seed is None else self.seed)
        children = rng.spawn(len(self.radii) * self.demos_per_radius)
        out = []
        for i, radius in enumerate(self.radii):
            for k in range(self.demos_per_radius):
                g = children[i * self.demos_per_radius + k]
                out.append(self.demonstrate(radius, g, f"door-r{radius:g}-{k}", k))
        return out


def synthetic_doors(radii: Sequence[float] = (0.35, 0.55, 0.75), demos_per_radius: int = 2,
                    seed: int = 0, **params: float) -> list[Demonstration]:
    """Convenience: ``DoorTeacher(radii, demos_per_radius, seed=seed, **params).load()``."""
    return DoorTeacher(radii=tuple(radii), demos_per_radius=demos_per_radius, seed=seed,
                       **params).load()  # type: ignore[arg-type]


__all__ = ["DoorTeacher", "door_pose", "minimum_jerk", "random_time_warp", "synthetic_doors"]
