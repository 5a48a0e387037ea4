"""The pipeline: acquire -> align -> learn -> adapt -> execute -> evaluate -> report.

Plumbing only: each stage calls components through their protocols
(``interface.load``, ``aligner.align``, ``policy.fit/predict/save``,
``adaptation.apply``, ``backend.execute``) and the evaluation protocols of
:mod:`lfdkit.evaluation`. Nothing is written before the demonstrations have
been loaded and checked, and everything is written into ``out`` only.

The output folder is marked as an lfdkit run (:data:`RUN_MARKER`, written before anything else)
and the marker lists every output as it is written, so that a later run into the same folder,
after a finished or a failed one, removes exactly the previous run's outputs (and nothing
else) before writing its own; a non-empty folder without the marker (or, from older versions,
``report.json``) is refused.
"""

from __future__ import annotations

import inspect
import json
import math
import shutil
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from lfdkit import __version__
from lfdkit.data.demonstration import Dataset
from lfdkit.errors import DataError, LfdkitError
from lfdkit.inputs import InputSchema
from lfdkit.persist import save_policy  # also imported from here by older code
from lfdkit.report.progress import StageProgress
from lfdkit.spec.task import TaskSpec


@contextmanager
def component_errors(what: str) -> Iterator[None]:
    """Turn a component's ``ValueError``/``RuntimeError``/``NotImplementedError`` into an
    :class:`LfdkitError` naming the component: a setting the task file allows but the data or
    the component cannot honour (e.g. a Cholesky that fails) is then one line, not a traceback
    (``--debug`` still shows it, chained)."""
    try:
        yield
    except LfdkitError:
        raise
    except (ValueError, RuntimeError, NotImplementedError) as exc:
        raise LfdkitError(f"{what}: {str(exc).strip() or type(exc).__name__}") from exc


#: File marking a folder as an lfdkit run folder; lists the outputs lfdkit wrote there.
RUN_MARKER = ".lfdkit-run.json"


@dataclass
class RunContext:
    """Everything a stage may need; passed to evaluation protocols and backends."""

    task: TaskSpec
    out_dir: Path
    rng: np.random.Generator
    progress: StageProgress
    seed: int
    dataset: Dataset | None = None  #: the demonstrations learnt from (after alignment)
    holdout: Dataset | None = None  #: held-out demonstrations (``evaluate.holdout``), never learnt from
    policy: Any = None
    metrics: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)  #: larger per-stage results for report.json
    artifacts: list[str] = field(default_factory=list)  #: files written, relative to out_dir
    cache: dict[str, Any] = field(default_factory=dict)  #: in-memory results for plots (not in report)
    out_ready: bool = False  #: the output folder exists and is marked (:func:`_prepare_out`)

    def add_artifact(self, name: str) -> str:
        """Record ``name`` (relative to ``out_dir``; a folder ends with ``/``) as an output of this
        run, in ``artifacts`` and in the folder's marker, before it is written; returns ``name``."""
        if name not in self.artifacts:
            self.artifacts.append(name)
        if self.out_ready:
            _write_marker(self)
        return name

    @property
    def input_names(self) -> list[str]:
        return [v.name for v in self.task.inputs]

    @property
    def levels(self) -> dict[str, list[str]]:
        return {v.name: list(v.levels) for v in self.task.inputs if v.levels}

    @property
    def schema(self) -> InputSchema:
        """The typed inputs of the task (column layout of the design matrix)."""
        return InputSchema.from_specs(self.task.inputs)

    def design(self, data: Dataset) -> tuple[np.ndarray, np.ndarray]:
        """``X (N, D)``, ``Y (N, m)`` of ``data`` for this task's inputs and outputs."""
        return self.schema.design(data, self.task.outputs)

    def training_set(self, data: Dataset) -> Dataset:
        """``data`` as used for learning (resampled if the task says so)."""
        return data.resample(self.task.resample) if self.task.resample else data

    def new_policy(self, spec: Any = None) -> Any:
        """A fresh, unfitted policy built from ``spec`` (default: the task's policy spec)."""
        return (spec if spec is not None else self.task.policy).build()

    def fit_policy(self, data: Dataset, spec: Any = None) -> Any:
        """A policy built from ``spec`` (default: the task's) and fitted to ``data``."""
        train = self.training_set(data)
        X, Y = self.design(train)
        policy = self.new_policy(spec)
        extra = {"groups": train.groups()} if "groups" in inspect.signature(policy.fit).parameters else {}
        name = (spec or self.task.policy).type
        if self.task.derivatives is None:
            with component_errors(f"policy '{name}'"):
                policy.fit(X, Y, **extra)
        else:
            dX, dY, dim = self.derivative_data(train)
            if "dY" not in inspect.signature(policy.fit).parameters:
                raise LfdkitError(
                    f"policy '{name}' does not take derivative observations; "
                    "use a policy that does (e.g. gp_derivative) or remove 'derivatives'"
                )
            with component_errors(f"policy '{name}'"):
                policy.fit(X, Y, dY=dY, dX=dX, derivative_dim=dim, **extra)
        policy.input_schema = self.schema
        return policy

    def derivative_data(self, data: Dataset) -> tuple[np.ndarray, np.ndarray, int]:
        """``dX (Nd, D)``, ``dY (Nd, m)`` (NaN for outputs without a derivative channel) and the
        design column the derivatives refer to, from the task's ``derivatives`` section."""
        from lfdkit.gp.derivatives import time_to_input_derivative

        spec = self.task.derivatives
        dim = self.schema.slices()[spec.wrt].start
        rows_x, rows_y = [], []
        for d in data:
            X, _ = self.design(Dataset([d]))
            t_src = d.channels.get("source_time", d.t)
            dY = np.full((len(d), len(self.task.outputs)), np.nan)
            for j, out in enumerate(self.task.outputs):
                if out in spec.channels:
                    ch = spec.channels[out]
                    if ch not in d.channels:
                        raise DataError(f"derivatives: demonstration {d.name!r} has no channel {ch!r}")
                    dY[:, j] = time_to_input_derivative(d.channels[ch], t_src, X[:, dim],
                                                        demonstration=d.name, input_name=spec.wrt)
            rows_x.append(X[:: spec.every])
            rows_y.append(dY[:: spec.every])
        return np.concatenate(rows_x), np.concatenate(rows_y), dim

    def call(self, fn: Any, /, **kwargs: Any) -> Any:
        """Call ``fn`` with the keyword arguments it accepts."""
        params = inspect.signature(fn).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            return fn(**kwargs)
        return fn(**{k: v for k, v in kwargs.items() if k in params})


def run_task(task: TaskSpec, out: str | Path | None = None, seed: int | None = None,
             progress: bool = True) -> dict[str, Any]:
    """Run every stage the task asks for and return the report (also written to ``out/report.json``)."""
    out_dir = Path(out) if out is not None else Path("runs") / task.name
    _check_out(out_dir)
    seed = task.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise LfdkitError(f"seed: expected a whole number >= 0, got {seed!r}")
    ctx = RunContext(task=task, out_dir=out_dir, rng=np.random.default_rng(seed),
                     progress=StageProgress(progress), seed=int(seed))
    _acquire(ctx)
    _align(ctx)
    _split_holdout(ctx)
    _prepare_out(ctx)
    try:
        _learn(ctx)
        _adapt(ctx)
        _execute(ctx)
        _evaluate(ctx)
        return _report(ctx)
    finally:
        try:
            _write_marker(ctx)  # also lists what a backend or plugin appended to ctx.artifacts
        except OSError:
            pass  # the error being raised, if any, says more


def _check_out(out_dir: Path) -> None:
    """Refuse an output folder lfdkit cannot or must not write into, before any work is done."""
    if out_dir.exists() and not out_dir.is_dir():
        raise LfdkitError(f"--out {out_dir}: exists and is not a folder")
    for parent in out_dir.parents:
        if parent.exists():
            if not parent.is_dir():
                raise LfdkitError(f"--out {out_dir}: {parent} is a file, not a folder, so it cannot hold "
                                  "the output folder")
            break
    if out_dir.is_dir() and any(out_dir.iterdir()) and not _is_run_folder(out_dir):
        raise LfdkitError(
            f"--out {out_dir}: the folder holds files that are not an lfdkit run; "
            "choose a new or empty folder (a previous run's folder is reused)"
        )


def _is_run_folder(out_dir: Path) -> bool:
    return (out_dir / RUN_MARKER).is_file() or (out_dir / "report.json").is_file()


def _previous_outputs(out_dir: Path) -> list[str]:
    """What earlier runs wrote into ``out_dir``: the marker's list and the old report's artifacts."""
    names: list[str] = ["report.json"]
    for file, key in ((RUN_MARKER, "artifacts"), ("report.json", "artifacts")):
        try:
            listed = json.loads((out_dir / file).read_text(encoding="utf-8")).get(key, [])
        except (OSError, ValueError, AttributeError):
            continue
        names += [n for n in listed if isinstance(n, str)] if isinstance(listed, list) else []
    return list(dict.fromkeys(names))


def _prepare_out(ctx: RunContext) -> None:
    """Create or reuse the output folder: mark it, then remove the previous run's outputs."""
    out_dir = ctx.out_dir
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        old = _previous_outputs(out_dir) if _is_run_folder(out_dir) else []
        ctx.out_ready = True
        _write_marker(ctx, extra=old)  # the folder is marked before anything is removed or written
        root = out_dir.resolve()
        for name in old:
            path = (out_dir / name.rstrip("/")).resolve()
            if path == root or root not in path.parents:
                continue  # not inside the folder: never lfdkit's to remove
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()
        _write_marker(ctx)
    except OSError as exc:
        raise LfdkitError(f"--out {out_dir}: cannot prepare the output folder: {exc}") from None


def _write_marker(ctx: RunContext, extra: list[str] | tuple[str, ...] = ()) -> None:
    if not ctx.out_ready:
        return
    marker = {"lfdkit_version": __version__, "task": ctx.task.name,
              "artifacts": list(dict.fromkeys([*extra, *ctx.artifacts]))}
    (ctx.out_dir / RUN_MARKER).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")


def _acquire(ctx: RunContext) -> None:
    spec = ctx.task.demonstrations
    with ctx.progress.stage("acquire", f"demonstrations from '{spec.type}'"):
        source = spec.build()
        with component_errors(f"demonstrations ({spec.type})"):
            demos = ctx.call(source.load, rng=ctx.rng, base_dir=ctx.task.base_dir)
        data = demos if isinstance(demos, Dataset) else Dataset(demos)
        if len(data) == 0:
            raise DataError(f"demonstrations ({spec.type}): no demonstrations were loaded")
        for d in data:
            d.validate()
        needed = ctx.schema.column_names() + list(ctx.task.outputs)
        for d in data:
            for name in needed:
                if name not in ("t", "phase") and name not in d.channels and name not in d.attrs:
                    raise DataError(
                        f"demonstration {d.name!r} has no channel or attribute {name!r} named in the task's "
                        f"inputs/outputs (channels: {', '.join(sorted(d.channels))}; "
                        f"attrs: {', '.join(sorted(d.attrs)) or '-'})"
                    )
        ctx.dataset = data
        ctx.progress.note(f"{len(data)} demonstrations, {data.n_samples} samples")


def _align(ctx: RunContext) -> None:
    if ctx.task.align is None:
        return
    with ctx.progress.stage("align", f"'{ctx.task.align.type}'"):
        aligner = ctx.task.align.build()
        ctx.cache["unaligned"] = ctx.dataset
        with component_errors(f"align ({ctx.task.align.type})"):
            aligned = ctx.call(aligner.align, demos=list(ctx.dataset), channels=list(ctx.task.outputs))
        ctx.dataset = aligned if isinstance(aligned, Dataset) else Dataset(aligned)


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
        info = getattr(ctx.policy, "fit_info", None)
        if info:
            ctx.details["fit"] = _jsonable(info)
        ctx.add_artifact("policy/")
        save_policy(ctx.policy, ctx.out_dir / "policy")


def _adapt(ctx: RunContext) -> None:
    if not ctx.task.adapt:
        return
    with ctx.progress.stage("adapt", f"{len(ctx.task.adapt)} operator(s)"):
        for spec in ctx.task.adapt:
            op = spec.build()
            with component_errors(f"adapt ({spec.type})"):
                ctx.policy = ctx.call(op.apply, policy=ctx.policy, context=ctx)
        # the policy that execute/evaluate use; OUT/policy/ stays the learnt one
        ctx.details["adapt"] = {"operators": [spec.type for spec in ctx.task.adapt]}
        if hasattr(ctx.policy, "save"):
            ctx.add_artifact("policy_adapted/")
            with component_errors("adapt (saving the adapted policy)"):
                save_policy(ctx.policy, ctx.out_dir / "policy_adapted")
            ctx.details["adapt"]["policy"] = "policy_adapted/"
            ctx.progress.note("adapted policy saved to policy_adapted/")
        else:
            ctx.progress.note(f"the adapted policy ({type(ctx.policy).__name__}) has no save(); not saved")


def _execute(ctx: RunContext) -> None:
    if ctx.task.execute is None:
        return
    with ctx.progress.stage("execute", f"on '{ctx.task.execute.type}'"):
        backend = ctx.task.execute.build()
        with component_errors(f"execute ({ctx.task.execute.type})"):
            metrics = backend.execute(ctx.policy, ctx)
        ctx.metrics.update(metrics or {})


def _evaluate(ctx: RunContext) -> None:
    from lfdkit.evaluation import PROTOCOLS

    protocol = ctx.task.evaluate.protocol
    if protocol == "none":
        return
    with ctx.progress.stage("evaluate", protocol), component_errors(f"evaluate ({protocol})"):
        PROTOCOLS[protocol](ctx)


def _report(ctx: RunContext) -> dict[str, Any]:
    with ctx.progress.stage("report"):
        if ctx.task.report.plots:
            from lfdkit.report.plots import write_plots

            with component_errors("report (plots)"):
                for name in write_plots(ctx):
                    ctx.add_artifact(name)
        report = {
            "task": ctx.task.name,
            "lfdkit_version": __version__,
            "seed": ctx.seed,
            "inputs": ctx.input_names,
            "outputs": list(ctx.task.outputs),
            "n_demonstrations": len(ctx.dataset),
            "n_holdout": len(ctx.holdout) if ctx.holdout is not None else 0,
            "metrics": _jsonable(ctx.metrics),
            "timings_s": {},
            "details": _jsonable(ctx.details),
            "artifacts": sorted(set(ctx.artifacts)),
        }
    report["timings_s"] = {k: round(v, 4) for k, v in ctx.progress.timings.items()}
    path = ctx.out_dir / "report.json"
    path.write_text(json.dumps(report, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return report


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
