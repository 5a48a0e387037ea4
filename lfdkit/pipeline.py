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

import inspect
import json
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from lfdkit import __version__
from lfdkit.data.demonstration import Dataset
from lfdkit.data.orientation import OrientationFrame, recorded_outputs, with_tangent_units
from lfdkit.errors import DataError, LfdkitError
from lfdkit.inputs import InputSchema
from lfdkit.persist import save_policy  # also imported from here by older code
from lfdkit.report.progress import StageProgress
from lfdkit.runfolder import RUN_MARKER, RunFolder  # noqa: F401  (RUN_MARKER: also imported from here)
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


@dataclass
class RunContext:
    """Everything a stage may need; passed to evaluation protocols and backends."""

    task: TaskSpec
    out_dir: Path
    rng: np.random.Generator
    progress: StageProgress
    seed: int
    dataset: Dataset | None = None  #: the demonstrations learnt from (after alignment)
    holdout: Dataset | None = None  #: held-out demonstrations (``evaluate.holdout``), never learnt from nor aligned
    raw: Dataset | None = None  #: the demonstrations learnt from, as recorded (before alignment)
    alignment: Any = None  #: the alignment fitted on ``raw`` (``aligner.fit``), None without ``align``
    policy: Any = None
    metrics: dict[str, Any] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)  #: larger per-stage results for report.json
    artifacts: list[str] = field(default_factory=list)  #: files written, relative to out_dir
    cache: dict[str, Any] = field(default_factory=dict)  #: in-memory results for plots (not in report)
    folder: RunFolder | None = None  #: the output folder, once prepared (:func:`_prepare_out`)

    def add_artifact(self, name: str) -> str:
        """Claim ``name`` (relative to ``out_dir``; a folder ends with ``/``) as an output of this
        run before a component writes it into ``out_dir`` itself: refused (:class:`LfdkitError`)
        if that name exists and lfdkit did not write it; recorded in the folder's marker when the
        run ends. Prefer :meth:`output_file` / :meth:`output_dir`, which write atomically."""
        if self.folder is not None:  # its list is ctx.artifacts (_prepare_out): register appends
            self.folder.register(name)
        elif name not in self.artifacts:
            self.artifacts.append(name)
        return name

    @contextmanager
    def output_file(self, name: str) -> Iterator[Path]:
        """A path to write the output file ``name`` (top level of ``out_dir``) to: a fresh
        temporary file, moved to ``name`` (and recorded) only when the block ends without error."""
        if self.folder is None:
            raise LfdkitError(f"{name}: the output folder is not prepared yet")
        with self.folder.output_file(name) as path:  # recorded in folder.artifacts (= self.artifacts)
            yield path

    @contextmanager
    def output_dir(self, name: str) -> Iterator[Path]:
        """A fresh folder to write the output folder ``name`` (``policy/``) into, moved into place
        (and recorded) only when the block ends without error."""
        if self.folder is None:
            raise LfdkitError(f"{name}: the output folder is not prepared yet")
        with self.folder.output_dir(name) as path:  # recorded in folder.artifacts (= self.artifacts)
            yield path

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

    def align(self, data: Dataset) -> tuple[Dataset, Any]:
        """``data`` (training demonstrations, as recorded) aligned by the task's aligner, and the
        fitted alignment (``aligner.fit(demos, channels)``; None for an aligner with ``align``
        only, or a task without ``align``). Nothing but ``data`` is seen by the aligner."""
        spec = self.task.align
        if spec is None:
            return data, None
        aligner = spec.build()
        demos, channels = list(data), list(self.task.outputs)
        with component_errors(f"align ({spec.type})"):
            if hasattr(aligner, "fit"):
                fitted = self.call(aligner.fit, demos=demos, channels=channels)
                aligned = fitted.demos
            else:
                fitted, aligned = None, self.call(aligner.align, demos=demos, channels=channels)
        return (aligned if isinstance(aligned, Dataset) else Dataset(aligned)), fitted

    def test_design(self, test: Dataset, alignment: Any = None, policy: Any = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``X (N, D)``, ``Y (N, m)`` of every recorded sample of the test demonstrations ``test``
        (never aligned as a whole): at their own phase (``evaluate.test_alignment: own_phase``)
        or at the causal phase estimate of ``alignment`` (``causal``: each sample placed from the
        samples before it, :meth:`~lfdkit.alignment.align.DTWAlignment.causal_phase`), matched onto
        ``policy``'s mean for the demonstration's task inputs where :meth:`causal_template` gives
        one, else onto the fold's reference demonstration."""
        frame = getattr(policy if policy is not None else self.policy, "orientation_frame", None)
        test = test if frame is None else frame.apply(test)  # tangent channels at the fold's reference
        X, Y = self.design(test)
        if self.task.align is None or self.task.evaluate.test_alignment != "causal":
            return X, Y
        if alignment is None or not hasattr(alignment, "causal_phase"):
            raise LfdkitError(f"evaluate.test_alignment: causal needs an aligner that can place a new "
                              f"demonstration (fit(...).causal_phase); '{self.task.align.type}' cannot; "
                              "use test_alignment: own_phase")
        names = self.schema.column_names()
        rows = np.cumsum([0, *(len(d) for d in test)])
        for k, d in enumerate(test):
            block = slice(rows[k], rows[k + 1])
            template = self.causal_template(X[block], alignment, policy)
            with component_errors(f"align ({self.task.align.type})"):
                s = np.asarray(alignment.causal_phase(d, template) if template is not None
                               else alignment.causal_phase(d), dtype=np.float64)
            t_ref = alignment.reference_t
            for col, value in (("phase", s), ("t", t_ref[0] + s * (t_ref[-1] - t_ref[0]))):
                if col in names:
                    X[block, names.index(col)] = value
        return X, Y

    def causal_template(self, X: np.ndarray, alignment: Any, policy: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """``(phase (S,), mean (S, c))``: ``policy``'s mean along the common phase grid at the task
        inputs of one test demonstration (its rows ``X``), in the alignment's channels; None where
        that is not defined (no policy, no ``phase`` input, inputs other than the phase that vary
        along the demonstration, or alignment channels that are not outputs)."""
        names = self.schema.column_names()
        channels = list(getattr(alignment, "channels", []) or [])
        grid = getattr(getattr(alignment, "result", None), "phase", None)
        if (policy is None or grid is None or "phase" not in names or not channels
                or not set(channels) <= set(self.task.outputs)):
            return None
        col = names.index("phase")
        others = [j for j in range(X.shape[1]) if j != col]
        if others and not np.all(X[:, others] == X[0, others]):
            return None
        Xg = np.repeat(X[:1], len(grid), axis=0)
        Xg[:, col] = grid
        mean = np.asarray(policy.predict(Xg).mean)
        return np.asarray(grid, dtype=np.float64), mean[:, [self.task.outputs.index(c) for c in channels]]

    def training_set(self, data: Dataset) -> Dataset:
        """``data`` as used for learning: with the task's ``resample: n``, each demonstration cut
        to n evenly spaced samples; one with n or fewer samples keeps its own (resampling never
        invents samples between the recorded ones)."""
        n = self.task.resample
        return data.map(lambda d: d.resample(n) if len(d) > n else d) if n else data

    def new_policy(self, spec: Any = None) -> Any:
        """A fresh, unfitted policy built from ``spec`` (default: the task's policy spec)."""
        return (spec if spec is not None else self.task.policy).build()

    def fit_policy(self, data: Dataset, spec: Any = None) -> Any:
        """A policy built from ``spec`` (default: the task's) and fitted to ``data``."""
        frame = self.orientation_frame(data)
        train = self.training_set(data if frame is None else frame.apply(data))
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
        if frame is not None:
            policy.orientation_frame = frame
        return policy

    def orientation_frame(self, data: Dataset) -> OrientationFrame | None:
        """The reference rotations of the task's ``orientation_outputs`` fitted on ``data`` (the
        training demonstrations only; docs/orientation.md), None without orientation outputs."""
        if not self.task.orientation_outputs:
            return None
        return OrientationFrame.fit(data, self.task.outputs, self.task.orientation_outputs)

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
             progress: bool = True, allow_existing: bool = False,
             folder: RunFolder | None = None) -> dict[str, Any]:
    """Run every stage the task asks for and return the report (also written to ``out/report.json``).

    ``out`` (default ``runs/<task name>``) must be new, empty or an lfdkit run folder;
    ``allow_existing`` lets lfdkit write beside files it did not make (it never deletes or replaces
    them). The folder is locked for the run; see :mod:`lfdkit.runfolder`. ``folder``: the
    :class:`RunFolder` of ``out`` when the caller claimed it already (the CLI does so before
    validating the task file, so that an early failure leaves no earlier report behind)."""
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
                         progress=StageProgress(progress), seed=int(seed))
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
    ``ctx.artifacts`` is the folder's list, so that names a backend appends to it are recorded
    when the run ends."""
    folder.prepare()
    ctx.folder = folder
    ctx.artifacts = folder.artifacts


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
        info = ctx.alignment.info() if hasattr(ctx.alignment, "info") else {}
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
        with ctx.output_dir("policy") as path:  # moved into place once complete
            save_policy(ctx.policy, path)
            if frame is not None:
                frame.save(path)  # policy/orientation.json (docs/orientation.md)


def _adapt(ctx: RunContext) -> None:
    if not ctx.task.adapt:
        return
    with ctx.progress.stage("adapt", f"{len(ctx.task.adapt)} operator(s)"):
        ctx.cache["learnt_policy"] = ctx.policy  # the plots draw it beside the adapted one
        for spec in ctx.task.adapt:
            op = spec.build()
            with component_errors(f"adapt ({spec.type})"):
                ctx.policy = ctx.call(op.apply, policy=ctx.policy, context=ctx)
        # the policy that execute/evaluate use; OUT/policy/ stays the learnt one
        ctx.details["adapt"] = {"operators": [spec.type for spec in ctx.task.adapt]}
        if hasattr(ctx.policy, "save"):
            with component_errors("adapt (saving the adapted policy)"), ctx.output_dir("policy_adapted") as path:
                save_policy(ctx.policy, path)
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
    data = (json.dumps(report, indent=2, allow_nan=False) + "\n").encode("utf-8")
    if ctx.folder is None:
        raise LfdkitError("report: the output folder is not prepared")
    ctx.folder.write_report(data)  # last, atomically: report.json exists only after a successful run
    return report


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
