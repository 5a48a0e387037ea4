"""Plot of a constant- and a variance-scheduled-stiffness door run over the phase (plumbing only)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def plot_stiffness_runs(path: str | Path, constant: Any, variance: Any) -> str:
    """Three panels over the phase s: |F_ext| [N] of both runs; translational stiffness k(t) [N/m] of
    both runs with the schedule's target K*(s); the policy's positional standard deviation
    sqrt(var_x + var_z) [m] as a band around 0 (the variance the schedule reads).

    ``constant``, ``variance``: :class:`lfdkit_tiago.door_task.DoorRunResult`; ``variance`` carries
    its ``schedule``. Writes a PNG at ``path``; returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for r, label, colour in ((constant, "constant", "C0"), (variance, "variance-scheduled", "C1")):
        ax[0].plot(r.phase, r.force_n, color=colour, lw=1, label=label)
        ax[1].plot(r.phase, r.stiffness_n_m, color=colour, lw=1, label=f"k(t), {label}")
    sch = variance.schedule
    if sch is not None:
        ax[1].plot(sch.s, sch.k_trans, "k:", lw=1, label="K*(s) from the variance")
        sd = np.sqrt(sch.var_trans)
        ax[2].fill_between(sch.s, -2 * sd, 2 * sd, color="C1", alpha=0.3, label="+- 2 sqrt(var_x + var_z)")
        ax[2].legend(fontsize=8)
    ax[0].set_ylabel("|F_ext| [N]")
    ax[0].legend(fontsize=8)
    ax[1].set_ylabel("stiffness [N/m]")
    ax[1].legend(fontsize=8)
    ax[2].set_ylabel("policy band [m]")
    ax[2].set_xlabel("phase s")
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=90, format="png")
    finally:
        plt.close(fig)
    return str(path)
