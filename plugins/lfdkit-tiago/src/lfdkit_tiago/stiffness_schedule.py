"""Leader stiffness scheduled from the policy's predictive variance along the phase (numerics only).

Stiff where the demonstrations agree, compliant where they differ: the thesis motivates this
with KMP's use of the encoded uncertainty, "the robot can be driven with high precision when the
variability in the data is low, and render the robot compliant when the uncertainty is high"
(thesis 4.4.3, lines 4636-4641 of the extraction, after its ref. [54]).  Here the scheduled value
replaces the *leader* stiffness k_max of the role-adaptive profile (5.35); the follower stiffness
k_min (the admittance's) and the role adaptation (5.36)-(5.37) are unchanged:

    k(t) = k_f + gamma(t) (K(t) - k_f),   k_f = admittance k_min                  # (5.35), K for k_max
    u(s) = clip((log v(s) - log v_lo) / (log v_hi - log v_lo), 0, 1)             # normalised log variance
    K*(s) = K_max - u(s) (K_max - K_min)                                           # monotone non-increasing in v
    K(t) = min(K*(s(t)), K(t - dt) + r dt)                                         # rises at most r [N/(m s)]

per DoF group: translation uses v = var_x + var_z (m^2, the hand's positional variance in the
door plane), rotation uses v = var_theta (rad^2).  v_lo, v_hi default to the smallest and largest
v along the phase grid.  Stability: with gamma <= 1 and gamma' <= c1 c4 / 4 (5.38),
k' = gamma' (K - k_f) + gamma K' <= c1 c4 (K_max - k_f) / 4 + r, and the bound (5.34) is smallest
at k = k_f (5.39), so (5.40) with the rise rate added is sufficient:

    c1 c4 (K_max - k_f) / 4 + r  <  4 zeta k_f^(3/2) / (sqrt(m) (1 + 2 zeta^2))   # (5.40) + r

(a falling stiffness never destabilises, docs/admittance-stability.md step 3, so only rises are
limited).  See docs/admittance-stability.md and docs/tiago.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .admittance_stability import kdot_max_role, sufficient_bound


@dataclass(frozen=True)
class StiffnessScheduleParams:
    """Range and rise rate of the scheduled leader stiffness (translation N/m, rotation N m/rad)."""

    k_min: float = 200.0  # N/m, leader stiffness where the variance is largest
    k_max: float = 600.0  # N/m, where it is smallest
    k_min_rot: float = 20.0  # N m/rad
    k_max_rot: float = 60.0  # N m/rad
    rate: float = 40.0  # N/(m s), largest rise rate of K
    rate_rot: float = 4.0  # N m/(rad s)
    var_lo: float | None = None  # m^2, variance mapped to k_max (None: smallest along the phase)
    var_hi: float | None = None  # m^2, mapped to k_min (None: largest along the phase)
    var_lo_rot: float | None = None  # rad^2
    var_hi_rot: float | None = None  # rad^2


def stiffness_from_variance(var: np.ndarray, k_min: float, k_max: float, var_lo: float | None = None,
                            var_hi: float | None = None) -> np.ndarray:
    """K*(v) (n,) for variances ``var`` (n,): k_max at v <= var_lo, k_min at v >= var_hi, linear in log v
    between (so monotone non-increasing). var_lo/var_hi None: min/max of ``var``. Equal endpoints
    (a constant variance): k_max everywhere. Variances are floored at 1e-300 before the log."""
    v = np.maximum(np.asarray(var, dtype=np.float64), 1e-300)
    lo = float(np.min(v)) if var_lo is None else max(float(var_lo), 1e-300)
    hi = float(np.max(v)) if var_hi is None else max(float(var_hi), 1e-300)
    if not hi > lo:
        return np.full(v.shape, float(k_max))
    u = np.clip((np.log(v) - np.log(lo)) / (np.log(hi) - np.log(lo)), 0.0, 1.0)
    return k_max - u * (k_max - k_min)


def variance_groups(var: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(translational (n,) = var_x + var_z [m^2], rotational (n,) = var_theta [rad^2]) from the
    policy's predictive variance (n, 3) of x, z, theta."""
    v = np.asarray(var, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"variance along the phase must be (n, 3) for x, z, theta, got shape {v.shape}")
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError("the policy's predictive variance along the phase is negative or not finite")
    return v[:, 0] + v[:, 1], v[:, 2].copy()


def schedule_condition(m: float, zeta: float, k_f: float, k_max: float, c1: float, c4: float,
                       rate: float) -> tuple[float, float, bool]:
    """(lhs, rhs, holds) of (5.40) with the schedule's rise rate: c1 c4 (k_max - k_f)/4 + rate < rhs [N/(m s)]."""
    lhs = kdot_max_role(c1, c4, k_f, k_max) + rate
    rhs = float(sufficient_bound(m, zeta, k_f))
    return float(lhs), rhs, bool(lhs < rhs)


class StiffnessSchedule:
    """K(t) (6,) along the run: the target K*(s) on a phase grid, interpolated, rise-rate limited.

    Args:
        phases: (n,) grid in [0, 1]; var: (n, 3) predictive variance of x, z, theta there.
        params: :class:`StiffnessScheduleParams`.
    """

    def __init__(self, phases: np.ndarray, var: np.ndarray, params: StiffnessScheduleParams) -> None:
        self.p = params
        self.s = np.asarray(phases, dtype=np.float64).reshape(-1)
        self.var_trans, self.var_rot = variance_groups(var)
        self.k_trans = stiffness_from_variance(self.var_trans, params.k_min, params.k_max, params.var_lo, params.var_hi)
        self.k_rot = stiffness_from_variance(self.var_rot, params.k_min_rot, params.k_max_rot,
                                             params.var_lo_rot, params.var_hi_rot)
        self.current: np.ndarray | None = None

    def target(self, s: float) -> np.ndarray:
        """K*(s) (6,): three translational, three rotational values."""
        s = float(np.clip(s, 0.0, 1.0))
        kt, kr = float(np.interp(s, self.s, self.k_trans)), float(np.interp(s, self.s, self.k_rot))
        return np.array([kt] * 3 + [kr] * 3)

    def step(self, s: float, dt: float) -> np.ndarray:
        """K(t) (6,) at phase s after dt [s]: the target, rises limited to rate * dt (first call: the target)."""
        k = self.target(s)
        if self.current is not None:
            rise = np.array([self.p.rate] * 3 + [self.p.rate_rot] * 3) * dt
            k = np.minimum(k, self.current + rise)
        self.current = k
        return k.copy()
