"""Stability of the role-adaptive variable admittance: thesis (5.28)-(5.40), re-derived.

Derivation in ``docs/admittance-stability.md``.  For one DoF with constant m,
critical-style damping b = 2 zeta sqrt(m k) and the Lyapunov function V2 (5.28):

    alpha*  = min_t b(t)/m = 2 zeta sqrt(k_min/m)                       # (5.31), scalar
    kdot    < 2 alpha k^(3/2) / (sqrt(k) + alpha zeta sqrt(m))          # (5.33)
            = 4 zeta sqrt(k_min) k^(3/2) / (sqrt(m) (sqrt(k) + 2 zeta^2 sqrt(k_min)))   # (5.34)
    kdot   <= c1 c4 (k_max - k_min) / 4                                 # (5.38)
    bound  >= 4 zeta k_min^(3/2) / (sqrt(m) (1 + 2 zeta^2))             # (5.39), at k = k_min
    => sufficient:  c1 c4 (k_max - k_min) / 4 < 4 zeta k_min^(3/2) / (sqrt(m) (1 + 2 zeta^2))   # (5.40)

Units: m [kg] (or kg m^2), k [N/m] (or N m/rad), c1 [-], c4 [1/s]; both sides in N/(m s).
A tighter, still state-independent sufficient test uses kdot = c1 c4 (k_max -
k_min) gamma (1 - gamma) at k = k_min + gamma (k_max - k_min) for every gamma in [0, 1]
(:func:`profile_condition`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np


def alpha_least_conservative(m: float, zeta: float, k_min: float) -> float:
    """alpha of (5.31) for one DoF: the largest alpha with alpha m - b(t) <= 0 for all t [1/s]."""
    return 2.0 * zeta * np.sqrt(k_min / m)


def kdot_bound(k: float | np.ndarray, m: float, zeta: float, alpha: float) -> float | np.ndarray:
    """Upper bound (5.33) on the stiffness rate from condition 2 of section 5.3.2 [N/(m s)]."""
    k = np.asarray(k, float)
    return 2.0 * alpha * k**1.5 / (np.sqrt(k) + alpha * zeta * np.sqrt(m))


def kdot_bound_least_conservative(k: float | np.ndarray, m: float, zeta: float, k_min: float) -> float | np.ndarray:
    """(5.34): (5.33) with alpha of (5.31)."""
    return kdot_bound(k, m, zeta, alpha_least_conservative(m, zeta, k_min))


def kdot_max_role(c1: float, c4: float, k_min: float, k_max: float) -> float:
    """(5.38): the largest stiffness rate of the role-adaptive profile (5.35)-(5.37)."""
    return c1 * c4 * (k_max - k_min) / 4.0


def sufficient_bound(m: float, zeta: float, k_min: float) -> float:
    """Right-hand side of (5.40) (= (5.34) at k = k_min, its minimum) [N/(m s)]."""
    return 4.0 * zeta * k_min**1.5 / (np.sqrt(m) * (1.0 + 2.0 * zeta**2))


@dataclass(frozen=True)
class ConditionResult:
    """lhs and rhs of (5.40) and the outcome of the tighter profile test."""

    lhs: float
    rhs: float
    holds: bool
    profile_holds: bool


def profile_condition(m: float, zeta: float, k_min: float, k_max: float, c1: float, c4: float, n: int = 2001) -> bool:
    """Tighter test: c1 c4 dk g (1 - g) < (5.34)(k_min + g dk) for all g in [0, 1]."""
    g = np.linspace(0.0, 1.0, n)
    dk = k_max - k_min
    kdot = c1 * c4 * dk * g * (1.0 - g)
    bound = kdot_bound_least_conservative(k_min + g * dk, m, zeta, k_min)
    return bool(np.all(kdot < bound))


def stability_condition(m: float, zeta: float, k_min: float, k_max: float, c1: float, c4: float) -> ConditionResult:
    """Evaluate (5.40) for one DoF group."""
    lhs = kdot_max_role(c1, c4, k_min, k_max)
    rhs = sufficient_bound(m, zeta, k_min)
    return ConditionResult(lhs, rhs, bool(lhs < rhs or k_max == k_min), profile_condition(m, zeta, k_min, k_max, c1, c4))


def _get(params: Any, name: str) -> Any:
    if isinstance(params, Mapping):
        return params[name]
    return getattr(params, name)


def check_admittance_stability(params: Any, condition: str = "5.40") -> list[str]:
    """Problems with admittance parameters, as human-readable strings (empty: fine).

    ``params`` is an :class:`lfdkit_tiago.admittance.AdmittanceParams`, a pydantic
    model or a mapping with the fields ``mass, inertia, zeta, k_min, k_max,
    k_min_rot, k_max_rot, c1, c2, c3, c4``.  Checks positivity, c2 in [0, 1],
    k_min <= k_max, zeta >= 1 (critical damping, (5.23)) and the sufficient
    stability condition for the translational and rotational DoF: (5.40) by
    default, or the tighter (also sufficient) profile test with
    ``condition="profile"``.
    """
    if condition not in ("5.40", "profile"):
        raise ValueError("condition must be '5.40' or 'profile'")
    problems: list[str] = []
    try:
        v = {k: float(_get(params, k)) for k in ("mass", "inertia", "zeta", "k_min", "k_max", "k_min_rot", "k_max_rot", "c1", "c2", "c3", "c4")}
    except (KeyError, AttributeError, TypeError, ValueError) as exc:
        return [f"admittance parameters incomplete or not numeric: {exc}"]
    for k in ("mass", "inertia", "zeta", "k_min", "k_min_rot", "c1", "c3", "c4"):
        if not v[k] > 0.0:
            problems.append(f"{k} must be > 0 (got {v[k]:g})")
    if not 0.0 <= v["c2"] <= 1.0:
        problems.append(f"c2 must lie in [0, 1] (got {v['c2']:g})")
    if v["zeta"] > 0 and v["zeta"] < 1.0:
        problems.append(f"zeta = {v['zeta']:g} < 1: under-damped admittance, transients oscillate (thesis (5.23))")
    for label, m, kmin, kmax, unit in (
        ("translational", v["mass"], v["k_min"], v["k_max"], "N/(m s)"),
        ("rotational", v["inertia"], v["k_min_rot"], v["k_max_rot"], "N m/(rad s)"),
    ):
        if kmax < kmin:
            problems.append(f"{label}: k_max ({kmax:g}) < k_min ({kmin:g})")
            continue
        if m <= 0 or kmin <= 0 or v["zeta"] <= 0:
            continue
        r = stability_condition(m, v["zeta"], kmin, kmax, v["c1"], v["c4"])
        if (r.holds if condition == "5.40" else r.profile_holds or r.holds):
            continue
        if condition == "profile":
            problems.append(f"{label} admittance fails the sufficient stability test c1 c4 dk g(1-g) < (5.34)(k) "
                            f"(and (5.40): {r.lhs:.4g} >= {r.rhs:.4g} {unit})")
            continue
        hint = (
            " (the tighter profile test c1 c4 dk g(1-g) < (5.34)(k), also sufficient, does hold:"
            " use condition='profile' to accept these parameters)"
            if r.profile_holds
            else " (the tighter profile test fails too)"
        )
        problems.append(
            f"{label} admittance violates the sufficient stability condition (5.40): "
            f"c1 c4 (k_max - k_min)/4 = {r.lhs:.4g} >= 4 zeta k_min^1.5/(sqrt(m)(1 + 2 zeta^2)) = {r.rhs:.4g} {unit}; "
            f"lower c1, c4 or k_max - k_min, or raise k_min{hint}"
        )
    return problems
