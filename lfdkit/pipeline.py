"""The pipeline: acquire -> align -> learn -> adapt -> execute -> evaluate -> report.

Plumbing only: each stage calls components through their protocols
(``interface.load``, ``aligner.align``, ``policy.fit/predict/save``,
``adaptation.apply``, ``backend.execute``) and the evaluation protocols of
:mod:`lfdkit.evaluation`. No output is written before the demonstrations have
been loaded and checked (a rerun only removes its folder's old ``report.json`` and marks the
folder as running), and everything is written into ``out`` only.

The output folder is a :class:`lfdkit.runfolder.RunFolder`: checked before any work, locked
(one run at a time), its previous ``report.json`` removed at the start; once the data are
checked, the previous run's recorded outputs (and nothing else) are removed and every output is
written under a temporary name, recorded in the marker (:data:`RUN_MARKER`) and moved into
place; ``report.json`` is written last. See :mod:`lfdkit.runfolder` for the rules.
"""

from __future__ import annotations

import json
import math
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from lfdkit import __version__, attribution
from lfdkit.contracts import DescribedAlignment
from lfdkit.data.demonstration import Dataset
from lfdkit.data.orientation import recorded_outputs, with_tangent_units
from lfdkit.errors import DataError, LfdkitError
from lfdkit.persist import save_policy  # also imported from here by older code
from lfdkit.report.progress import StageProgress
from lfdkit.runcontext import RunContext  # the run's state and services (also imported from here)
from lfdkit.runfolder import RUN_MARKER, RunFolder  # noqa: F401  (RUN_MARKER: also imported from here)
from lfdkit.spec.task import TaskSpec


#: every call into a component's code runs inside it (one line naming stage, kind, type and
#: package for whatever escapes it; see :mod:`lfdkit.attribution`)
component_errors = attribution.component_errors


def run_task(task: TaskSpec, out: str | Path | None = None, seed: int | None = None,
             progress: bool = True, allow_existing: bool = False,
             folder: RunFolder | None = None, executor: Any = None) -> dict[str, Any]:
    """Run every stage the task asks for and return the report (also written to ``out/report.json``).

    ``out`` (default ``runs/<task name>``) must be new, empty or an lfdkit run folder;
    ``allow_existing`` lets lfdkit write beside files it did not make (it never deletes or replaces
    them). The folder is locked for the run; see :mod:`lfdkit.runfolder`. ``folder``: the
    :class:`RunFolder` of ``out`` when the caller claimed it already (the CLI does so before
    validating the task file, so that an early failure leaves no earlier report behind).
    ``executor``: where the evaluation's folds run (:func:`lfdkit.executors.make_executor`; the
    caller closes it), the same results as without one."""
    out_dir = Path(out) if out is not None else Path("runs") / task.name
    seed = task.seed if seed is None else seed
    bad_seed = isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
    if bad_seed and folder is None:
        raise LfdkitError(f"seed: expected a whole number >= 0, got {seed!r}")
    if folder is None:
        folder = RunFolder(out_dir, task.name, allow_existing=allow_existing)
    folder.task = task.name
    with folder.session():  # checks (and, rerunning, lock + remove report.json); closed with the outcome
        if bad_seed:  # a claimed folder is closed as failed
            raise LfdkitError(f"seed: expected a whole number >= 0, got {seed!r}")
        ctx = RunContext(task=task, out_dir=out_dir, rng=np.random.default_rng(seed),
                         progress=StageProgress(progress), seed=int(seed), executor=executor)
        if executor is not None:  # workers start (import, plugins) while the data load and the policy fits
            executor.start()
        _acquire(ctx)
        _split_holdout(ctx)  # before alignment: held-out demonstrations take no part in it
        _align(ctx)
        _prepare_out(ctx, folder)
        _learn(ctx)
        _adapt(ctx)
        _execute(ctx)
        _evaluate(ctx)
        return _report(ctx)


def _prepare_out(ctx: RunContext, folder: RunFolder) -> None:
    """Create or reuse the output folder once the demonstrations are checked: lock and mark it,
    remove the previous run's recorded outputs (:meth:`RunFolder.prepare`). From here on
    ``ctx.artifacts`` is the folder's list (read it; outputs are added through
    :attr:`RunContext.outputs`, which registers each name before it is written)."""
    folder.prepare()
    ctx.folder = folder
    ctx.artifacts = folder.artifacts


def _acquire(ctx: RunContext) -> None:
    spec = ctx.task.demonstrations
    with ctx.progress.stage("acquire", f"demonstrations from '{spec.type}'"):
        with component_errors("acquire", "interface", spec.type):
            source = spec.build()
            demos = source.load(rng=ctx.rng, base_dir=ctx.task.base_dir)  # lfdkit.contracts.Interface
        data = demos if isinstance(demos, Dataset) else Dataset(demos)
        if len(data) == 0:
            raise DataError(f"demonstrations ({spec.type}): no demonstrations were loaded")
        for d in data:
            d.validate()
        data = with_tangent_units(data, ctx.task.orientation_outputs)
        recorded = recorded_outputs(ctx.task.outputs, ctx.task.orientation_outputs)  # quaternions, not tangents
        lacking = [(d, ctx.schema.missing_columns(d, recorded)) for d in data]
        lacking = [(d, problems) for d, problems in lacking if problems]
        if lacking:
            d, problems = lacking[0]
            others = f"; {len(lacking) - 1} more demonstration(s) lack columns too" if len(lacking) > 1 else ""
            raise DataError(
                f"demonstration {d.name!r} lacks what the task needs: {'; '.join(problems)} "
                f"(channels: {', '.join(sorted(d.channels))}; attrs: {', '.join(sorted(d.attrs)) or '-'}){others}"
            )
        ctx.dataset = data
        ctx.progress.note(f"{len(data)} demonstrations, {data.n_samples} samples")


def _align(ctx: RunContext) -> None:
    """Align the demonstrations learnt from (not the held-out ones); evaluation protocols refit
    the alignment on each fold's training part (:meth:`RunContext.align`)."""
    ctx.raw = ctx.dataset
    if ctx.task.align is None:
        return
    with ctx.progress.stage("align", f"'{ctx.task.align.type}'"):
        ctx.dataset, ctx.alignment = ctx.align(ctx.dataset)
        info = ctx.alignment.info() if isinstance(ctx.alignment, DescribedAlignment) else {}
        ctx.details["alignment"] = {"type": ctx.task.align.type, "fitted_on": "the demonstrations learnt from",
                                    **_jsonable(info)}
        if info.get("reference") is not None:
            ctx.progress.note(f"reference: {info['reference']}")


def _split_holdout(ctx: RunContext) -> None:
    selector = ctx.task.evaluate.holdout
    if not selector:
        return
    from lfdkit.evaluation import matches

    held = ctx.dataset.filter(lambda d: matches(d, selector))
    if len(held) == 0:
        raise DataError(f"evaluate.holdout: no demonstration matches {selector}")
    if len(held) == len(ctx.dataset):
        raise DataError(f"evaluate.holdout: every demonstration matches {selector}; none is left to learn from")
    ctx.holdout = held
    ctx.dataset = ctx.dataset.filter(lambda d: not matches(d, selector))
    ctx.progress.note(f"{len(ctx.dataset)} demonstrations to learn from, {len(held)} held out")


def _learn(ctx: RunContext) -> None:
    with ctx.progress.stage("learn", f"policy '{ctx.task.policy.type}'"):
        ctx.policy = ctx.fit_policy(ctx.dataset)
        frame = getattr(ctx.policy, "orientation_frame", None)
        if frame is not None:  # the demonstrations learnt from, with the tangent channels it learnt (plots)
            ctx.dataset = frame.apply(ctx.dataset)
        info = getattr(ctx.policy, "fit_info", None)
        if info:
            ctx.details["fit"] = _jsonable(info)
        with ctx.output_dir("policy") as path, component_errors("learn", "policy", ctx.task.policy.type):
            save_policy(ctx.policy, path)  # moved into place once complete
            if frame is not None:
                frame.save(path)  # policy/orientation.json (docs/orientation.md)


def _adapt(ctx: RunContext) -> None:
    if not ctx.task.adapt:
        return
    with ctx.progress.stage("adapt", f"{len(ctx.task.adapt)} operator(s)"):
        ctx.cache["learnt_policy"] = ctx.policy  # the plots draw it beside the adapted one
        for spec in ctx.task.adapt:
            with component_errors("adapt", "adaptation", spec.type):
                op = spec.build()
                ctx.policy = op.apply(policy=ctx.policy, context=ctx)  # lfdkit.contracts.Adaptation
        # the policy that execute/evaluate use; OUT/policy/ stays the learnt one
        ctx.details["adapt"] = {"operators": [spec.type for spec in ctx.task.adapt]}
        last = ctx.task.adapt[-1].type  # the operator whose policy this is (contracts.Adaptation: it saves)
        with component_errors("adapt", "adaptation", last), ctx.output_dir("policy_adapted") as path:
            save_policy(ctx.policy, path)
        ctx.details["adapt"]["policy"] = "policy_adapted/"
        ctx.progress.note("adapted policy saved to policy_adapted/")


def _execute(ctx: RunContext) -> None:
    if ctx.task.execute is None:
        return
    with ctx.progress.stage("execute", f"on '{ctx.task.execute.type}'"):
        with component_errors("execute", "backend", ctx.task.execute.type):
            backend = ctx.task.execute.build()
            metrics = backend.execute(ctx.policy, ctx.execution_context())  # narrow, typed
        ctx.metrics.update(metrics or {})


def _evaluate(ctx: RunContext) -> None:
    from lfdkit.registry import get_registry

    protocol = ctx.task.evaluate.protocol
    if protocol == "none":
        return
    runner = get_registry().component("protocol", protocol)
    with ctx.progress.stage("evaluate", protocol), component_errors("evaluate", "protocol", protocol):
        runner.run(ctx)


def _report(ctx: RunContext) -> dict[str, Any]:
    with ctx.progress.stage("report"):
        if ctx.task.report.plots:
            from lfdkit.report.plots import write_plots

            with _plot_errors():
                write_plots(ctx)  # each plot is recorded as it is written (ctx.output_file)
        report = {
            "task": ctx.task.name,
            "lfdkit_version": __version__,
            "seed": ctx.seed,
            "inputs": ctx.input_names,
            "outputs": list(ctx.task.outputs),
            "units": _units(ctx),
            "n_demonstrations": len(ctx.dataset),
            "n_holdout": len(ctx.holdout) if ctx.holdout is not None else 0,
            "metrics": _jsonable(ctx.metrics),
            "timings_s": {},
            "details": _jsonable(ctx.details),
            "artifacts": sorted(set(ctx.artifacts)),
        }
    report["timings_s"] = {k: round(v, 4) for k, v in ctx.progress.timings.items()}
    if ctx.folder is None:
        raise LfdkitError("report: the output folder is not prepared")
    if ctx.task.report.html:
        _write_html(ctx, report)
    data = (json.dumps(report, indent=2, allow_nan=False) + "\n").encode("utf-8")
    ctx.folder.write_report(data)  # last, atomically: report.json exists only after a successful run
    return report


def _write_html(ctx: RunContext, report: dict[str, Any]) -> None:
    """``report.html`` (:mod:`lfdkit.report.html`): registered, then written, before
    ``report.json``; the report's artifact list then names it too."""
    import yaml

    from lfdkit.report.html import render

    task_text = yaml.safe_dump(ctx.task.model_dump(mode="json"), sort_keys=False, allow_unicode=True)
    assert ctx.folder is not None
    with ctx.output_file("report.html") as path:
        path.write_text(render(report, ctx.folder.path, task_text), encoding="utf-8")
    report["artifacts"] = sorted(set(ctx.artifacts))


@contextmanager
def _plot_errors() -> Iterator[None]:
    """A ``ValueError``/``RuntimeError`` of the plots (core code, which also calls the policy's
    ``predict``: that one is attributed to the policy) as one line."""
    try:
        yield
    except LfdkitError:
        raise
    except (ValueError, RuntimeError, NotImplementedError) as exc:
        raise LfdkitError(f"report (plots): {str(exc).strip() or type(exc).__name__}") from exc


def _units(ctx: RunContext) -> dict[str, str]:
    """Input, output and ``t`` name -> the unit every demonstration that gives one agrees on
    (``Demonstration.units``; names without a unit, or with disagreeing ones, are left out):
    ``lfdkit plot`` labels its axes with them."""
    demos = [*(ctx.raw if ctx.raw is not None else ctx.dataset or []), *(ctx.holdout or [])]
    units: dict[str, str] = {}
    for name in [*ctx.input_names, *ctx.task.outputs, "t"]:
        given = {d.units[name] for d in demos if d.units.get(name)}
        if len(given) == 1:
            units[name] = given.pop()
    return units


def _jsonable(value: Any) -> Any:
    """Plain JSON types (arrays to lists, non-finite floats to None)."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value
