"""Role-adaptive variable admittance on the six end-effector DoF, thesis (5.25), (5.35)-(5.37).

The controller turns a reference pose x_d (from the policy) and the measured
external wrench F_ext into a compliant set-point x0 for the whole-body
controller (thesis fig. 5.16).  Per DoF j the error e = x0 - x_d obeys

    m_j e'' + b_j(t) e' + k_j(t) e = F_ext,j                       # thesis (5.25), (5.32)
    k_j(t) = k_min,j + gamma(t) (k_max,j - k_min,j)                 # thesis (5.35)
    gamma(t) = 1 - 1 / (1 + exp(-c1 (psi(t) - c2)))                 # thesis (5.36)
    psi'(t) = c3 if interaction and psi <= 1; -c4 if not and psi >= 0; else 0   # thesis (5.37)
    b_j(t) = 2 zeta sqrt(m_j k_j(t))                                # critical damping, zeta >= 1

One interaction factor psi is shared by the six DoF; "interaction" means
||f|| > f_thresh [N] or ||tau|| > tau_thresh [N m].  Translational DoF use
mass [kg] and stiffness [N/m]; rotational DoF use inertia [kg m^2] and
stiffness [N m/rad]; the rotational error is a rotation vector in world axes.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, fields

import numpy as np

from . import so3


@dataclass(frozen=True)
class AdmittanceParams:
    """Parameters of the role-adaptive admittance (defaults satisfy (5.40), see docs/admittance-stability.md)."""

    mass: float = 1.0  # kg, translational virtual inertia m
    inertia: float = 0.05  # kg m^2, rotational virtual inertia
    zeta: float = 1.1  # damping ratio (thesis' robot: 1.1)
    k_min: float = 10.0  # N/m  (follower)
    k_max: float = 500.0  # N/m  (leader)
    k_min_rot: float = 2.0  # N m/rad
    k_max_rot: float = 50.0  # N m/rad
    c1: float = 10.0  # 1, sigmoid steepness
    c2: float = 0.5  # 1, sigmoid centre in psi
    c3: float = 10.0  # 1/s, psi rise rate under interaction
    c4: float = 0.03  # 1/s, psi decay rate without interaction
    f_thresh: float = 8.0  # N
    tau_thresh: float = 2.0  # N m

    def __post_init__(self) -> None:
        # values for which the filter is undefined (NaN, division by zero, an inverted stiffness range)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"AdmittanceParams.{f.name} must be a finite number, got {v!r}")
            if f.name != "c2" and not v > 0:
                raise ValueError(f"AdmittanceParams.{f.name} must be > 0, got {v!r}")
        if not 0.0 <= self.c2 <= 1.0:
            raise ValueError(f"AdmittanceParams.c2 must lie in [0, 1], got {self.c2!r}")
        for lo, hi in (("k_min", "k_max"), ("k_min_rot", "k_max_rot")):
            if getattr(self, hi) < getattr(self, lo):
                raise ValueError(f"AdmittanceParams.{hi} ({getattr(self, hi):g}) must be >= {lo} ({getattr(self, lo):g})")

    def m_vec(self) -> np.ndarray:
        """(6,) virtual inertia per DoF."""
        return np.array([self.mass] * 3 + [self.inertia] * 3)

    def kmin_vec(self) -> np.ndarray:
        return np.array([self.k_min] * 3 + [self.k_min_rot] * 3)

    def kmax_vec(self) -> np.ndarray:
        return np.array([self.k_max] * 3 + [self.k_max_rot] * 3)


def role_factor(psi: float | np.ndarray, c1: float, c2: float) -> float | np.ndarray:
    """gamma(psi), thesis (5.36): 1 (leader, stiff) at psi = 0 ... 0 (follower) at psi = 1."""
    return 1.0 - 1.0 / (1.0 + np.exp(-c1 * (np.asarray(psi) - c2)))


def psi_rate(psi: float, interacting: bool, c3: float, c4: float) -> float:
    """psi'(t), thesis (5.37) [1/s]."""
    if interacting and psi <= 1.0:
        return c3
    if not interacting and psi >= 0.0:
        return -c4
    return 0.0


class RoleAdaptiveAdmittance:
    """Six-DoF role-adaptive admittance filter (state: e, e' (6,), psi).

    Args:
        params: :class:`AdmittanceParams`.
        psi0: initial interaction factor (0 = leader / stiff).
        strict: a violated stability condition (``check_admittance_stability``) is a ValueError,
            not a warning.
        condition: the condition checked, ``"5.40"`` or ``"profile"``.
    """

    def __init__(self, params: AdmittanceParams | None = None, psi0: float = 0.0, strict: bool = False,
                 condition: str = "5.40") -> None:
        self.p = params or AdmittanceParams()
        from .admittance_stability import check_admittance_stability

        # docs/admittance-stability.md: a violated sufficient condition (or zeta < 1) is an error
        # with strict=True, a warning otherwise
        problems = check_admittance_stability(self.p, condition=condition)
        if problems and strict:
            raise ValueError("admittance: " + "; ".join(problems))
        for msg in problems:
            warnings.warn(f"admittance: {msg}", UserWarning, stacklevel=2)
        if not 0.0 <= psi0 <= 1.0:
            raise ValueError(f"psi0 must lie in [0, 1], got {psi0!r}")
        self.m = self.p.m_vec()
        self.kmin, self.kmax = self.p.kmin_vec(), self.p.kmax_vec()
        self.e = np.zeros(6)
        self.edot = np.zeros(6)
        self.psi = float(psi0)

    # ------------------------------------------------------------- profiles
    def gamma(self) -> float:
        return float(role_factor(self.psi, self.p.c1, self.p.c2))

    def stiffness(self) -> np.ndarray:
        """(6,) k(t), thesis (5.35)."""
        return self.kmin + self.gamma() * (self.kmax - self.kmin)

    def damping(self) -> np.ndarray:
        """(6,) b(t) = 2 zeta sqrt(m k(t))."""
        return 2.0 * self.p.zeta * np.sqrt(self.m * self.stiffness())

    def interacting(self, wrench: np.ndarray) -> bool:
        return bool(np.linalg.norm(wrench[:3]) > self.p.f_thresh or np.linalg.norm(wrench[3:]) > self.p.tau_thresh)

    # ------------------------------------------------------------------ step
    def step(self, dt: float, wrench: np.ndarray) -> np.ndarray:
        """Advance the error dynamics by dt [s] under wrench (6,) [N, N m]; returns e (6,).

        Backward Euler on (5.25) (dissipative, stable for any dt); psi is integrated and clipped to [0, 1].
        """
        wrench = np.asarray(wrench, float)
        self.psi = float(np.clip(self.psi + dt * psi_rate(self.psi, self.interacting(wrench), self.p.c3, self.p.c4), 0.0, 1.0))
        k, b = self.stiffness(), self.damping()
        # backward Euler in (e, e'): e'_+ (1 + dt b/m + dt^2 k/m) = e' + dt (F - k e)/m, e_+ = e + dt e'_+
        self.edot = (self.edot + dt * (wrench - k * self.e) / self.m) / (1.0 + dt * b / self.m + dt * dt * k / self.m)
        self.e = self.e + dt * self.edot
        return self.e.copy()

    def setpoint(self, p_d: np.ndarray, R_d: np.ndarray, twist_d: np.ndarray | None = None):
        """Compliant set-point x0 = x_d (+) e: position (3,), rotation (3, 3), twist (6,)."""
        p0 = np.asarray(p_d) + self.e[:3]
        R0 = so3.exp(self.e[3:]) @ np.asarray(R_d)
        tw = (np.zeros(6) if twist_d is None else np.asarray(twist_d)) + self.edot
        return p0, R0, tw


def lyapunov_v2(e: np.ndarray, edot: np.ndarray, m: float, k: float, b: float, alpha: float) -> float:
    """Scalar V2 of thesis (5.28)-(5.29): 1/2 m (e' + a e)^2 + 1/2 beta e^2, beta = k + a b - a^2 m."""
    beta = k + alpha * b - alpha**2 * m
    return 0.5 * m * (edot + alpha * e) ** 2 + 0.5 * beta * e**2
