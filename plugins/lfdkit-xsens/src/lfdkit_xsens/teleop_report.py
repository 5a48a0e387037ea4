"""Figures of a teleoperation run: metrics (numerics) and plots / animation (matplotlib).

:func:`teleop_metrics` turns the per-tick logs of :func:`lfdkit_xsens.teleop.run_teleop` into
numbers: tick time p50 / p99 / max and missed deadlines; end-effector tracking error (TCP
against the mapped wrist target, m) and elbow angle phi robot against human (thesis fig. 5.17,
deg), both outside the push and its recovery (until the stiffness is back at 90 %); base path error (fig. 5.21, m and deg); and, with a
push, the stiffness switch and its return (fig. 5.19).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def _rmse(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def teleop_metrics(a: dict[str, np.ndarray], period_s: float, k_min: float, k_max: float,
                   push: tuple[float, float] | None = None) -> dict[str, float]:
    """Metrics of one run from ``TeleopLog.arrays()``; ``push`` = (start, duration) s."""
    t = a["t"]
    e = np.linalg.norm(a["ee"] - a["ee_ref"], axis=1)
    k = a["stiffness"]
    stiff = k >= k_min + 0.9 * (k_max - k_min)
    free = ~a["pushing"] & stiff
    if push is not None:
        after = t >= push[0] + push[1]
        back = np.flatnonzero(after & stiff)
        free &= ~((t >= push[0]) & (t < (t[back[0]] if back.size else np.inf)))
    dphi = np.degrees(a["phi_robot"] - a["phi_human"])
    dpos = np.linalg.norm(a["base"][:, :2] - a["base_ref"][:, :2], axis=1)
    dyaw = np.degrees(np.arctan2(np.sin(a["base"][:, 2] - a["base_ref"][:, 2]),
                                 np.cos(a["base"][:, 2] - a["base_ref"][:, 2])))
    out = {
        "ticks": float(t.size),
        "tick_p50_ms": float(np.percentile(a["tick_ms"], 50)),
        "tick_p99_ms": float(np.percentile(a["tick_ms"], 99)),
        "tick_max_ms": float(np.max(a["tick_ms"])),
        "tick_cpu_p50_ms": float(np.percentile(a["tick_cpu_ms"], 50)) if "tick_cpu_ms" in a else float("nan"),
        "tick_cpu_p99_ms": float(np.percentile(a["tick_cpu_ms"], 99)) if "tick_cpu_ms" in a else float("nan"),
        "control_p50_ms": float(np.percentile(a["control_ms"], 50)),
        "control_p99_ms": float(np.percentile(a["control_ms"], 99)),
        "missed_deadlines": float(np.sum(a["late"])),
        "missed_deadline_fraction": float(np.mean(a["late"])),
        "ticks_over_period": float(np.sum(a["tick_ms"] > period_s * 1e3)),
        "ee_tracking_rmse_m": _rmse(e[free]),
        "ee_tracking_rmse_all_ticks_m": _rmse(e),
        "ee_tracking_max_all_ticks_m": float(np.max(e)),
        "free_tick_fraction": float(np.mean(free)),  # ticks counted in ee_tracking_* / phi_*
        "ee_tracking_median_m": float(np.median(e[free])) if free.any() else float("nan"),
        "ee_tracking_max_m": float(np.max(e[free])) if free.any() else float("nan"),
        "phi_rmse_deg": _rmse(dphi[free]),
        "phi_max_abs_deg": float(np.max(np.abs(dphi[free]))) if free.any() else float("nan"),
        "phi_human_range_deg": float(np.degrees(np.ptp(a["phi_human"]))),
        "phi_correlation": float(np.corrcoef(a["phi_robot"][free], a["phi_human"][free])[0, 1])
        if free.sum() > 2 and np.ptp(a["phi_human"][free]) > 1e-3 and np.ptp(a["phi_robot"][free]) > 0
        else float("nan"),  # undefined for a constant angle (a hanging arm)
        "base_position_rmse_m": _rmse(dpos),
        "base_position_max_m": float(np.max(dpos)),
        "base_position_final_m": float(dpos[-1]),
        "base_yaw_rmse_deg": _rmse(dyaw),
        "base_path_length_m": float(np.sum(np.linalg.norm(np.diff(a["base_ref"][:, :2], axis=0), axis=1))),
    }
    if push is not None:
        t0, t1 = push[0], push[0] + push[1]
        before = (t >= t0 - 0.5) & (t < t0)
        during = (t >= t0) & (t < t1)
        soft = np.flatnonzero(during & (k <= k_min + 0.1 * (k_max - k_min)))
        back = np.flatnonzero((t >= t1) & stiff)
        out.update({
            "push_stiffness_before": float(np.median(k[before])) if before.any() else float("nan"),
            "push_stiffness_min": float(np.min(k[during])),
            "push_switch_s": float(t[soft[0]] - t0) if soft.size else float("nan"),
            "push_return_s": float(t[back[0]] - t1) if back.size else float("nan"),
            "push_ee_displacement_max_m": float(np.max(e[(t >= t0) & (t < (t[back[0]] if back.size else np.inf))])),
            "push_force_max_n": float(np.max(a["force"][during])),
            "push_psi_max": float(np.max(a["psi"])),
        })
    return out


def plot_run(a: dict[str, np.ndarray], folder: str | os.PathLike[str], tag: str,
             push: tuple[float, float] | None = None, period_s: float = 0.01) -> list[Path]:
    """Write the figures of one run into ``folder``; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    t = a["t"]
    out: list[Path] = []

    def save(fig, name: str) -> None:
        path = folder / f"teleop_{tag}_{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        out.append(path)

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(a["ee_ref"][:, 1], a["ee_ref"][:, 2], "k--", lw=1, label="target (mapped wrist)")
    ax[0].plot(a["ee"][:, 1], a["ee"][:, 2], "C0", lw=1, label="robot TCP")
    ax[0].set_xlabel("y [m] (base frame)")
    ax[0].set_ylabel("z [m]")
    ax[0].axis("equal")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, 1e3 * np.linalg.norm(a["ee"] - a["ee_ref"], axis=1))
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("EE tracking error [mm]")
    if push:
        ax[1].axvspan(push[0], push[0] + push[1], color="C3", alpha=0.2, label="push")
        ax[1].legend(fontsize=8)
    save(fig, "ee")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, np.degrees(a["phi_human"]), "k--", label="human")
    ax.plot(t, np.degrees(a["phi_robot"]), "C0", label="robot")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("elbow angle phi [deg]")
    ax.legend()
    ax.set_title("elbow-wrist / elbow-shoulder angle (thesis fig. 5.17)")
    save(fig, "phi")

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(a["base_ref"][:, 0], a["base_ref"][:, 1], "k--", label="reference footprint")
    ax[0].plot(a["base"][:, 0], a["base"][:, 1], "C0", label="robot base")
    ax[0].set_xlabel("x [m]")
    ax[0].set_ylabel("y [m]")
    ax[0].axis("equal")
    ax[0].legend(fontsize=8)
    for j, (name, c) in enumerate((("x [m]", "C0"), ("y [m]", "C1"), ("theta [rad]", "C2"))):
        ax[1].plot(t, a["base_ref"][:, j], "--", color=c, lw=1)
        ax[1].plot(t, a["base"][:, j], color=c, lw=1, label=name)
    ax[1].set_xlabel("t [s]")
    ax[1].legend(fontsize=8)
    ax[1].set_title("base (solid) vs reference (dashed), fig. 5.21")
    save(fig, "base")

    fig, ax = plt.subplots(4, 1, figsize=(7, 7), sharex=True)
    ax[0].plot(t, a["stiffness"])
    ax[0].set_ylabel("k [N/m]")
    ax[1].plot(t, a["psi"])
    ax[1].set_ylabel("psi")
    ax[2].plot(t, a["force"])
    ax[2].set_ylabel("|F_ext| [N]")
    ax[3].plot(t, 1e3 * np.linalg.norm(a["ee"] - a["ee_ref"], axis=1))
    ax[3].set_ylabel("EE error [mm]")
    ax[3].set_xlabel("t [s]")
    if push:
        for x in ax:
            x.axvspan(push[0], push[0] + push[1], color="C3", alpha=0.2)
    ax[0].set_title("role-adaptive admittance under a scripted push (fig. 5.19)")
    save(fig, "admittance")

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.hist(a["tick_ms"], bins=60, label="whole tick (control + both simulations)")
    ax.hist(a["control_ms"], bins=60, alpha=0.6, label="control only")
    if "tick_cpu_ms" in a:
        ax.hist(a["tick_cpu_ms"], bins=60, alpha=0.6, label="whole tick, CPU time")
    ax.axvline(period_s * 1e3, color="k", ls="--", label="period")
    ax.set_xlabel("ms")
    ax.legend(fontsize=8)
    save(fig, "ticks")
    return out


def animate_run(a: dict[str, np.ndarray], path: str | os.PathLike[str], fps: int = 10) -> Path:
    """GIF of the run (kinematic plot): robot arm links side view (x-z) and front view (y-z)
    with the target, and the base path seen from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    snaps = a["snapshots"]
    n = snaps.shape[0]
    every = max(1, a["t"].size // n)
    fig, ax = plt.subplots(1, 3, figsize=(11, 3.8))
    arms = [ax[0].plot([], [], "o-", color="C0")[0], ax[1].plot([], [], "o-", color="C0")[0]]
    tgt = [ax[0].plot([], [], "x", color="C3", ms=10)[0], ax[1].plot([], [], "x", color="C3", ms=10)[0]]
    for x, (i, j, name) in zip(ax[:2], ((0, 2, "side view x-z"), (1, 2, "front view y-z"))):
        pts = snaps[:, :, [i, j]].reshape(-1, 2)
        lo, hi = pts.min(axis=0) - 0.1, pts.max(axis=0) + 0.1
        x.set_xlim(lo[0], hi[0])
        x.set_ylim(lo[1], hi[1])
        x.set_aspect("equal")
        x.set_title(name)
    ax[2].plot(a["base_ref"][:, 0], a["base_ref"][:, 1], "k--", lw=1)
    path_line, = ax[2].plot([], [], "C0")
    dot, = ax[2].plot([], [], "o", color="C0")
    ax[2].set_aspect("equal")
    ax[2].set_title("base (top view)")
    b = np.concatenate([a["base"][:, :2], a["base_ref"][:, :2]])
    ax[2].set_xlim(b[:, 0].min() - 0.3, b[:, 0].max() + 0.3)
    ax[2].set_ylim(b[:, 1].min() - 0.3, b[:, 1].max() + 0.3)
    title = fig.suptitle("")

    def draw(f: int):
        k = min(f * every, a["t"].size - 1)
        s = snaps[f]
        arms[0].set_data(s[:, 0], s[:, 2])
        arms[1].set_data(s[:, 1], s[:, 2])
        tgt[0].set_data([a["ee_ref"][k, 0]], [a["ee_ref"][k, 2]])
        tgt[1].set_data([a["ee_ref"][k, 1]], [a["ee_ref"][k, 2]])
        path_line.set_data(a["base"][:k + 1, 0], a["base"][:k + 1, 1])
        dot.set_data([a["base"][k, 0]], [a["base"][k, 1]])
        title.set_text(f"t = {a['t'][k]:.1f} s" + ("   PUSH" if a["pushing"][k] else ""))
        return arms + tgt + [path_line, dot, title]

    anim = FuncAnimation(fig, draw, frames=n, blit=False)
    path = Path(path)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
