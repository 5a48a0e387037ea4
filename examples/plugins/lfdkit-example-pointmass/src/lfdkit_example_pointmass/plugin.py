"""A point mass that follows a policy with a PD controller, in plain numpy (a minimal robot).

The policy is queried at phases in [0, 1] (its one input column) and gives the set-point of
every output (m coordinates of the mass, in the outputs' units). Imports only ``lfdkit.plugin``.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import Field

from lfdkit.plugin import BackendSpec, PositiveFloat, PositiveInt, hookimpl


class PointMass:
    """m x'' = kp (r - x) - kd x' with kd = 2 sqrt(m kp) (critically damped), semi-implicit Euler."""

    def __init__(self, mass: float, kp: float, duration_s: float, steps: int):
        self.mass, self.kp, self.duration_s, self.steps = mass, kp, duration_s, steps

    def execute(self, policy: Any, context: Any = None) -> dict[str, float]:
        phase = np.linspace(0.0, 1.0, self.steps)
        ref = np.asarray(policy.predict(phase[:, None]).mean, dtype=np.float64)  # (steps, m)
        dt, kd = self.duration_s / (self.steps - 1), 2.0 * np.sqrt(self.mass * self.kp)
        x, v = ref[0].copy(), np.zeros(ref.shape[1])
        path, force = np.empty_like(ref), np.empty(self.steps)
        for i in range(self.steps):
            f = self.kp * (ref[i] - x) - kd * v
            v = v + dt * f / self.mass
            x = x + dt * v
            path[i], force[i] = x, np.linalg.norm(f)
        if context is not None:  # an lfdkit ExecutionContext: write through context.files
            with context.files.file("point_mass.csv") as target:  # claimed before it is written
                np.savetxt(target, np.column_stack([phase, path]), delimiter=",", header="phase,...")
        err = np.linalg.norm(path - ref, axis=1)
        return {"point_mass_rmse": float(np.sqrt(np.mean(err ** 2))),
                "point_mass_final_error": float(np.linalg.norm(path[-1] - ref[-1])),
                "point_mass_peak_force": float(force.max())}


class PointMassSpec(BackendSpec):
    """A simulated point mass tracking the policy's mean (PD control, critically damped)."""

    type: Literal["point_mass"] = "point_mass"
    mass: PositiveFloat = Field(1.0, description="mass, kg")
    kp: PositiveFloat = Field(400.0, description="stiffness of the PD controller, N/unit")
    duration_s: PositiveFloat = Field(2.0, description="duration of the motion, s")
    steps: PositiveInt = Field(400, ge=2, le=1_000_000, description="simulation steps")

    def build(self) -> PointMass:
        return PointMass(self.mass, self.kp, self.duration_s, self.steps)


@hookimpl
def lfdkit_register_backends() -> list[type]:
    return [PointMassSpec]
