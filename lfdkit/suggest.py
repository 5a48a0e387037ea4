"""``lfdkit suggest``: rank candidate settings of a task variable by how much a demonstration
there would reduce the policy's predictive variance (active learning from demonstration).

    lfdkit suggest TASK --variable NAME --candidates V1,V2,... [--region V1,V2,...]
                   [--at OTHER=VALUE ...] [--samples K] [--grid G] [--out DIR]

The task's policy is fitted on all of the task's demonstrations (its alignment and settings; no
evaluation, adaptation or robot run). For each candidate value of ``NAME`` (a real, integer or
categorical input of the task), a demonstration there is modelled as ``K`` samples evenly
spread over the phase (default: the task's ``resample``, else 50) at that value (and the
``--at`` values of any other input), with the policy's own noise at those inputs. Its score is
the expected integrated variance reduction over the region of interest: ``G`` phases (default
50) at each ``--region`` value of ``NAME`` (default: every candidate), computed exactly from
the GP posterior (:mod:`lfdkit.active.variance`). The output folder (default
``runs/<task name>-suggest``, an lfdkit run folder) gets ``suggest.json``, ``suggest.csv``,
``suggest.md`` (the ranking) and ``suggest.png`` (a bar per candidate: its score, the best
highlighted). It refuses an existing folder that holds files lfdkit did not write (unless
``--allow-existing``, which keeps them and still never replaces one), and replaces a previous
suggestion's outputs only once the new ranking is computed. See docs/active-learning.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.errors import DataError, SpecError

#: most rows of one joint prediction (region phases x region values + candidate samples): its
#: (m, n, n) float64 covariance is 8 m n^2 bytes (~0.6 GB for 3 outputs at 5000)
MAX_JOINT_ROWS = 5000


def _values(text: str, var: Any, where: str) -> list[Any]:
    """Comma-separated values of the input ``var`` (numbers for real/integer, level names)."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise SpecError([f"{where}: no values given"])
    if var.type == "categorical":
        levels = list(var.levels or ())
        bad = [t for t in items if t not in levels]
        if bad:
            raise SpecError([f"{where}: {', '.join(map(repr, bad))} {'is not a level' if len(bad) == 1 else 'are not levels'} "
                             f"of {var.name!r} (its levels: {', '.join(levels)})"])
        if len(set(items)) != len(items):
            raise SpecError([f"{where}: a value is given twice"])
        return items
    out: list[Any] = []
    for t in items:
        try:
            value = float(t)
        except ValueError:
            raise SpecError([f"{where}: {t!r} is not a number ({var.name!r} is {var.type})"]) from None
        if not np.isfinite(value):
            raise SpecError([f"{where}: {t!r} is not finite"])
        if var.type == "integer":
            if not value.is_integer():
                raise SpecError([f"{where}: {t!r} is not a whole number ({var.name!r} is an integer input)"])
            value = int(value)
        out.append(value)
    if len(set(map(str, out))) != len(out):
        raise SpecError([f"{where}: a value is given twice"])
    return out


def _learnt_policy(task_path: Path, seed: int | None) -> tuple[Any, Any, Path]:
    """The task and its policy fitted on all demonstrations (temporary run; the folder is
    returned so that the caller removes it)."""
    from lfdkit.persist import load_policy
    from lfdkit.pipeline import run_task
    from lfdkit.sweep import build_tasks

    (task,) = build_tasks(task_path, [{"evaluate": {"protocol": "none"}, "execute": None, "adapt": [],
                                       "report.plots": False, "report.html": False}])
    tmp = Path(tempfile.mkdtemp(prefix="lfdkit-suggest-"))
    try:
        run_task(task, out=tmp / "run", seed=seed, progress=False)
        return task, load_policy(tmp / "run" / "policy"), tmp
    except BaseException:  # the caller removes it only on success
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def rank(policy: Any, variable: str, candidates: list[Any], region: list[Any], at: dict[str, Any],
         samples: int, grid: int) -> list[dict[str, Any]]:
    """Score every candidate (sorted best first); each row: value, score, per-output current and
    expected reduction of the mean variance over the region."""
    from lfdkit.active.variance import integrated_variance_reduction

    schema = policy.input_schema
    if schema is None:
        raise DataError("the saved policy has no input schema; suggest needs named inputs")
    phase = np.linspace(0.0, 1.0, grid)
    region_rows = {variable: np.repeat(np.asarray(region, dtype=object), grid),
                   "phase": np.tile(phase, len(region))}
    for name, value in at.items():
        region_rows[name] = [value] * len(region_rows["phase"])
    XR = schema.encode({k: list(v) for k, v in region_rows.items()})
    rows = []
    obs_phase = np.linspace(0.0, 1.0, samples)
    for value in candidates:
        cand = {variable: [value] * samples, "phase": obs_phase, **{k: [v] * samples for k, v in at.items()}}
        XC = schema.encode(cand)
        pred = policy.predict(np.vstack([XR, XC]), full_cov=True)
        if pred.latent_cov is None:
            raise DataError(f"{type(policy).__name__} gives no joint covariance, which the variance reduction needs")
        red = integrated_variance_reduction(np.asarray(pred.latent_cov), np.asarray(pred.noise_var), len(XR))
        rows.append({"value": value, "score": red.score, "current": red.current.tolist(),
                     "reduction": red.reduction.tolist()})
    rows.sort(key=lambda r: -r["score"])
    for k, r in enumerate(rows, 1):
        r["rank"] = k
    return rows


def _plot(path: Path, variable: str, rows: list[dict[str, Any]], outputs: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ordered = sorted(rows, key=lambda r: (str(type(r["value"])), r["value"]))
    labels = [str(r["value"]) for r in ordered]
    fig, ax = plt.subplots(figsize=(max(5, 0.6 * len(rows) + 2), 3.4))
    ax.bar(labels, [100 * r["score"] for r in ordered], color=["C1" if r["rank"] == 1 else "C0" for r in ordered])
    ax.set_xlabel(variable)
    ax.set_ylabel("expected variance reduction (%)")
    ax.set_title(f"next demonstration: {variable} = {rows[0]['value']} (highest expected reduction of the "
                 f"integrated variance of {', '.join(outputs)})", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_suggest(task_path: Path, variable: str, candidates_text: str, region_text: str | None,
                at_texts: list[str], samples: int | None, grid: int, out: Path | None,
                seed: int | None, allow_existing: bool = False) -> tuple[Path, list[dict[str, Any]]]:
    from lfdkit.runfolder import RunFolder
    from lfdkit.spec.validate import load_task_file

    base = load_task_file(task_path)
    inputs = {v.name: v for v in base.inputs}
    if variable not in inputs or inputs[variable].type == "se3":
        usable = [n for n, v in inputs.items() if n != "phase" and v.type != "se3"]
        raise SpecError([f"--variable {variable}: not a real, integer or categorical input of the task "
                         f"(its inputs: {', '.join(usable) or 'none but the phase'})"])
    if variable == "phase":
        raise SpecError(["--variable phase: a demonstration covers every phase; choose a task variable"])
    if "phase" not in inputs:
        raise SpecError([f"{task_path}: suggest needs a 'phase' input (a demonstration is a trajectory over it)"])
    candidates = _values(candidates_text, inputs[variable], "--candidates")
    region = _values(region_text, inputs[variable], "--region") if region_text else candidates
    at: dict[str, Any] = {}
    for text in at_texts:
        name, sep, value = text.partition("=")
        if not sep or name not in inputs or name in ("phase", variable):
            raise SpecError([f"--at {text!r}: expected OTHER=VALUE for another task input"])
        given = _values(value, inputs[name], f"--at {name}")
        if len(given) != 1:
            raise SpecError([f"--at {text!r}: one value of {name!r} (the demonstrations are ranked at one setting of it)"])
        if name in at:
            raise SpecError([f"--at {name}: given twice"])
        at[name] = given[0]
    others = [n for n, v in inputs.items() if n not in ("phase", variable) and n not in at]
    if others:
        raise SpecError([f"--at: give a value of every other task input ({', '.join(others)})"])
    samples = samples if samples is not None else (base.resample or 50)
    if samples < 2 or grid < 2:
        raise SpecError(["--samples and --grid must be at least 2"])
    rows = len(region) * grid + samples
    if rows > MAX_JOINT_ROWS:
        raise SpecError([f"--region x --grid + --samples: {rows} joint prediction rows (more than "
                         f"{MAX_JOINT_ROWS}, whose covariance would not fit in memory); give fewer"])
    out = out if out is not None else Path("runs") / f"{base.name}-suggest"
    folder = RunFolder(out, task=f"suggestions for {base.name}", allow_existing=allow_existing)
    with folder.session():  # refuses a folder lfdkit must not write into before any work
        task, policy, tmp = _learnt_policy(task_path, seed)
        try:
            rows = rank(policy, variable, candidates, region, at, samples, grid)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        folder.prepare()  # only now are a previous suggestion's outputs replaced
        outputs = list(task.outputs)
        summary = {"task": base.name, "variable": variable, "candidates": candidates, "region": region, "at": at,
                   "samples_per_demonstration": samples, "region_phases": grid, "outputs": outputs,
                   "score": "expected reduction of the integrated predictive variance (fraction, mean over outputs)",
                   "ranking": rows}
        with folder.output_file("suggest.json") as path:
            path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        with folder.output_file("suggest.csv") as path:
            with open(path, "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(["rank", variable, "score"] + [f"current_var[{o}]" for o in outputs]
                           + [f"reduction[{o}]" for o in outputs])
                for r in rows:
                    w.writerow([r["rank"], r["value"], r["score"], *r["current"], *r["reduction"]])
        lines = [f"# Next demonstration for {base.name}: {variable}", "",
                 f"| rank | {variable} | expected variance reduction |", "|---|---|---|"]
        lines += [f"| {r['rank']} | {r['value']} | {100 * r['score']:.1f}% |" for r in rows]
        with folder.output_file("suggest.md") as path:
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        with folder.output_file("suggest.png") as path:
            _plot(path, variable, rows, outputs)
    return out, rows


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("task", type=Path, help="task file (YAML)")
    parser.add_argument("--variable", required=True, help="the task input a new demonstration would vary")
    parser.add_argument("--candidates", required=True, metavar="V1,V2,...", help="values to rank")
    parser.add_argument("--region", default=None, metavar="V1,V2,...",
                        help="values of the variable where the variance counts (default: the candidates)")
    parser.add_argument("--at", action="append", default=[], metavar="OTHER=VALUE",
                        help="the value of another task input (every other input but the phase needs one)")
    parser.add_argument("--samples", type=int, default=None, help="samples of a new demonstration "
                        "(default: the task's resample, else 50)")
    parser.add_argument("--grid", type=int, default=50, help="phases of the region per value (default 50)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default runs/<task>-suggest)")
    parser.add_argument("--seed", type=int, default=None, help="override the task's seed")
    parser.add_argument("--allow-existing", action="store_true",
                        help="write into an existing folder that holds other files (they are kept)")


def run(args: argparse.Namespace) -> int:
    out, rows = run_suggest(args.task, args.variable, args.candidates, args.region, args.at, args.samples,
                            args.grid, args.out, args.seed, args.allow_existing)
    print((out / "suggest.md").read_text(encoding="utf-8"))
    print(f"wrote {out / 'suggest.json'}, {out / 'suggest.csv'}, {out / 'suggest.md'}, {out / 'suggest.png'}")
    return 0
