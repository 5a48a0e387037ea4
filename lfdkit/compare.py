"""``lfdkit compare``: one task, several policies, the same protocol; a table people can trust.

    lfdkit compare TASK --policy NAME[=FILE] [--policy ...] [--out DIR] [--seed N]
                   [--execute] [--jobs N] [--executor local|ray]

Each ``--policy`` is one method:

* ``NAME`` the task's own policy type (e.g. ``gp`` for a task whose ``policy:`` is a GP) or
  ``task``: the task's ``policy:`` section as written;
* any other registered policy ``NAME`` (``promp``, ``gmr``, ``kmp``, ...): its defaults;
* ``LABEL=FILE``: the policy mapping in the YAML file ``FILE`` (``{type: kmp, lengthscale: 0.1}``),
  shown as ``LABEL``.

Every method runs the task's whole evaluation (its protocol, folds, splits, seeds and
metrics; the task's seed, or ``--seed``) as one job of the executor (:mod:`lfdkit.executors`).
The robot backend is left out unless ``--execute``. The output folder (default
``runs/<task name>-compare``, an lfdkit run folder) gets:

* ``compare.json``: per method its spec, metrics, timings, per-fold scores or error; the best
  method of every metric; and the paired tests;
* ``compare.md``: the table, the best value of each metric in bold, and each metric's paired
  tests;
* ``compare.png``: every method's mean and 95% band over the phase, fitted on the task's
  learning set, over the demonstrations (held-out ones marked) — tasks whose only input is
  the phase.

**Best and significance.** A metric's best value is the lowest, the highest, or the closest
to its target (the metric's ``goal``: RMSE and NLPD lowest, R2 highest, 95% coverage closest to
0.95). The best method is compared with every other over the folds both ran (the same test
demonstrations) by a two-sided Wilcoxon signed-rank test on the paired fold scores (on the
distance to the target for a target metric), Holm-corrected over the comparisons of that
metric; a difference is significant at corrected p < 0.05. With fewer than 6 common folds no
test can reach that level, and none is reported. A metric a method cannot be scored on (NLPD of
a policy without a variance, e.g. a DMP) is ``n/a`` for it.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.errors import LfdkitError, SpecError

ALPHA = 0.05
#: fewest paired folds for which a two-sided Wilcoxon signed-rank test can reach p < 0.05
MIN_FOLDS = 6


# ------------------------------------------------------------------------------ options
def parse_policy(option: str, task_policy_type: str) -> tuple[str, dict[str, Any] | None]:
    """``--policy`` text -> (label, policy mapping); mapping None: the task's own policy."""
    from lfdkit.registry import get_registry, unknown_type_message

    label, sep, file = option.partition("=")
    label = label.strip()
    if not label or any(c in label for c in "/\\ \t"):
        raise SpecError([f"--policy {option!r}: expected NAME or LABEL=FILE (a name without spaces or slashes)"])
    if sep:
        from lfdkit.spec.yamlsource import load_yaml

        source = load_yaml(Path(file))
        if not isinstance(source.data, dict) or "type" not in source.data:
            raise SpecError([f"--policy {option}: {file} must hold a policy mapping with a 'type' key"])
        return label, dict(source.data)
    if label in ("task", task_policy_type):
        return label, None
    names = get_registry().names("policy")
    if label not in names:
        raise SpecError([f"--policy {label}: {unknown_type_message('policy', label, names)}"])
    return label, {"type": label}


def variant_settings(mapping: dict[str, Any] | None, execute: bool) -> dict[str, Any]:
    """The task-file settings of one method (for :func:`lfdkit.sweep.build_tasks`)."""
    out: dict[str, Any] = {"report.plots": False}
    if mapping is not None:
        out["policy"] = mapping
    if not execute:
        out["execute"] = None
    return out


# ----------------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class CompareJob:
    label: str
    task: Any
    seed: int | None
    grid: int = 200


def run_method(job: CompareJob) -> dict[str, Any]:
    """Run one method's task into a temporary folder; its report and, for a phase-only task,
    the final policy's mean and variance on a phase grid (``curve``); ``{"error": line}`` for an
    lfdkit error. The folder is removed after."""
    from lfdkit.persist import load_policy
    from lfdkit.pipeline import run_task

    tmp = Path(tempfile.mkdtemp(prefix="lfdkit-compare-"))
    try:
        try:
            report = run_task(job.task, out=tmp / "run", seed=job.seed, progress=False)
        except LfdkitError as exc:
            return {"error": (str(exc).strip().splitlines() or [type(exc).__name__])[0]}
        names = [v.name for v in job.task.inputs] or ["phase"]
        if names == ["phase"] and (tmp / "run" / "policy").is_dir():
            policy = load_policy(tmp / "run" / "policy")
            s = np.linspace(0.0, 1.0, job.grid)
            pred = policy.predict(s[:, None])
            report["curve"] = {"phase": s.tolist(), "mean": np.asarray(pred.mean).tolist(),
                               "var": np.asarray(pred.var).tolist(),
                               "predicts_variance": bool(policy.predicts_variance)}
        return report
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------------------ statistics
def metric_goals(names: list[str]) -> dict[str, str | float]:
    """Metric name -> its ``goal`` (``"min"``, ``"max"`` or a target value) from the registry."""
    from lfdkit.registry import get_registry

    reg = get_registry()
    return {n: reg.component("metric", n).goal for n in names}


def loss(values: np.ndarray, goal: str | float) -> np.ndarray:
    """Values turned so that lower is better: as they are, negated, or the distance to a target."""
    if goal == "min":
        return values
    if goal == "max":
        return -values
    return np.abs(values - float(goal))


def fold_scores(report: dict[str, Any], metric: str) -> dict[str, float]:
    """Fold key (``<group>/<test>``) -> the metric on that fold, from ``details.folds``."""
    out: dict[str, float] = {}
    for group, folds in (report.get("details", {}).get("folds") or {}).items():
        for fold in folds:
            value = fold.get(metric)
            if isinstance(value, (int, float)) and math.isfinite(value):
                out[f"{group}/{fold.get('test')}"] = float(value)
    return out


def holm(pvalues: list[float]) -> list[float]:
    """Holm-Bonferroni adjusted p-values (same order)."""
    order = np.argsort(pvalues)
    m = len(pvalues)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * pvalues[i]))
        adjusted[i] = running
    return adjusted.tolist()


def paired_tests(reports: dict[str, dict[str, Any]], metric: str, goal: str | float, best: str
                 ) -> list[dict[str, Any]]:
    """The best method against each other on the folds both ran (Wilcoxon, Holm-corrected)."""
    from scipy.stats import wilcoxon

    base = fold_scores(reports[best], metric)
    rows = []
    for label, report in reports.items():
        if label == best or "error" in report:
            continue
        other = fold_scores(report, metric)
        common = sorted(set(base) & set(other))
        row: dict[str, Any] = {"metric": metric, "best": best, "other": label, "folds": len(common)}
        if not other and (report.get("metrics") or {}).get(metric, 0.0) is None:
            row.update(p=None, note="n/a: the metric is not computed for this method (see its metric_notes)")
        elif len(common) < MIN_FOLDS:
            row.update(p=None, note=f"{len(common)} common fold(s): fewer than {MIN_FOLDS}, no test")
        else:
            a = loss(np.array([base[k] for k in common]), goal)
            b = loss(np.array([other[k] for k in common]), goal)
            if np.all(a == b):
                row.update(p=1.0, note="identical fold scores")
            else:
                row["p"] = float(wilcoxon(a, b, zero_method="zsplit").pvalue)
            row["median_difference"] = float(np.median(b - a))
        rows.append(row)
    tested = [r for r in rows if r["p"] is not None]
    for r, p in zip(tested, holm([r["p"] for r in tested])):
        r["p_holm"] = p
        r["significant"] = bool(p < ALPHA)
    return rows


def best_methods(results: dict[str, dict[str, Any]], metrics: list[str], goals: dict[str, str | float]
                 ) -> dict[str, str]:
    """Metric -> label of the method with the best value (ties: the first given)."""
    best: dict[str, str] = {}
    for metric in metrics:
        scored = [(float(loss(np.array([r["metrics"][metric]]), goals[metric])[0]), label)
                  for label, r in results.items()
                  if "error" not in r and isinstance(r.get("metrics", {}).get(metric), (int, float))]
        if scored:
            best[metric] = min(scored, key=lambda t: t[0])[1]
    return best


# ------------------------------------------------------------------------------ outputs
def _fmt(value: Any) -> str:
    if isinstance(value, (int, float)) and math.isfinite(value):
        return f"{value:.4g}"
    return "n/a"


def markdown(task: str, labels: list[str], results: dict[str, dict[str, Any]], metrics: list[str],
             best: dict[str, str], tests: dict[str, list[dict[str, Any]]]) -> str:
    timing_keys = ("learn", "evaluate")
    lines = [f"# Comparison: {task}", "",
             "| method | " + " | ".join(metrics) + " | fit + evaluate (s) |",
             "|---|" + "---|" * len(metrics) + "---|"]
    for label in labels:
        r = results[label]
        if "error" in r:
            lines.append(f"| {label} | " + " | ".join("—" for _ in metrics) + f" | failed: {r['error']} |")
            continue
        cells = []
        for m in metrics:
            text = _fmt(r["metrics"].get(m))
            cells.append(f"**{text}**" if best.get(m) == label else text)
        t = sum(float(r.get("timings_s", {}).get(k, 0.0)) for k in timing_keys)
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {t:.1f} |")
    lines += ["", f"Bold: the best value of each metric. Paired tests: two-sided Wilcoxon signed-rank over "
              f"the folds, the best method against each other, Holm-corrected; significant at p < {ALPHA}.", ""]
    for metric, rows in tests.items():
        for row in rows:
            if row["p"] is None:
                lines.append(f"- {metric}: {row['best']} vs {row['other']}: {row['note']}")
            else:
                verdict = "significant" if row["significant"] else "not significant"
                lines.append(f"- {metric}: {row['best']} vs {row['other']} over {row['folds']} folds: "
                             f"p = {row['p_holm']:.3g} (Holm), {verdict}")
    return "\n".join(lines) + "\n"


def plot_curves(path: Path, task: Any, demos: list[Any], holdout: set[str], labels: list[str],
                results: dict[str, dict[str, Any]]) -> bool:
    """Overlay every method's mean and 95% band over the phase; False if there is nothing to draw."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = {k: results[k]["curve"] for k in labels if "curve" in results[k]}
    if not curves:
        return False
    outputs = list(task.outputs)
    fig, axes = plt.subplots(len(outputs), 1, figsize=(8, 2.8 * len(outputs)), squeeze=False, sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, (ax, name) in enumerate(zip(axes[:, 0], outputs)):
        for d in demos:
            if name in d.channels:
                t = d.t
                s = (t - t[0]) / (t[-1] - t[0])
                held = d.name in holdout
                ax.plot(s, d[name], color="k" if held else "0.6", lw=1.2 if held else 0.7,
                        ls="--" if held else "-", alpha=0.9 if held else 0.6)
        for k, (label, c) in enumerate(curves.items()):
            s = np.asarray(c["phase"])
            mean = np.asarray(c["mean"])[:, j]
            colour = colours[k % len(colours)]
            ax.plot(s, mean, color=colour, lw=1.6, label=label)
            if c["predicts_variance"]:
                sd = np.sqrt(np.asarray(c["var"])[:, j])
                ax.fill_between(s, mean - 1.96 * sd, mean + 1.96 * sd, color=colour, alpha=0.15)
        unit = ""
        ax.set_ylabel(name + unit)
    axes[0, 0].legend(loc="best", fontsize=8, ncol=min(4, len(curves)))
    axes[-1, 0].set_xlabel("phase")
    axes[0, 0].set_title(f"{task.name}: mean and 95% band of each method (fitted on the learning set); "
                         "grey: demonstrations" + (", dashed: held out" if holdout else ""), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


# ------------------------------------------------------------------------------ the command
def run_compare(task_path: Path, options: list[str], out: Path | None = None, seed: int | None = None,
                execute: bool = False, executor: Any = None, progress: bool = True) -> tuple[Path, dict[str, Any]]:
    """Validate every method's task, run them and write ``compare.json``, ``compare.md`` and
    ``compare.png`` into ``out``; returns the folder and the ``compare.json`` content."""
    from lfdkit.executors import SerialExecutor
    from lfdkit.report.progress import StageProgress
    from lfdkit.runfolder import RunFolder
    from lfdkit.spec.validate import load_task_file
    from lfdkit.sweep import build_tasks

    if len(options) < 2:
        raise SpecError(["lfdkit compare: give at least two --policy options"])
    base = load_task_file(task_path)
    methods = [parse_policy(o, base.policy.type) for o in options]
    labels = [label for label, _ in methods]
    if len(set(labels)) != len(labels):
        raise SpecError([f"--policy: a method is named twice ({', '.join(labels)}); use LABEL=FILE to rename"])
    tasks = build_tasks(task_path, [variant_settings(m, execute) for _, m in methods])
    metrics = list(base.evaluate.metrics)
    if base.evaluate.protocol == "none" or not metrics:
        raise SpecError([f"{task_path}: the task has no evaluation (evaluate.protocol and evaluate.metrics) "
                         "to compare the methods on"])
    goals = metric_goals(metrics)
    out = out if out is not None else Path("runs") / f"{base.name}-compare"
    executor = executor if executor is not None else SerialExecutor()
    bar = StageProgress(progress)
    folder = RunFolder(out, task=f"comparison of {base.name}")
    executor.start()
    with folder.session():
        folder.prepare()
        bar.note(f"{len(methods)} methods on {task_path}: {', '.join(labels)}")
        jobs = [CompareJob(label, task, seed) for label, task in zip(labels, tasks)]
        reports = list(bar.track(executor.map(run_method, jobs), "compare", total=len(jobs)))
        results = dict(zip(labels, reports))
        best = best_methods(results, metrics, goals)
        tests = {m: paired_tests(results, m, goals[m], b) for m, b in best.items()}
        summary = {
            "task": base.name, "task_file": str(task_path),
            "seed": seed if seed is not None else base.seed,
            "protocol": base.evaluate.protocol, "metrics": metrics,
            "goals": goals, "best": best, "tests": tests,
            "methods": [{"label": label, "policy": (m if m is not None else base.policy.to_mapping()),
                         "error": results[label].get("error"),
                         "metrics": results[label].get("metrics", {}),
                         "metric_notes": results[label].get("details", {}).get("metric_notes", {}),
                         "timings_s": results[label].get("timings_s", {}),
                         "folds": results[label].get("details", {}).get("folds", {})}
                        for label, m in methods],
        }
        with folder.output_file("compare.json") as path:
            path.write_text(json.dumps(summary, indent=2, allow_nan=False, default=float) + "\n", encoding="utf-8")
        with folder.output_file("compare.md") as path:
            path.write_text(markdown(base.name, labels, results, metrics, best, tests), encoding="utf-8")
        demos, holdout = _demonstrations(base, reports)
        if any("curve" in r for r in reports):
            with folder.output_file("compare.png") as path:
                plot_curves(path, base, demos, holdout, labels, results)
    return out, summary


def _demonstrations(task: Any, reports: list[dict[str, Any]]) -> tuple[list[Any], set[str]]:
    """The task's demonstrations (as recorded) and, unless every one is held out in turn
    (leave-one-out), the names of the test demonstrations of its folds."""
    source = task.demonstrations.build()
    demos = list(source.load(rng=np.random.default_rng(task.seed), base_dir=task.base_dir))
    held: set[str] = set()
    if task.evaluate.protocol != "leave_one_out":
        for r in reports:
            for folds in (r.get("details", {}).get("folds") or {}).values():
                held.update(str(f.get("test")) for f in folds if f.get("test") is not None)
    return demos, held


def configure(parser: argparse.ArgumentParser) -> None:
    from lfdkit.executors import add_arguments

    parser.add_argument("task", type=Path, help="task file (YAML)")
    parser.add_argument("--policy", dest="policies", action="append", default=[], metavar="NAME[=FILE]",
                        help="a method: a policy type (its defaults), the task's own policy type or 'task', or "
                             "LABEL=FILE with a policy mapping; give at least two")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<task name>-compare)")
    parser.add_argument("--seed", type=int, default=None, help="seed of every method (default: the task's)")
    parser.add_argument("--execute", action="store_true", help="also run the task's robot backend for every method")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from lfdkit.executors import from_args

    if args.seed is not None and args.seed < 0:
        raise SpecError([f"--seed: expected a whole number >= 0, got {args.seed}"])
    executor = from_args(args)
    try:
        out, summary = run_compare(args.task, args.policies, args.out, args.seed, args.execute, executor,
                                   not args.quiet)
    finally:
        executor.close()
    print((out / "compare.md").read_text(encoding="utf-8"))
    failed = [m for m in summary["methods"] if m["error"]]
    for m in failed:
        print(f"lfdkit compare: {m['label']} failed: {m['error']}", file=sys.stderr)
    print(f"wrote {out / 'compare.json'}, {out / 'compare.md'}" +
          (f", {out / 'compare.png'}" if (out / "compare.png").exists() else ""))
    return 1 if failed else 0
