"""PNG plots of a run (matplotlib, Agg backend).

- ``demonstrations.png``: every output of every demonstration over its phase;
- ``policy.png``: the policy mean with a 95% band per output over its input,
  with the demonstrations behind it;
- ``path_xy.png`` (tasks with two outputs): the demonstrated paths and the
  policy's mean path with its 95% band;
- ``heldout.png``: leave-one-out predictions against each held-out demonstration;
- ``alignment.png`` (tasks with ``align``): the outputs before and after alignment;
- ``online_adaptation_<k>.png`` (protocol ``online_adaptation``): adapted predictions and MSPE.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from lfdkit.pipeline import RunContext

Z95 = 1.959963984540054


def _phase_only(ctx: RunContext) -> bool:
    return ctx.input_names == ["phase"]


def _query_sets(ctx: RunContext) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, X, abscissa) to draw the policy at.

    A phase-only policy is drawn on a dense phase grid; a policy with more
    inputs at the inputs of one demonstration per distinct attribute setting.
    """
    if _phase_only(ctx):
        s = np.linspace(0.0, 1.0, 400)
        return [("", s[:, None], s)]
    out, seen = [], set()
    for d in ctx.dataset:
        key = tuple(sorted((k, str(v)) for k, v in d.attrs.items() if k in ctx.input_names))
        if key in seen:
            continue
        seen.add(key)
        X = np.column_stack([d.column(n, ctx.levels.get(n)) for n in ctx.input_names])
        out.append((", ".join(f"{k}={v}" for k, v in key) or d.name, X, d.phase))
        if len(out) >= 6:
            break
    return out


def _save(fig: Any, ctx: RunContext, name: str) -> str:
    fig.tight_layout()
    if hasattr(ctx, "add_artifact"):
        ctx.add_artifact(name)  # recorded before it is written, so that a later run can remove it
    fig.savefig(ctx.out_dir / name, dpi=ctx.task.report.dpi)
    plt.close(fig)
    return name


def _band_xy(ax: Any, mx: np.ndarray, my: np.ndarray, sx: np.ndarray, sy: np.ndarray, color: str) -> None:
    """95% band of a 2-D path: the union of per-point axis-aligned ellipses (independent outputs)."""
    theta = np.linspace(0, 2 * np.pi, 24)
    for k in range(0, len(mx), max(1, len(mx) // 80)):
        ax.fill(mx[k] + Z95 * sx[k] * np.cos(theta), my[k] + Z95 * sy[k] * np.sin(theta),
                color=color, alpha=0.08, lw=0)


def plot_demonstrations(ctx: RunContext) -> str:
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 1, figsize=(7, 2.4 * len(outputs)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], outputs):
        for d in ctx.dataset:
            ax.plot(d.phase, d[name], lw=1, alpha=0.8, label=d.name)
        ax.set_ylabel(_label(ctx, name))
    axes[-1, 0].set_xlabel("phase s")
    if len(ctx.dataset) <= 10:
        axes[0, 0].legend(fontsize=7, ncol=2)
    axes[0, 0].set_title(f"{ctx.task.name}: {len(ctx.dataset)} demonstrations")
    return _save(fig, ctx, "demonstrations.png")


def _label(ctx: RunContext, name: str) -> str:
    unit = ctx.dataset[0].units.get(name) if ctx.dataset else None
    return f"{name} [{unit}]" if unit else name


def plot_policy(ctx: RunContext) -> str:
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 1, figsize=(7, 2.4 * len(outputs)), sharex=True, squeeze=False)
    for d in ctx.dataset:
        for ax, name in zip(axes[:, 0], outputs):
            ax.plot(d.phase, d[name], color="0.6", lw=0.8, alpha=0.7)
    for i, (label, X, s) in enumerate(_query_sets(ctx)):
        pred = ctx.policy.predict(X)
        color = f"C{i}"
        for j, (ax, name) in enumerate(zip(axes[:, 0], outputs)):
            m, sd = pred.mean[:, j], np.sqrt(np.maximum(pred.var[:, j], 0.0))
            ax.fill_between(s, m - Z95 * sd, m + Z95 * sd, color=color, alpha=0.25, lw=0,
                            label="95% band" if i == 0 and j == 0 else None)
            ax.plot(s, m, color=color, lw=1.8, label=(f"mean ({label})" if label else "mean") if j == 0 else None)
            ax.set_ylabel(_label(ctx, name))
    axes[-1, 0].set_xlabel("phase s")
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(f"{ctx.task.name}: policy mean and 95% band (grey: demonstrations)")
    return _save(fig, ctx, "policy.png")


def plot_path_xy(ctx: RunContext) -> str:
    xo, yo = ctx.task.outputs[:2]
    fig, ax = plt.subplots(figsize=(6, 6))
    for d in ctx.dataset:
        ax.plot(d[xo], d[yo], color="0.55", lw=0.8, alpha=0.8)
    for i, (label, X, _) in enumerate(_query_sets(ctx)):
        pred = ctx.policy.predict(X)
        mx, my = pred.mean[:, 0], pred.mean[:, 1]
        sx, sy = np.sqrt(pred.var[:, 0]), np.sqrt(pred.var[:, 1])
        _band_xy(ax, mx, my, sx, sy, f"C{i}")
        ax.plot(mx, my, color=f"C{i}", lw=2, label=f"policy mean ({label})" if label else "policy mean")
        ax.plot(mx[-1], my[-1], "o", color=f"C{i}")
    ax.set_xlabel(_label(ctx, xo))
    ax.set_ylabel(_label(ctx, yo))
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title(f"{ctx.task.name}: path (grey: demonstrations, shaded: 95%)")
    return _save(fig, ctx, "path_xy.png")


def plot_heldout(ctx: RunContext) -> str | None:
    folds = ctx.cache.get("folds", {}).get("main")
    if not folds or len(ctx.task.outputs) < 2:
        return None
    n = len(folds)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    for ax, (label, f) in zip(axes.ravel(), folds):
        Y, m, v = f["Y"], f["mean"], f["var"]
        ax.plot(Y[:, 0], Y[:, 1], "k", lw=1, label="held out")
        ax.plot(m[:, 0], m[:, 1], "C1", lw=1.5, label="prediction")
        sd = np.sqrt(np.maximum(v[:, :2], 0.0))
        _band_xy(ax, m[:, 0], m[:, 1], sd[:, 0], sd[:, 1], "C1")
        txt = ", ".join(f"{k}={val:.3g}" for k, val in f["scores"].items())
        ax.set_title(f"{label}\n{txt}", fontsize=7)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{ctx.task.name}: held-out demonstrations", fontsize=9)
    return _save(fig, ctx, "heldout.png")


def plot_alignment(ctx: RunContext) -> str | None:
    """Every output before (over each demonstration's own phase) and after temporal alignment."""
    raw = ctx.cache.get("unaligned")
    if raw is None:
        return None
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 2, figsize=(10, 2.3 * len(outputs)), sharex=True, squeeze=False)
    aligned = {d.name: d for d in ctx.dataset}
    if ctx.holdout is not None:
        aligned.update({d.name: d for d in ctx.holdout})
    for i, d in enumerate(raw):
        color = f"C{i % 10}"
        for j, name in enumerate(outputs):
            axes[j, 0].plot(d.phase, d[name], color=color, lw=1)
            if d.name in aligned:
                a = aligned[d.name]
                axes[j, 1].plot(a.phase, a[name], color=color, lw=1, label=d.name if j == 0 else None)
    for j, name in enumerate(outputs):
        axes[j, 0].set_ylabel(_label(ctx, name))
    axes[0, 0].set_title("recorded (phase of each demonstration)", fontsize=9)
    axes[0, 1].set_title(f"aligned ({ctx.task.align.type}) on a common phase", fontsize=9)
    axes[-1, 0].set_xlabel("phase s")
    axes[-1, 1].set_xlabel("common phase s")
    if len(raw) <= 10:
        axes[0, 1].legend(fontsize=6)
    fig.suptitle(f"{ctx.task.name}: temporal alignment", fontsize=10)
    return _save(fig, ctx, "alignment.png")


def plot_online_adaptation(ctx: RunContext) -> list[str]:
    """Per held-out demonstration: adapted predictions and MSPE over phase (thesis fig. 6.29)."""
    from lfdkit.adaptation.online import plot_online_adaptation as _plot

    names = []
    for i, (d, Y, res) in enumerate(ctx.cache.get("online_adaptation", [])):
        fig = _plot(res, Y, names=[_label(ctx, o) for o in ctx.task.outputs])
        fig.suptitle(f"{ctx.task.name}: online adaptation on {d.name}", fontsize=9)
        names.append(_save(fig, ctx, f"online_adaptation_{i}.png"))
    return names


def write_plots(ctx: RunContext) -> list[str]:
    """Write every plot that applies to this task; returns the file names."""
    names = [plot_demonstrations(ctx), plot_policy(ctx)]
    names += plot_online_adaptation(ctx)
    aligned = plot_alignment(ctx)
    if aligned:
        names.append(aligned)
    if len(ctx.task.outputs) == 2:
        names.append(plot_path_xy(ctx))
    held = plot_heldout(ctx)
    if held:
        names.append(held)
    return names
