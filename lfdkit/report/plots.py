"""PNG plots of a run (matplotlib, Agg backend).

- ``demonstrations.png``: every output of every demonstration learnt from over its phase;
- ``policy.png``: the policy mean with a 95% band per output over its phase (or ``t``), with the
  demonstrations behind it; with ``adapt``, the adapted policy and, dashed, the learnt one
  before adaptation, and the via-points as crosses, drawn at the demonstrations' task-variable
  settings and at every via-point's own setting (in the via-point's colour);
- ``path_xy.png`` (tasks with two outputs): the demonstrated paths and the
  policy's mean path with its 95% band (the same adapted / learnt / via-points as policy.png);
- ``heldout.png``: the predictions of every fold's policy against each of its test
  demonstrations, one line per demonstration (leave-one-out folds, the ``train_test`` split and
  every named split of the task's policy), titled with the fold's scores (R² to 3 decimals);
- ``alignment.png`` (tasks with ``align``): the outputs of the demonstrations learnt from before
  and after alignment (held-out demonstrations take no part in it);
- ``online_adaptation_<k>.png`` (protocol ``online_adaptation``): the held-out motion, the
  policy before adaptation (demonstrations only) and after adaptation at a few steps, the
  observations each step conditions on, and the MSPE over the phase.

Every axis is labelled with its quantity and unit, ``name (unit)``: units are the
demonstrations' ``units`` (:class:`~lfdkit.data.demonstration.Demonstration`), the phase is
dimensionless, ``(1)``; a name without a unit has none known. Design matrices are made with the
task's :class:`~lfdkit.inputs.InputSchema`, as in every other stage, so tasks with integer,
categorical and SE(3) inputs are drawn too. At most :data:`MAX_SETTINGS` task-variable settings
(or demonstrations, where an input varies along a demonstration) are drawn in policy.png and
path_xy.png, and at most :data:`MAX_PANELS` folds in heldout.png; a plot that draws fewer than
there are says so in its title (via-point settings are always among those drawn). Titles are
fitted into their panel and the figure before a figure is written (:func:`fit_titles`).

:func:`figures` builds the figures without writing them (tests inspect them); :func:`write_plots`
writes them into the run folder.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from lfdkit.runcontext import RunContext

Z95 = 1.959963984540054
#: at most this many task-variable settings (curves) in policy.png and path_xy.png
MAX_SETTINGS = 6
#: at most this many folds (panels) in heldout.png
MAX_PANELS = 16
#: inputs drawn along the x axis of the plots over the phase, in order of preference
ABSCISSAE = ("phase", "t")


# ----------------------------------------------------------------------------- labels and units

def _demos(ctx: RunContext) -> list[Any]:
    """Every demonstration of the run: as recorded (learnt from), and the held-out ones."""
    data = list(ctx.raw if ctx.raw is not None else (ctx.dataset or []))
    return data + (list(ctx.holdout) if ctx.holdout is not None else [])


def unit_of(ctx: RunContext, name: str) -> str | None:
    """The unit of channel, attribute or ``t`` ``name`` in the demonstrations' ``units``; ``"1"``
    for the phase; ``"a | b"`` where demonstrations disagree; None where none gives one."""
    if name == "phase":
        return "1"
    units = sorted({str(d.units[name]) for d in _demos(ctx) if d.units.get(name)})
    return " | ".join(units) if units else None


def axis_label(ctx: RunContext, name: str, unit: str | None = None) -> str:
    """``"name (unit)"`` (the unit of :func:`unit_of` unless given), or ``name`` with none known."""
    unit = unit if unit is not None else unit_of(ctx, name)
    return f"{name} ({unit})" if unit else name


def format_scores(ctx: RunContext, scores: dict[str, float]) -> str:
    """A fold's scores for a title: R² and coverage to 3 decimals, RMSE with its unit
    (``details.metric_units``), NLPD to 3 decimals."""
    units = ctx.details.get("metric_units", {})
    parts = []
    for name, value in scores.items():
        if name == "r2":
            parts.append(f"R²={value:.3f}")
        elif name == "coverage95":
            parts.append(f"cov95={value:.3f}")
        elif name == "nlpd":
            parts.append(f"NLPD={value:.3f}")
        else:
            unit = units.get(name)
            text = f"{name.upper() if name in ('rmse', 'mse', 'mspe') else name}={value:.3g}"
            if unit and unit.startswith("mixed"):
                text += " (mixed units)"
            elif unit and not unit.startswith("unknown"):
                text += f" {unit}"
            parts.append(text)
    return ", ".join(parts)


def _abscissa(ctx: RunContext, X: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, str]:
    """``(values (n,), label)`` to draw the rows ``X`` (n, D) along: the ``phase`` (or ``t``) input
    column, else ``fallback`` (the demonstration's phase)."""
    names = ctx.schema.column_names()
    for col in ABSCISSAE:
        if col in names:
            return X[:, names.index(col)], axis_label(ctx, col)
    return fallback, "phase of the demonstration (1)"


def _abscissa_column(ctx: RunContext) -> int | None:
    names = ctx.schema.column_names()
    return next((names.index(c) for c in ABSCISSAE if c in names), None)


# ----------------------------------------------------------------------------- what is drawn

def _settings(ctx: RunContext) -> tuple[list[tuple[str, np.ndarray, np.ndarray]], str]:
    """(label, X (n, D), fallback abscissa (n,)) to draw the policy at, and a note saying how many
    of how many are drawn ("" when all are).

    A phase-only policy is drawn on a dense phase grid; a policy with other inputs at the inputs
    of one demonstration per distinct setting of its task variables (attributes), or, where an
    input is read from channels that vary along a demonstration (an SE(3) pose), at the inputs of
    each demonstration. Every via-point's setting (its inputs other than the phase or ``t``) is
    drawn too, so that the policy is shown where it was adapted: a demonstrations' setting that
    holds a via-point is always among those drawn, and a setting no demonstration has is drawn
    on a grid over the phase (:func:`_via_settings`). Rows are encoded with the task's
    :class:`~lfdkit.inputs.InputSchema`.
    """
    if ctx.input_names == ["phase"]:
        s = np.linspace(0.0, 1.0, 400)
        return [("", s[:, None], s)], ""
    schema = ctx.schema
    # the task variables: every design column but those of the phase and t (encoded rows, so
    # that grouping, labels and the drawn inputs all come from the one encoder)
    setting = [j for v, sl in zip(schema.variables, schema.slices().values()) if v.name not in ABSCISSAE
               for j in range(sl.start, sl.stop)]
    rows = {d.name: schema.encode_demonstration(d) for d in ctx.dataset}
    per_demo = any(not np.all(R[:, setting] == R[:1, setting]) for R in rows.values())
    groups: dict[Any, Any] = {}
    for d in ctx.dataset:
        key = d.name if per_demo else tuple(rows[d.name][0, setting].tolist())
        groups.setdefault(key, d)
    keys = list(groups)

    def design(g: int) -> np.ndarray:
        return rows[groups[keys[g]].name]

    col = _abscissa_column(ctx)
    keep = [j for j in range(schema.width) if j != col]
    wanted: set[int] = set()  # demonstrations' settings that hold a via-point
    new: list[tuple[str, np.ndarray]] = []  # via-point settings no demonstration has
    for label, row in _via_settings(ctx):
        hit = [] if per_demo else [g for g in range(len(keys))
                                    if np.all(np.isclose(design(g)[0, keep], row[keep], rtol=1e-9, atol=1e-12))]
        if hit:
            wanted.add(hit[0])
        else:
            new.append((label, row))
    new_shown = new[:MAX_SETTINGS]
    wanted_shown = sorted(wanted)[:max(0, MAX_SETTINGS - len(new_shown))]
    room = max(0, MAX_SETTINGS - len(new_shown) - len(wanted_shown))
    rest = [g for g in range(len(groups)) if g not in wanted][:room]
    chosen = sorted(set(wanted_shown) | set(rest))
    out = []
    for g in chosen:
        key, d = keys[g], groups[keys[g]]
        label = key if per_demo else schema.describe(design(g)[0], skip=ABSCISSAE)
        out.append((label, design(g), d.phase))
    if new_shown and col is not None:
        drawn = [design(g) for g in chosen] or [design(0)]  # via-point settings may fill every slot
        lo = min([float(X[:, col].min()) for X in drawn] + [float(r[col]) for _, r in new_shown])
        hi = max([float(X[:, col].max()) for X in drawn] + [float(r[col]) for _, r in new_shown])
        grid = np.linspace(lo, hi, 200)
        for label, row in new_shown:
            X = np.tile(row, (len(grid), 1))
            X[:, col] = grid
            out.append((f"{label}, via-point" if label else "via-point", X, grid))
    total = len(groups) + len(new)
    note = ""
    if total > len(out):
        what = "demonstrations" if per_demo else "task-variable settings"
        if new:
            what += " (with the via-points')" if not per_demo else " and via-point inputs"
        first = f"the first {len(rest)}" if rest else ""
        n_via, via_shown = len(wanted) + len(new), len(wanted_shown) + len(new_shown)
        via = ("those of the via-points" if via_shown == n_via
               else f"{via_shown} of the {n_via} via-point settings (black crosses: not drawn)") if n_via else ""
        which = " and ".join(t for t in (via, first) if t)
        note = f"{len(out)} of {total} {what} drawn: {which}, named in the legend"
    return out, note


def _via_settings(ctx: RunContext) -> list[tuple[str, np.ndarray]]:
    """(label, encoded input row (D,)) of each distinct setting of the task variables (the inputs
    other than the phase or ``t`` column) that a via-point of the policy is at, in order of first
    appearance; labelled ``name=value`` with level names for categorical inputs. Empty without
    via-points or without a phase/``t`` input to draw along."""
    col = _abscissa_column(ctx)
    if col is None:
        return []
    schema = ctx.schema
    found: dict[tuple[float, ...], tuple[str, np.ndarray]] = {}
    for Xv, _ in via_points(ctx.policy):
        for row in Xv:
            if row.shape != (schema.width,):
                continue
            key = tuple(float(v) for j, v in enumerate(row) if j != col)
            if key in found:
                continue
            along = [v.name for v, sl in zip(schema.variables, schema.slices().values())
                     if sl.start <= col < sl.stop]
            found[key] = (schema.describe(row, skip=along), row)
    return list(found.values())


def _learnt(ctx: RunContext) -> Any:
    """The policy before adaptation (``ctx.cache["learnt_policy"]``), None without ``adapt``."""
    return ctx.cache.get("learnt_policy") if ctx.task.adapt else None


def via_points(policy: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(inputs (M, D), outputs (M, m))`` of every via-point operator in the adaptation chain of
    ``policy`` (outermost first; NaN marks an unconstrained output)."""
    found, p, depth = [], policy, 0
    while p is not None and depth < 64:
        via = getattr(p, "via", None)
        if via is not None and getattr(via, "inputs", None) is not None:
            found.append((np.asarray(via.inputs, dtype=np.float64), np.asarray(via.outputs, dtype=np.float64)))
        p, depth = getattr(p, "base", None), depth + 1
    return found


def _via_color(ctx: RunContext, x: np.ndarray, settings: list[tuple[str, np.ndarray, np.ndarray]]) -> str:
    """The color of the setting whose task variables the via-point input ``x`` (D,) has, else black."""
    col = _abscissa_column(ctx)
    keep = [j for j in range(len(x)) if j != col]
    for i, (_, X, _) in enumerate(settings):
        if not keep or np.any(np.all(np.isclose(X[:, keep], x[keep]), axis=1)):
            return f"C{i}"
    return "k"


def _title(text: str, note: str) -> str:
    return f"{text}\n({note})" if note else text


# ----------------------------------------------------------------------------- figures

def figure_demonstrations(ctx: RunContext) -> Figure:
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 1, figsize=(7, 2.4 * len(outputs)), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], outputs):
        for d in ctx.dataset:
            ax.plot(d.phase, d[name], lw=1, alpha=0.8, label=d.name)
        ax.set_ylabel(axis_label(ctx, name))
    aligned = ctx.task.align is not None
    axes[-1, 0].set_xlabel("common phase after alignment (1)" if aligned else "phase (1)")
    if len(ctx.dataset) <= 10:
        axes[0, 0].legend(fontsize=7, ncol=2)
    axes[0, 0].set_title(f"{ctx.task.name}: {len(ctx.dataset)} demonstrations learnt from"
                         + (" (aligned)" if aligned else ""))
    return fig


def figure_policy(ctx: RunContext) -> Figure:
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 1, figsize=(7, 2.4 * len(outputs)), sharex=True, squeeze=False)
    settings, note = _settings(ctx)
    learnt = _learnt(ctx)
    xlabel = "phase (1)"
    for d in ctx.dataset:
        s, xlabel = _abscissa(ctx, ctx.schema.encode_demonstration(d), d.phase)
        for ax, name in zip(axes[:, 0], outputs):
            ax.plot(s, d[name], color="0.6", lw=0.8, alpha=0.7)
    what = "adapted mean" if learnt is not None else "mean"
    for i, (label, X, fallback) in enumerate(settings):
        s, xlabel = _abscissa(ctx, X, fallback)
        pred = ctx.policy.predict(X)
        before = learnt.predict(X).mean if learnt is not None else None
        color = f"C{i}"
        for j, (ax, name) in enumerate(zip(axes[:, 0], outputs)):
            m, sd = pred.mean[:, j], np.sqrt(np.maximum(pred.var[:, j], 0.0))
            ax.fill_between(s, m - Z95 * sd, m + Z95 * sd, color=color, alpha=0.25, lw=0,
                            label="95% band" if i == 0 and j == 0 else None)
            ax.plot(s, m, color=color, lw=1.8, label=(f"{what} ({label})" if label else what) if j == 0 else None)
            if before is not None:
                ax.plot(s, before[:, j], color=color, lw=1.2, ls="--",
                        label="learnt mean, before adaptation" if i == 0 and j == 0 else None)
            ax.set_ylabel(axis_label(ctx, name))
    col = _abscissa_column(ctx)
    first = True
    for Xv, Yv in via_points(ctx.policy):
        for r in range(len(Xv)):
            if col is None:
                continue
            c = _via_color(ctx, Xv[r], settings)
            for j, ax in enumerate(axes[:, 0]):
                if np.isfinite(Yv[r, j]):
                    ax.plot(Xv[r, col], Yv[r, j], "X", color=c, mec="k", ms=9, zorder=5,
                            label="via-point" if first else None)
                    first = False
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_title(_title(f"{ctx.task.name}: {'adapted ' if learnt is not None else ''}policy mean and "
                                "95% band (grey: demonstrations)", note), fontsize=10)
    return fig


def _band_xy(ax: Any, mx: np.ndarray, my: np.ndarray, sx: np.ndarray, sy: np.ndarray, color: str) -> None:
    """95% band of a 2-D path: the union of per-point axis-aligned ellipses (independent outputs)."""
    theta = np.linspace(0, 2 * np.pi, 24)
    for k in range(0, len(mx), max(1, len(mx) // 80)):
        ax.fill(mx[k] + Z95 * sx[k] * np.cos(theta), my[k] + Z95 * sy[k] * np.sin(theta),
                color=color, alpha=0.08, lw=0)


def figure_path_xy(ctx: RunContext) -> Figure:
    xo, yo = ctx.task.outputs[:2]
    fig, ax = plt.subplots(figsize=(6, 6))
    for d in ctx.dataset:
        ax.plot(d[xo], d[yo], color="0.55", lw=0.8, alpha=0.8)
    settings, note = _settings(ctx)
    learnt = _learnt(ctx)
    what = "adapted mean" if learnt is not None else "policy mean"
    for i, (label, X, _) in enumerate(settings):
        pred = ctx.policy.predict(X)
        mx, my = pred.mean[:, 0], pred.mean[:, 1]
        sx, sy = np.sqrt(np.maximum(pred.var[:, 0], 0.0)), np.sqrt(np.maximum(pred.var[:, 1], 0.0))
        _band_xy(ax, mx, my, sx, sy, f"C{i}")
        ax.plot(mx, my, color=f"C{i}", lw=2, label=f"{what} ({label})" if label else what)
        ax.plot(mx[-1], my[-1], "o", color=f"C{i}")
        if learnt is not None:
            b = learnt.predict(X).mean
            ax.plot(b[:, 0], b[:, 1], color=f"C{i}", lw=1.2, ls="--",
                    label="learnt mean, before adaptation" if i == 0 else None)
    first = True
    for Xv, Yv in via_points(ctx.policy):
        for r in range(len(Xv)):
            if np.all(np.isfinite(Yv[r, :2])):
                ax.plot(Yv[r, 0], Yv[r, 1], "X", color=_via_color(ctx, Xv[r], settings), mec="k", ms=9,
                        zorder=5, label="via-point" if first else None)
                first = False
    ax.set_xlabel(axis_label(ctx, xo))
    ax.set_ylabel(axis_label(ctx, yo))
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7)
    ax.set_title(_title(f"{ctx.task.name}: path (grey: demonstrations, shaded: 95%)", note), fontsize=10)
    return fig


def _heldout_panels(ctx: RunContext) -> list[tuple[str, dict[str, Any]]]:
    """The task policy's folds: the protocol's (leave-one-out, train/test) and the named splits."""
    folds = ctx.cache.get("folds", {})
    panels = list(folds.get("main", []))
    for name in ctx.task.evaluate.splits:
        panels += [(name, f) for _, f in folds.get(name, [])]
    return panels


def _blocks(f: dict[str, Any]) -> list[tuple[str, slice]]:
    """(test demonstration name, its rows) of a fold's test samples."""
    lengths = list(f.get("lengths") or [len(f["Y"])])
    names = list(f.get("names") or [f"test {k}" for k in range(len(lengths))])
    edges = np.cumsum([0, *lengths])
    return [(names[k], slice(int(edges[k]), int(edges[k + 1]))) for k in range(len(lengths))]


def figure_heldout(ctx: RunContext) -> Figure | None:
    panels = _heldout_panels(ctx)
    if not panels:
        return None
    total = len(panels)
    panels = panels[:MAX_PANELS]
    n = len(panels)
    outputs = ctx.task.outputs
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.5 * rows), squeeze=False)
    xlabel = "phase (1)"
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    for ax, (label, f) in zip(axes.ravel(), panels):
        Y, m, v = f["Y"], f["mean"], f["var"]
        sd = np.sqrt(np.maximum(v, 0.0))
        blocks = _blocks(f)
        for k, (_, rows_k) in enumerate(blocks):
            truth = "held out" if k == 0 else None
            pred = "prediction" if k == 0 else None
            if len(outputs) >= 2:
                ax.plot(Y[rows_k, 0], Y[rows_k, 1], "k", lw=1, label=truth)
                ax.plot(m[rows_k, 0], m[rows_k, 1], "C1", lw=1.5, label=pred)
                _band_xy(ax, m[rows_k, 0], m[rows_k, 1], sd[rows_k, 0], sd[rows_k, 1], "C1")
            else:
                s, xlabel = _abscissa(ctx, f["X"][rows_k], np.linspace(0.0, 1.0, rows_k.stop - rows_k.start))
                ax.plot(s, Y[rows_k, 0], "k", lw=1, label=truth)
                ax.plot(s, m[rows_k, 0], "C1", lw=1.5, label=pred)
                ax.fill_between(s, m[rows_k, 0] - Z95 * sd[rows_k, 0], m[rows_k, 0] + Z95 * sd[rows_k, 0],
                                color="C1", alpha=0.2, lw=0)
        if len(outputs) >= 2:
            ax.set_xlabel(axis_label(ctx, outputs[0]), fontsize=7)
            ax.set_ylabel(axis_label(ctx, outputs[1]), fontsize=7)
            ax.set_aspect("equal", adjustable="datalim")
        else:
            ax.set_xlabel(xlabel, fontsize=7)
            ax.set_ylabel(axis_label(ctx, outputs[0]), fontsize=7)
        many = f", {len(blocks)} test demonstrations" if len(blocks) > 1 else ""
        ax.set_title(f"{label}{many}\n{format_scores(ctx, f['scores'])}", fontsize=7)
        ax.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=6)
    note = f" ({n} of {total} folds drawn: the first {n})" if total > n else ""
    title = (f"{ctx.task.name}: test demonstrations (one line each) and the predictions of the policy "
             f"fitted without them{note}")
    fig.suptitle(textwrap.fill(title, width=max(40, int(16 * 3.4 * cols))), fontsize=9)
    return fig


def figure_alignment(ctx: RunContext) -> Figure | None:
    """Every output before (over each demonstration's own phase) and after temporal alignment."""
    raw = ctx.raw if ctx.task.align is not None else None  # the demonstrations before alignment
    if raw is None:
        return None
    outputs = ctx.task.outputs
    fig, axes = plt.subplots(len(outputs), 2, figsize=(10, 2.3 * len(outputs)), sharex=True, squeeze=False)
    aligned = {d.name: d for d in ctx.dataset}  # held-out demonstrations are never aligned
    for i, d in enumerate(raw):
        color = f"C{i % 10}"
        for j, name in enumerate(outputs):
            axes[j, 0].plot(d.phase, d[name], color=color, lw=1)
            if d.name in aligned:
                a = aligned[d.name]
                axes[j, 1].plot(a.phase, a[name], color=color, lw=1, label=d.name if j == 0 else None)
    for j, name in enumerate(outputs):
        axes[j, 0].set_ylabel(axis_label(ctx, name))
        axes[j, 1].set_ylabel(axis_label(ctx, name))
    axes[0, 0].set_title("recorded (phase of each demonstration)", fontsize=9)
    ref = ctx.details.get("alignment", {}).get("reference")
    axes[0, 1].set_title(f"aligned ({ctx.task.align.type}) on a common phase"
                         + (f", reference {ref}" if ref else ""), fontsize=9)
    axes[-1, 0].set_xlabel("phase of the demonstration (1)")
    axes[-1, 1].set_xlabel("common phase (1)")
    if len(raw) <= 10:
        axes[0, 1].legend(fontsize=6)
    fig.suptitle(f"{ctx.task.name}: temporal alignment", fontsize=10)
    return fig


def figure_online_adaptation(ctx: RunContext, d: Any, Y: np.ndarray, res: dict[str, Any]) -> Figure:
    """One held-out demonstration ``d`` (truth ``Y`` (T, m)) of the ``online_adaptation`` protocol
    (thesis fig. 6.29): the policy before adaptation (demonstrations only: mean dashed, 95% band
    grey), after adaptation at a few steps (from the step on), the observations each of those
    steps conditions on (dots), and the MSPE (6.114) over the phase."""
    outputs = ctx.task.outputs
    m = len(outputs)
    s = res["phase"]
    names = ctx.schema.column_names()
    xlabel = axis_label(ctx, names[0]) if names[0] in ABSCISSAE else "phase of the demonstration (1)"
    fig, axes = plt.subplots(m + 1, 1, figsize=(7, 2.2 * (m + 1)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for j, name in enumerate(outputs):
        ax = axes[j]
        mu, sd = res["prior_mean"][:, j], res["prior_sd"][:, j]
        ax.fill_between(s, mu - Z95 * sd, mu + Z95 * sd, color="0.85", lw=0, label="before adaptation: 95% band")
        ax.plot(s, mu, color="0.4", lw=1, ls="--", label="before adaptation: mean")
        ax.plot(s, Y[:, j], "k", lw=1.4, label=f"held out ({d.name})")
        for i, snap in enumerate(res["snapshots"]):
            k, color = snap["k"], f"C{i}"
            mk, sk = snap["mean"][k:, j], snap["sd"][k:, j]
            ax.fill_between(s[k:], mk - Z95 * sk, mk + Z95 * sk, color=color, alpha=0.2, lw=0)
            ax.plot(s[k:], mk, color=color, lw=1.2, label=f"after adaptation at {s[k]:.2f}")
            obs = np.asarray(snap.get("observed", np.arange(k)), dtype=np.int64)
            ax.plot(s[obs], Y[obs, j], ".", color=color, ms=2.5,
                    label=f"observed up to {s[k]:.2f} ({len(obs)} via-points)" if j == 0 else None)
        ax.set_ylabel(axis_label(ctx, name))
    axes[0].legend(fontsize=6, loc="best")
    from lfdkit.metrics import metric_unit

    ax = axes[-1]
    units = [metric_unit("mspe", unit_of(ctx, o)) for o in outputs]
    if len(set(units)) == 1:
        ax.semilogy(s, res["mspe_prior"], color="0.4", ls="--", label="before adaptation")
        ax.semilogy(s, res["mspe_adaptive"], color="C3", label="adaptive")
        ax.set_ylabel(axis_label(ctx, "MSPE", units[0]))
    else:  # outputs in different units: one curve per output, never their mean
        for j, (name, unit) in enumerate(zip(outputs, units)):
            ax.semilogy(s, res["mspe_prior_outputs"][:, j], color=f"C{j}", ls="--", lw=0.9)
            ax.semilogy(s, res["mspe_adaptive_outputs"][:, j], color=f"C{j}", lw=1.2,
                        label=axis_label(ctx, name, unit) + " (dashed: before)")
        ax.set_ylabel("MSPE per output\n(its unit squared)")
    ax.set_xlabel(xlabel)
    ax.legend(fontsize=7)
    fig.suptitle(f"{ctx.task.name}: online adaptation on {d.name} (MSPE, thesis 6.114)", fontsize=9)
    return fig


def figures(ctx: RunContext) -> Iterator[tuple[str, Figure]]:
    """``(file name, figure)`` of every plot that applies to this task, built one at a time; the
    caller saves and closes each (:func:`write_plots`)."""
    yield "demonstrations.png", figure_demonstrations(ctx)
    yield "policy.png", figure_policy(ctx)
    for i, (d, Y, res) in enumerate(ctx.cache.get("online_adaptation", [])):
        yield f"online_adaptation_{i}.png", figure_online_adaptation(ctx, d, Y, res)
    aligned = figure_alignment(ctx)
    if aligned is not None:
        yield "alignment.png", aligned
    if len(ctx.task.outputs) == 2:
        yield "path_xy.png", figure_path_xy(ctx)
    held = figure_heldout(ctx)
    if held is not None:
        yield "heldout.png", held


def _title_texts(fig: Any) -> list[tuple[Any, float]]:
    """(title text artist, the width it may take in pixels) of every non-empty title of ``fig``:
    each axes' title may take its column of the grid (figure width / columns), the
    suptitle the figure's width."""
    out = []
    for ax in fig.axes:
        if ax.axison and ax.title.get_text():
            spec = ax.get_subplotspec()
            cols = spec.get_gridspec().ncols if spec is not None else 1
            out.append((ax.title, fig.bbox.width / cols))
    sup = getattr(fig, "_suptitle", None)
    if sup is not None and sup.get_text():
        out.append((sup, fig.bbox.width))
    return out


def _fits(text: Any, room: float, renderer: Any, fig: Any) -> bool:
    box = text.get_window_extent(renderer)
    return box.width <= room and box.x0 >= fig.bbox.x0 - 0.5 and box.x1 <= fig.bbox.x1 + 0.5


def _rewrap(text: Any, room: float, renderer: Any) -> None:
    """Re-break ``text`` at its ``", "`` and spaces, greedily, into lines at most ``room`` pixels wide."""
    lines: list[str] = []
    for line in text.get_text().split("\n"):
        # break after a comma (never inside "RMSE=0.1 mm"), and at spaces inside a piece that
        # is too wide on its own
        pieces: list[str] = []
        for piece in line.replace(", ", ",\0").split("\0"):
            text.set_text(piece)
            pieces += piece.split(" ") if text.get_window_extent(renderer).width > room else [piece]
        current = ""
        for piece in pieces:
            trial = f"{current} {piece}" if current else piece
            text.set_text(trial)
            if current and text.get_window_extent(renderer).width > room:
                lines.append(current)
                current = piece
            else:
                current = trial
        lines.append(current)
    text.set_text("\n".join(lines))


def fit_titles(fig: Any) -> None:
    """Make every title of ``fig`` fit inside the figure and within 90% of its column
    (:func:`_title_texts`): re-broken into more (narrower) lines where too wide, then a smaller
    font (down to 5 pt) where that is not enough; the layout is redone after each change.
    Plumbing only: called by :func:`_save` before a figure is written."""
    for _ in range(3):
        fig.tight_layout()
        renderer = fig.canvas.get_renderer()
        bad = [(t, room) for t, room in _title_texts(fig) if not _fits(t, room, renderer, fig)]
        if not bad:
            return
        for text, room in bad:
            original = text.get_text()
            for share in (0.9, 0.8, 0.7, 0.6, 0.5):  # narrower lines first, a smaller font last
                text.set_text(original)
                _rewrap(text, share * room, renderer)
                if _fits(text, 0.9 * room, renderer, fig):
                    break
            while not _fits(text, 0.9 * room, renderer, fig) and text.get_fontsize() > 5:
                text.set_fontsize(text.get_fontsize() - 0.5)
    fig.tight_layout()


def _save(fig: Any, ctx: RunContext, name: str) -> str:
    """Write ``fig`` as the run's output ``name`` through the one output API
    (:class:`lfdkit.context.RunOutputs`: registered, written under a temporary name, moved)."""
    fit_titles(fig)
    try:
        with ctx.outputs.file(name) as path:
            fig.savefig(path, dpi=ctx.task.report.dpi, format="png")
    finally:
        plt.close(fig)
    return name


def write_plots(ctx: RunContext) -> list[str]:
    """Write every plot that applies to this task (:func:`figures`); returns the file names."""
    names = []
    built = figures(ctx)
    try:
        for name, fig in built:
            names.append(_save(fig, ctx, name))
    finally:
        built.close()
    return names
