"""``lfdkit sweep``: run a task file over the product of settings and write one table.

    lfdkit sweep TASK --set KEY=V1,V2 [--set KEY=V1,V2 ...] [--file SWEEP.yaml] [--metric NAME]
                 [--out DIR] [--seed N] [--jobs N] [--executor local|ray] [--ray-address ADDR]

``KEY`` is a dotted path into the task file (``policy.kernel.lengthscale``,
``evaluate.test_fraction``, ``demonstrations.shapes``; a whole number indexes a list:
``adapt.0.variance``); each value is read as YAML (``0.1``, ``true``, ``[GShape, Angle]``,
``'0.5'`` for a string), values separated by commas outside brackets and quotes. A sweep file
holds the same as a mapping::

    set:
      policy.kernel.lengthscale: [0.1, 0.3]
      evaluate.test_fraction: [0.2, 0.4]
    metric: rmse            # optional

Every combination (the product of the values, the last key varying fastest) is validated like
a task file before anything runs; all problems are reported at once, one line each, naming the
combination. Each combination then runs as one job of the executor (``--jobs``,
``--executor``: :mod:`lfdkit.executors`): the whole pipeline, at the task's seed (or
``--seed``) for every combination, so that they differ only in the settings swept; plots of the
single runs are not made (``report.plots`` is off unless swept). A combination that fails with
an lfdkit error (e.g. a Cholesky that fails at a tiny lengthscale) is a row with its error; the
others still run, and the exit status is then 1.

The output folder (default ``runs/<task name>-sweep``) is an lfdkit run folder
(:mod:`lfdkit.runfolder`: nothing there that lfdkit did not write is replaced or deleted) with
``sweep.csv`` (one row per combination: the settings, then every scalar metric),
``sweep.json`` (the same with each combination's full metrics, timings and error) and
``sweep.png`` (the chosen ``--metric``, default the first of the task's ``evaluate.metrics``,
against the setting when one numeric key is swept, else one bar per combination).
"""

from __future__ import annotations

import argparse
import copy
import csv
import itertools
import json
import math
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from lfdkit.errors import LfdkitError, SpecError

#: At most this many combinations in one sweep (a typo such as 20 values of 5 keys is refused).
MAX_COMBINATIONS = 10_000
#: The protocols whose metric names are ``[<variant>.][<split>.]<metric>[\\[<output>\\]]`` of
#: ``evaluate.metrics``: ``--metric`` is checked against them before anything runs.
FOLD_PROTOCOLS = ("leave_one_out", "train_test")


# ---------------------------------------------------------------------------------------------
# settings


def split_values(text: str) -> list[str]:
    """``"0.1,[a, b],'x,y'"`` -> ``["0.1", "[a, b]", "'x,y'"]``: commas outside brackets, braces
    and quotes separate values."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def _yaml_value(text: str, where: str) -> Any:
    import yaml

    try:
        value = yaml.safe_load(text) if text else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem", None) or type(exc).__name__
        raise SpecError([f"{where}: {text!r} is not a YAML value ({mark})"]) from None
    if isinstance(value, str) and _FLOAT.fullmatch(text):  # YAML 1.1 reads 1e-2 as a string
        return float(text)
    return value


#: a plain (unquoted) number such as ``1e-2`` or ``.5``
_FLOAT = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def parse_set(option: str) -> tuple[str, list[Any]]:
    """One ``--set KEY=V1,V2`` -> (``KEY``, values)."""
    key, sep, values = option.partition("=")
    key = key.strip()
    if not sep or not key:
        raise SpecError([f"--set {option!r}: expected KEY=VALUE[,VALUE...], e.g. policy.kernel.lengthscale=0.1,0.3"])
    _check_key(key, f"--set {key}")
    texts = split_values(values)
    if any(t == "" for t in texts):
        raise SpecError([f"--set {key}: an empty value in {values!r} (write '' for an empty string)"])
    return key, [_yaml_value(t, f"--set {key}") for t in texts]


def _check_key(key: str, where: str) -> None:
    if any(part == "" for part in key.split(".")):
        raise SpecError([f"{where}: {key!r} is not a dotted key such as policy.kernel.lengthscale"])


def load_sweep_file(path: Path) -> tuple[dict[str, list[Any]], str | None]:
    """``set`` (key -> values) and the optional ``metric`` of a sweep file."""
    from lfdkit.spec.yamlsource import load_yaml

    data = load_yaml(path).data
    if not isinstance(data, dict) or not isinstance(data.get("set"), dict) or not data["set"]:
        raise SpecError([f"{path}: a sweep file is a mapping with 'set: {{KEY: [VALUE, ...], ...}}' "
                         "(and optionally 'metric: NAME')"])
    unknown = sorted(set(map(str, data)) - {"set", "metric"})
    if unknown:
        raise SpecError([f"{path}: unknown key(s) {', '.join(unknown)} (a sweep file has 'set' and 'metric')"])
    settings: dict[str, list[Any]] = {}
    for key, values in data["set"].items():
        key = str(key)
        _check_key(key, f"{path}: set.{key}")
        if not isinstance(values, list) or not values:
            raise SpecError([f"{path}: set.{key}: expected a non-empty list of values, got {values!r}"])
        settings[key] = values
    metric = data.get("metric")
    if metric is not None and not isinstance(metric, str):
        raise SpecError([f"{path}: metric: expected a metric name, got {metric!r}"])
    return settings, metric


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` of the task mapping ``data`` to ``value`` (in place); missing
    mappings on the way are created, a whole number indexes an existing list."""
    parts = key.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        nxt = _child(node, part, key, depth)
        if nxt is None:
            nxt = {}
            node[part] = nxt
        node = nxt
    last = parts[-1]
    if isinstance(node, list):
        node[_index(node, last, key)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise SpecError([f"{key}: {'.'.join(parts[:-1])} is {node!r}, not a mapping or a list"])


def _child(node: Any, part: str, key: str, depth: int) -> Any:
    where = ".".join(key.split(".")[:depth]) or "the task file"
    if isinstance(node, dict):
        return node.get(part)
    if isinstance(node, list):
        return node[_index(node, part, key)]
    raise SpecError([f"{key}: {where} is {node!r}, not a mapping or a list"])


def _index(node: list[Any], part: str, key: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise SpecError([f"{key}: {part!r} is not an index of a list of {len(node)} item(s)"])
    return int(part)


def combinations(settings: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """The product of the values, in the order of the keys (the last varying fastest)."""
    count = math.prod(len(v) for v in settings.values())
    if count > MAX_COMBINATIONS:
        raise SpecError([f"--set: {count} combinations ({' x '.join(str(len(v)) for v in settings.values())}); "
                         f"a sweep runs at most {MAX_COMBINATIONS}"])
    return [dict(zip(settings, values)) for values in itertools.product(*settings.values())]


def _label(combo: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in combo.items())


def build_tasks(path: Path, combos: list[dict[str, Any]]) -> list[Any]:
    """The validated task of every combination (the task file at ``path`` with the combination's
    settings); a :class:`SpecError` with every problem of every combination otherwise."""
    from pydantic import ValidationError

    from lfdkit.spec.task import TaskSpec
    from lfdkit.spec.validate import format_errors, load_task_file

    base = load_task_file(path)  # the file itself first: its problems at their lines
    raw = base._source.data
    tasks, problems = [], []
    for k, combo in enumerate(combos):
        where = f"{path}: sweep combination {k} ({_label(combo)})"
        data = copy.deepcopy(raw)
        try:
            for key, value in combo.items():
                set_dotted(data, key, value)
        except SpecError as exc:
            problems += [f"{where}: {p}" for p in exc.problems]
            continue
        if "report.plots" not in combo:  # the single runs' plots are not kept
            report = data.get("report")
            data["report"] = {**(report if isinstance(report, dict) else {}), "plots": False}
        try:
            task = TaskSpec.model_validate(data)
        except ValidationError as exc:
            problems += [f"{where}: {line}" for line in format_errors(exc, data)]
            continue
        task._source_path = base._source_path  # relative data paths: the task file's folder
        found = task.check()
        problems += [f"{where}: {'.'.join(map(str, loc))}: {msg}" for loc, msg in found]
        tasks.append(task)
    if problems:
        raise SpecError(problems)
    return tasks


def check_metric(metric: str, tasks: list[Any]) -> None:
    """Refuse a ``--metric`` that a fold protocol's run would not report, before anything runs."""
    base = metric.split("[", 1)[0].rsplit(".", 1)[-1]
    for task in tasks:
        ev = task.evaluate
        if ev.protocol in FOLD_PROTOCOLS and base not in ev.metrics:
            raise SpecError([f"--metric {metric}: {base!r} is not one of the task's evaluate.metrics "
                             f"({', '.join(ev.metrics)})"])
        if ev.protocol == "none":
            raise SpecError([f"--metric {metric}: the task has no evaluation (evaluate.protocol: none)"])


# ---------------------------------------------------------------------------------------------
# jobs


@dataclass(frozen=True)
class SweepJob:
    """One combination: its validated task and the seed every combination runs at."""

    index: int
    task: Any
    seed: int | None


def run_combination(job: SweepJob) -> dict[str, Any]:
    """Run the combination's task into a temporary folder of the worker and return its report
    (``{"error": line}`` for an lfdkit error); the folder, made here, is removed after."""
    from lfdkit.pipeline import run_task

    tmp = Path(tempfile.mkdtemp(prefix="lfdkit-sweep-"))
    try:
        return run_task(job.task, out=tmp / "run", seed=job.seed, progress=False)
    except LfdkitError as exc:
        return {"error": (str(exc).strip().splitlines() or [type(exc).__name__])[0]}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ---------------------------------------------------------------------------------------------
# table


def _scalar(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def table_rows(combos: list[dict[str, Any]], reports: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """CSV header and rows: ``index``, the swept keys, ``error``, then every scalar metric (in
    the order first met)."""
    keys = list(combos[0]) if combos else []
    metrics: dict[str, None] = {}
    for rep in reports:
        metrics.update((m, None) for m, v in rep.get("metrics", {}).items() if _scalar(v) or v is None)
    header = ["index", *keys, "error", *metrics]
    rows = []
    for k, (combo, rep) in enumerate(zip(combos, reports)):
        values = rep.get("metrics", {})
        rows.append([k, *(json.dumps(combo[key]) if not isinstance(combo[key], (int, float, str)) else combo[key]
                          for key in keys), rep.get("error", ""), *(values.get(m, "") for m in metrics)])
    return header, rows


def plot_metric(path: Path, metric: str, combos: list[dict[str, Any]], reports: list[dict[str, Any]],
                dpi: int = 110) -> bool:
    """``metric`` of every combination that has it; False (nothing written) when none has."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = [(combo, rep["metrics"][metric]) for combo, rep in zip(combos, reports)
              if _scalar(rep.get("metrics", {}).get(metric))]
    if not points:
        return False
    keys = list(combos[0])
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    if len(keys) == 1 and all(_scalar(c[keys[0]]) for c, _ in points):
        xs = [float(c[keys[0]]) for c, _ in points]
        ax.plot(xs, [v for _, v in points], "o-")
        if min(xs) > 0 and max(xs) / min(xs) >= 100:
            ax.set_xscale("log")
        ax.set_xlabel(keys[0])
        ax.set_ylabel(metric)
    else:
        labels = [_label(c) for c, _ in points]
        ax.barh(range(len(points)), [v for _, v in points])
        ax.set_yticks(range(len(points)), labels, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlabel(metric)
        fig.set_size_inches(7.5, max(2.5, 0.3 * len(points) + 1.2))
    ax.set_title(f"sweep: {metric}")
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format="png")
    plt.close(fig)
    return True


# ---------------------------------------------------------------------------------------------
# command


def run_sweep(task_path: Path, settings: dict[str, list[Any]], metric: str | None = None,
              out: Path | None = None, seed: int | None = None, executor: Any = None,
              progress: bool = True) -> tuple[Path, list[dict[str, Any]]]:
    """Validate every combination, run them on ``executor`` (serial without one) and write the
    table into ``out``; returns the folder and the rows of ``sweep.json``."""
    from lfdkit.executors import SerialExecutor
    from lfdkit.report.progress import StageProgress
    from lfdkit.runfolder import RunFolder

    combos = combinations(settings)
    tasks = build_tasks(task_path, combos)
    name = tasks[0].name
    metric = metric or (tasks[0].evaluate.metrics[0] if tasks[0].evaluate.metrics else None)
    if metric is None:
        raise SpecError(["--metric: the task names no evaluate.metrics; give --metric NAME"])
    check_metric(metric, tasks)
    out = out if out is not None else Path("runs") / f"{name}-sweep"
    executor = executor if executor is not None else SerialExecutor()
    bar = StageProgress(progress)
    folder = RunFolder(out, task=f"sweep of {name}")
    executor.start()  # the workers start while the folder is prepared
    with folder.session():
        folder.prepare()
        jobs = [SweepJob(k, task, seed) for k, task in enumerate(tasks)]
        bar.note(f"{len(jobs)} combination(s) of {task_path}" +
                 (f" on {executor.workers} workers" if executor.workers > 1 else ""))
        reports = list(bar.track(executor.map(run_combination, jobs), "sweep", total=len(jobs)))
        header, rows = table_rows(combos, reports)
        with folder.output_file("sweep.csv") as path:
            with open(path, "w", newline="", encoding="utf-8") as fh:
                writer = csv.writer(fh)
                writer.writerow(header)
                writer.writerows(rows)
        records = [{"index": k, "settings": combo, "error": rep.get("error"),
                    "metrics": rep.get("metrics", {}), "timings_s": rep.get("timings_s", {})}
                   for k, (combo, rep) in enumerate(zip(combos, reports))]
        summary = {"task": name, "task_file": str(task_path), "keys": list(settings), "metric": metric,
                   "seed": seed if seed is not None else tasks[0].seed, "combinations": records}
        with folder.output_file("sweep.json") as path:
            path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        with folder.output_file("sweep.png") as path:  # nothing is moved into place without a plot
            if not plot_metric(path, metric, combos, reports):
                raise LfdkitError(f"--metric {metric}: no combination reported it (see sweep.csv for the "
                                  "metrics there are)")
    return out, records


def configure(parser: argparse.ArgumentParser) -> None:
    from lfdkit.executors import add_arguments

    parser.add_argument("task", type=Path, help="task file (YAML)")
    parser.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=V1,V2",
                        help="a dotted task-file key and its values (YAML, comma-separated); repeat for more keys")
    parser.add_argument("--file", type=Path, default=None, metavar="SWEEP.yaml",
                        help="a sweep file: 'set: {KEY: [V1, V2], ...}' and optionally 'metric: NAME'")
    parser.add_argument("--metric", default=None, help="metric of the plot (default: the first of evaluate.metrics)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<task name>-sweep)")
    parser.add_argument("--seed", type=int, default=None, help="seed of every combination (default: the task's)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from lfdkit.executors import from_args

    if args.seed is not None and args.seed < 0:
        raise SpecError([f"--seed: expected a whole number >= 0, got {args.seed}"])
    settings: dict[str, list[Any]] = {}
    metric = args.metric
    if args.file is not None:
        settings, file_metric = load_sweep_file(args.file)
        metric = metric or file_metric
    for option in args.settings:
        key, values = parse_set(option)
        if key in settings:
            raise SpecError([f"--set {key}: the key is given twice (in --set or --file)"])
        settings[key] = values
    if not settings:
        raise SpecError(["lfdkit sweep: nothing to sweep; give --set KEY=V1,V2 or --file SWEEP.yaml"])
    from lfdkit.cli import _set_threads

    _set_threads(getattr(args, "threads", None))  # --threads / $LFDKIT_THREADS (default 1), as lfdkit run
    executor = from_args(args)
    try:
        out, records = run_sweep(args.task, settings, metric, args.out, args.seed, executor, not args.quiet)
    finally:
        executor.close()
    failed = [r for r in records if r["error"]]
    for r in failed:
        print(f"lfdkit sweep: combination {r['index']} ({_label(r['settings'])}) failed: {r['error']}",
              file=sys.stderr)
    print(f"wrote {out / 'sweep.csv'}, {out / 'sweep.json'}, {out / 'sweep.png'}")
    return 1 if failed else 0
