"""Run plots (lfdkit.report.plots): one line per test demonstration, labelled axes with units,
R² to 3 decimals, via-points and the policy before/after adaptation, a note when not every
task-variable setting is drawn, and SE(3) inputs end to end with plots on."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.colors import same_color

import lfdkit
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.report import plots

UNITS = {"t": "s", "x": "mm", "y": "mm"}


def _write_demos(folder: Path, n: int, attrs: Any = None, samples: int = 40) -> None:
    folder.mkdir()
    rng = np.random.default_rng(0)
    for k in range(n):
        t = np.linspace(0.0, 2.0, samples)
        s = t / t[-1]
        a = attrs(k) if attrs else {}
        h = float(a.get("height", 1.0))
        x = h * np.sin(np.pi * s) + 0.01 * rng.standard_normal(samples)
        y = np.cos(np.pi * s) + 0.1 * k + 0.01 * rng.standard_normal(samples)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"x": x, "y": y}, attrs={"k": k, **a}, units=UNITS),
                  folder / f"d{k}.npz")


def _task(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text("name: plotted\ndemonstrations: {type: files, paths: [\"demos/*.npz\"]}\n" + body)
    return path


POLICY = """\
policy: {type: gp, kernel: {type: se, lengthscale: 0.2, variance: 1.0}, noise: 0.001, optimize: false}
"""


@pytest.fixture
def captured(monkeypatch) -> dict[str, Any]:
    """The figures the run's report stage builds, by file name (the seam :func:`plots.figures`)."""
    got: dict[str, Any] = {}
    original = plots.figures

    def spy(ctx):
        for name, fig in original(ctx):
            got[name] = fig
            yield name, fig

    monkeypatch.setattr(plots, "figures", spy)
    return got


def _drawn_axes(fig: Any) -> list[Any]:
    return [ax for ax in fig.axes if ax.axison and (ax.lines or ax.collections)]


def _check_labels(figs: dict[str, Any]) -> None:
    for name, fig in figs.items():
        axes = _drawn_axes(fig)
        assert axes, name
        for ax in axes:
            assert ax.get_ylabel().strip(), (name, ax.get_title())
        # shared x axes label the bottom one only: every column of panels has an x label
        assert any(ax.get_xlabel().strip() for ax in axes), name
        for ax in axes:
            assert "unknown" not in ax.get_xlabel() + ax.get_ylabel(), name


def test_train_test_heldout_draws_one_line_per_test_demonstration(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 6)
    task = _task(tmp_path, "outputs: [x, y]\n" + POLICY + """\
evaluate: {protocol: train_test, test: [d0, d2, d4], metrics: [r2, rmse, nlpd]}
""")
    report = lfdkit.run(task, out=tmp_path / "out", progress=False)
    assert "heldout.png" in report["artifacts"] and (tmp_path / "out" / "heldout.png").is_file()
    ax = _drawn_axes(captured["heldout.png"])[0]
    truth = [line for line in ax.lines if same_color(line.get_color(), "k")]
    assert len(truth) == 3  # one per test demonstration, not one joining all three
    for line, k in zip(truth, (0, 2, 4)):
        assert len(line.get_xdata()) == 40 and line.get_xdata()[0] == pytest.approx(np.sin(0.0), abs=0.05)
    title = ax.get_title()
    r2 = report["metrics"]["r2"]
    assert f"R²={r2:.3f}" in title and re.search(r"R²=-?\d+\.\d{3}(,|$)", title)
    assert "RMSE=" in title and " mm" in title and "3 test demonstrations" in title
    assert ax.get_xlabel() == "x (mm)" and ax.get_ylabel() == "y (mm)"
    assert _drawn_axes(captured["policy.png"])[-1].get_xlabel() == "phase (1)"
    _check_labels(captured)


def test_leave_one_out_and_named_splits_have_a_panel_each(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 4, attrs=lambda k: {"side": "left" if k < 2 else "right"})
    task = _task(tmp_path, "outputs: [x]\n" + POLICY + """\
evaluate:
  protocol: leave_one_out
  metrics: [r2]
  splits: {across: {train: {side: [left]}, test: {side: [right]}}}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    axes = _drawn_axes(captured["heldout.png"])
    assert [ax.get_title().split("\n")[0] for ax in axes] == ["d0", "d1", "d2", "d3",
                                                             "across, 2 test demonstrations"]
    assert len([line for line in axes[-1].lines if same_color(line.get_color(), "k")]) == 2
    assert axes[0].get_xlabel() == "phase (1)" and axes[0].get_ylabel() == "x (mm)"
    _check_labels(captured)


def test_via_points_and_the_policy_before_and_after_adaptation_are_drawn(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 4)
    task = _task(tmp_path, "outputs: [x, y]\n" + POLICY + """\
adapt:
  - type: via_points
    points:
      - {input: 0.5, output: [1.6, null]}
      - {input: 1.0, output: [0.4, 0.2]}
evaluate: {protocol: none}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    x_ax, y_ax = _drawn_axes(captured["policy.png"])
    marks = [(float(line.get_xdata()[0]), float(line.get_ydata()[0])) for line in x_ax.lines
             if line.get_marker() == "X"]
    assert marks == [(0.5, 1.6), (1.0, 0.4)]
    assert [(float(line.get_xdata()[0]), float(line.get_ydata()[0])) for line in y_ax.lines
            if line.get_marker() == "X"] == [(1.0, 0.2)]  # the free output is not marked
    labels = [line.get_label() for line in x_ax.lines]
    assert "learnt mean, before adaptation" in labels and "adapted mean" in labels
    before = next(line for line in x_ax.lines if line.get_label() == "learnt mean, before adaptation")
    after = next(line for line in x_ax.lines if line.get_label() == "adapted mean")
    s = np.asarray(after.get_xdata())
    at = int(np.argmin(abs(s - 0.5)))
    assert abs(after.get_ydata()[at] - 1.6) < abs(before.get_ydata()[at] - 1.6)  # moved to the via-point
    path = _drawn_axes(captured["path_xy.png"])[0]
    assert [(line.get_xdata()[0], line.get_ydata()[0]) for line in path.lines if line.get_marker() == "X"] \
        == [(0.4, 0.2)]
    _check_labels(captured)


def test_a_note_says_which_task_variable_settings_are_drawn(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 8, attrs=lambda k: {"height": 1.0 + 0.1 * k})
    task = _task(tmp_path, """\
inputs: [{name: phase}, {name: height}]
outputs: [x, y]
policy: {type: gp, kernel: {type: se, lengthscale: [0.2, 0.3], variance: 1.0}, noise: 0.001, optimize: false}
evaluate: {protocol: none}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    for name in ("policy.png", "path_xy.png"):
        ax = _drawn_axes(captured[name])[0]
        assert "6 of 8 task-variable settings drawn" in ax.get_title()
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert sum("height=" in t for t in legend) == 6
    _check_labels(captured)


def test_online_adaptation_marks_the_observations(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 4)
    task = _task(tmp_path, "outputs: [x, y]\n" + POLICY + """\
evaluate: {protocol: online_adaptation, holdout: {k: [3]}, options: {step: 10}}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    fig = captured["online_adaptation_0.png"]
    ax = fig.axes[0]
    observed = [line for line in ax.lines if line.get_marker() == "."]
    assert observed and all(len(line.get_xdata()) in (10, 20, 30) for line in observed)
    labels = [line.get_label() for line in ax.lines]
    assert "before adaptation: mean" in labels and any(lab.startswith("after adaptation at") for lab in labels)
    assert fig.axes[-1].get_ylabel() == "MSPE (mm^2)" and fig.axes[-1].get_xlabel() == "phase (1)"
    _check_labels(captured)


def test_an_se3_input_task_runs_end_to_end_with_plots(tmp_path: Path, captured) -> None:
    """Formerly failed at the report stage: "no channel or attr 'pose'"."""
    from lfdkit.lie import random_rotations

    rng = np.random.default_rng(0)
    folder = tmp_path / "demos"
    folder.mkdir()
    for k in range(3):
        rv = random_rotations(15, rng) * 0.3
        tr = rng.uniform(-0.2, 0.2, (15, 3))
        chans = {f"pose{sfx}": col for sfx, col in zip(("_rx", "_ry", "_rz", "_x", "_y", "_z"),
                                                       np.column_stack([rv, tr]).T)}
        y = np.cos(np.linalg.norm(rv, axis=1)) + tr[:, 0]
        write_npz(Demonstration(name=f"p{k}", t=np.arange(15.0), channels={**chans, "y": y}, units={"y": "m"}),
                  folder / f"p{k}.npz")
    task = _task(tmp_path, """\
inputs: [{name: phase}, {name: pose, type: se3}]
outputs: [y]
policy: {type: gp, kernel: {type: se3, lengthscale: 0.2, active_dims: [pose]}, optimize: false}
evaluate: {protocol: leave_one_out, metrics: [r2]}
""")
    report = lfdkit.run(task, out=tmp_path / "out", progress=False)
    assert {"policy.png", "heldout.png", "demonstrations.png"} <= set(report["artifacts"])
    legend = [t.get_text() for t in _drawn_axes(captured["policy.png"])[0].get_legend().get_texts()]
    assert [t for t in legend if t.startswith("mean")] == ["mean (p0)", "mean (p1)", "mean (p2)"]
    assert _drawn_axes(captured["heldout.png"])[0].get_ylabel() == "y (m)"
    _check_labels(captured)


def test_axis_labels_use_the_demonstrations_units() -> None:
    class Ctx:
        raw = [Demonstration(name="a", t=np.arange(3.0), channels={"x": np.zeros(3)}, units={"x": "m", "t": "s"}),
               Demonstration(name="b", t=np.arange(3.0), channels={"x": np.zeros(3)}, units={"x": "mm"})]
        holdout = None
        dataset = None
        details = {"metric_units": {"rmse": "m", "nlpd": "nats (density per m)"}}

    ctx: Any = Ctx()
    assert plots.axis_label(ctx, "t") == "t (s)"
    assert plots.axis_label(ctx, "phase") == "phase (1)"
    assert plots.axis_label(ctx, "x") == "x (m | mm)"  # the demonstrations disagree: both are shown
    assert plots.axis_label(ctx, "z") == "z"
    text = plots.format_scores(ctx, {"r2": 0.99962, "rmse": 0.01234, "nlpd": -2.5, "coverage95": 1.0})
    assert text == "R²=1.000, RMSE=0.0123 m, NLPD=-2.500, cov95=1.000"


def test_the_report_records_units_for_lfdkit_plot(tmp_path: Path, monkeypatch) -> None:
    """``lfdkit plot`` reads ``units`` from report.json; the run never wrote them, so its axes had none."""
    from matplotlib.figure import Figure

    from lfdkit.report.policy_plot import plot_saved_policy

    _write_demos(tmp_path / "demos", 3)
    task = _task(tmp_path, "outputs: [x, y]\n" + POLICY + "evaluate: {protocol: none}\nreport: {plots: false}\n")
    report = lfdkit.run(task, out=tmp_path / "out", progress=False)
    assert report["units"] == {"x": "mm", "y": "mm", "t": "s"}
    saved: list[Figure] = []
    original = Figure.savefig

    def keep(self: Figure, *args: Any, **kwargs: Any) -> None:
        saved.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    plot_saved_policy(tmp_path / "out" / "policy", {}, tmp_path / "p.png")
    assert [ax.get_ylabel() for ax in saved[0].axes] == ["x (mm)", "y (mm)"]


def test_the_policy_is_drawn_at_a_via_points_task_variable_setting(tmp_path: Path, captured) -> None:
    """A via-point at a height no demonstration has was drawn as a cross with no curve through it."""
    _write_demos(tmp_path / "demos", 4, attrs=lambda k: {"height": 1.0 + 0.1 * k})
    task = _task(tmp_path, """\
inputs: [{name: phase}, {name: height}]
outputs: [x, y]
policy: {type: gp, kernel: {type: se, lengthscale: [0.2, 0.3], variance: 1.0}, noise: 0.001, optimize: false}
adapt:
  - type: via_points
    points:
      - {input: [0.5, 1.05], output: [2.0, null]}
evaluate: {protocol: none}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    x_ax = _drawn_axes(captured["policy.png"])[0]
    after = [line for line in x_ax.lines if line.get_label() == "adapted mean (height=1.05, via-point)"]
    assert len(after) == 1
    color = after[0].get_color()
    before = [line for line in x_ax.lines if line.get_linestyle() == "--" and same_color(line.get_color(), color)]
    assert len(before) == 1  # the policy before adaptation at the same setting, dashed
    s = np.asarray(after[0].get_xdata())
    at = int(np.argmin(abs(s - 0.5)))
    assert abs(after[0].get_ydata()[at] - 2.0) < 0.05  # passes near the via-point after adaptation
    assert abs(before[0].get_ydata()[at] - 2.0) > 0.5
    mark = next(line for line in x_ax.lines if line.get_marker() == "X")
    assert same_color(mark.get_color(), color)  # the via-point in its setting's colour
    assert "of" not in x_ax.get_title()  # 5 of 5 settings drawn: no note
    path = _drawn_axes(captured["path_xy.png"])[0]
    assert any(line.get_label() == "adapted mean (height=1.05, via-point)" for line in path.lines)
    _check_labels(captured)


def test_a_via_point_setting_counts_in_the_note_and_is_always_drawn(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 8, attrs=lambda k: {"height": 1.0 + 0.1 * k})
    task = _task(tmp_path, """\
inputs: [{name: phase}, {name: height}]
outputs: [x, y]
policy: {type: gp, kernel: {type: se, lengthscale: [0.2, 0.3], variance: 1.0}, noise: 0.001, optimize: false}
adapt:
  - type: via_points
    points:
      - {input: [0.5, 1.7], output: [2.0, null]}
      - {input: [0.3, 1.05], output: [1.0, null]}
evaluate: {protocol: none}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    ax = _drawn_axes(captured["policy.png"])[0]
    assert "6 of 9 task-variable settings" in " ".join(ax.get_title().split())
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "adapted mean (height=1.7)" in legend  # the 8th demonstrations' setting, holding a via-point
    assert "adapted mean (height=1.05, via-point)" in legend
    assert sum("height=" in t for t in legend) == 6


def _title_overflow(fig: Any) -> list[str]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()  # the figure was saved and closed
    texts = [ax.title for ax in fig.axes] + [t for t in fig.texts] + \
        ([fig._suptitle] if getattr(fig, "_suptitle", None) is not None else [])
    bad = []
    for text in texts:
        if text.get_text():
            box = text.get_window_extent(renderer)
            if box.x0 < fig.bbox.x0 - 0.5 or box.x1 > fig.bbox.x1 + 0.5:
                bad.append(text.get_text())
    return bad


def test_heldout_titles_fit_inside_the_figure(tmp_path: Path, captured) -> None:
    """The scores of the right-most panels ran off the figure (``cov95=`` cut off)."""
    _write_demos(tmp_path / "demos", 4)
    task = _task(tmp_path, "outputs: [x, y]\n" + POLICY + """\
evaluate: {protocol: leave_one_out, metrics: [r2, rmse, mse, nlpd, coverage95]}
""")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    fig = captured["heldout.png"]
    assert _title_overflow(fig) == []
    for ax in _drawn_axes(fig):
        assert "cov95=" in ax.get_title() and "R²=" in ax.get_title()
    for name in ("policy.png", "path_xy.png", "demonstrations.png"):
        assert _title_overflow(captured[name]) == [], name


def test_more_via_point_settings_than_are_drawn_are_counted(tmp_path: Path, captured) -> None:
    _write_demos(tmp_path / "demos", 3, attrs=lambda k: {"height": 1.0 + 0.1 * k})
    points = "\n".join(f"      - {{input: [0.5, {1.05 + 0.1 * i:.2f}], output: [2.0, null]}}" for i in range(7))
    task = _task(tmp_path, """\
inputs: [{name: phase}, {name: height}]
outputs: [x, y]
policy: {type: gp, kernel: {type: se, lengthscale: [0.2, 0.3], variance: 1.0}, noise: 0.001, optimize: false}
adapt:
  - type: via_points
    points:
""" + points + "\nevaluate: {protocol: none}\n")
    lfdkit.run(task, out=tmp_path / "out", progress=False)
    ax = _drawn_axes(captured["policy.png"])[0]
    title = " ".join(ax.get_title().split())
    assert "6 of 10 task-variable settings" in title and "6 of the 7 via-point settings" in title
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [t for t in legend if "height=" in t] == [f"adapted mean (height={1.05 + 0.1 * i:.4g}, via-point)"
                                                     for i in range(6)]
    crosses = [line for line in ax.lines if line.get_marker() == "X"]
    assert sum(same_color(line.get_color(), "k") for line in crosses) == 1  # the one not drawn
    assert _title_overflow(captured["policy.png"]) == []
