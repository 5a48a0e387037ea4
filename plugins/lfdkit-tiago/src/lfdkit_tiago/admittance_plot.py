"""Figure like thesis fig. 5.11: role-adaptive admittance under a force pulse (PNG)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .admittance import AdmittanceParams, RoleAdaptiveAdmittance
from .admittance_stability import kdot_bound_least_conservative, sufficient_bound

#: the parameters of thesis fig. 5.11 (c1 = 14, c2 = 0.5, c3 = 10, c4 = 0.25)
FIG_5_11 = AdmittanceParams(c1=14.0, c2=0.5, c3=10.0, c4=0.25)


def simulate_pulse(params: AdmittanceParams, force: float = 15.0, t_on: float = 2.0, t_off: float = 6.0,
                   t_end: float = 16.0, dt: float = 1e-3) -> dict[str, np.ndarray]:
    """One translational DoF under a force pulse [N] from t_on to t_off [s].

    Returns arrays (T,): t, force, e [m], psi, gamma, k [N/m], kdot [N/(m s)].
    """
    # the figure's parameters (thesis fig. 5.11) pass the tighter profile test, not (5.40)
    adm = RoleAdaptiveAdmittance(params, condition="profile")
    n = int(round(t_end / dt))
    out = {k: np.zeros(n) for k in ("t", "force", "e", "psi", "gamma", "k")}
    for i in range(n):
        t = i * dt
        f = force if t_on <= t < t_off else 0.0
        adm.step(dt, np.array([f, 0, 0, 0, 0, 0]))
        out["t"][i], out["force"][i], out["e"][i] = t, f, adm.e[0]
        out["psi"][i], out["gamma"][i], out["k"][i] = adm.psi, adm.gamma(), adm.stiffness()[0]
    out["kdot"] = np.gradient(out["k"], dt)
    return out


def plot_role_adaptation(path: str | Path, params: AdmittanceParams | None = None, **pulse) -> Path:
    """Save the four panels of fig. 5.11 (force; k; psi and gamma; kdot with its bounds) to path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = params or FIG_5_11
    s = simulate_pulse(p, **pulse)
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    ax[0, 0].plot(s["t"], s["force"], "k")
    ax[0, 0].set_ylabel("F_ext [N]")
    ax[0, 1].plot(s["t"], s["k"], "C0")
    ax[0, 1].set_ylabel("k(t) [N/m]  (5.35)")
    ax[1, 0].plot(s["t"], s["psi"], "C1", label="psi (5.37)")
    ax[1, 0].plot(s["t"], s["gamma"], "C2", label="gamma (5.36)")
    ax[1, 0].legend()
    ax[1, 0].set_xlabel("t [s]")
    ax[1, 1].plot(s["t"], s["kdot"], "C0", label="dk/dt")
    ax[1, 1].plot(s["t"], kdot_bound_least_conservative(s["k"], p.mass, p.zeta, p.k_min), "C3--", label="bound (5.34) at k(t)")
    ax[1, 1].axhline(sufficient_bound(p.mass, p.zeta, p.k_min), color="C3", ls=":", label="(5.40) right side")
    ax[1, 1].axhline(p.c1 * p.c4 * (p.k_max - p.k_min) / 4, color="C4", ls=":", label="max dk/dt (5.38)")
    ax[1, 1].set_ylim(min(-50.0, float(s["kdot"].min()) * 0.05), 1.3 * max(float(s["kdot"].max()), sufficient_bound(p.mass, p.zeta, p.k_min)))
    ax[1, 1].legend(fontsize=7)
    ax[1, 1].set_xlabel("t [s]")
    fig.suptitle(f"role-adaptive admittance: c1={p.c1:g} c2={p.c2:g} c3={p.c3:g} c4={p.c4:g}, k in [{p.k_min:g}, {p.k_max:g}] N/m")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


__all__ = ["FIG_5_11", "plot_role_adaptation", "replace", "simulate_pulse"]
