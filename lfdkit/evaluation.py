"""Evaluation protocols of the pipeline's ``evaluate`` stage.

Each protocol takes the :class:`lfdkit.runcontext.RunContext`, refits fresh
policies from the task's spec where it needs to, and records metrics
(``ctx.metrics``: scalars and per-fold lists) and details (``ctx.details``).
The metric functions themselves are numerics in :mod:`lfdkit.metrics`.

No test demonstration is seen before it is tested: protocols split the demonstrations *as
recorded* (``ctx.raw``) into folds; on each fold the alignment (``align``) is fitted on the
training part only (:meth:`RunContext.align`, its reference recorded per fold), the policy is
fitted on that, and every recorded sample of the test part is scored, at the test
demonstration's own phase or at a causal phase estimate (``evaluate.test_alignment``,
:meth:`RunContext.test_design`). So aligned and unaligned tasks, and all variants, score the
same test samples. Variants are run on exactly the folds and named splits of the task's policy
(``<variant>.<metric>``, ``<variant>.<split>.<metric>``). Every metric is also given per output
(``<metric>[<output>]``), with the units of all of them in ``details.metric_units``.

Protocols and metrics are registered component kinds (hooks ``lfdkit_register_protocols`` and
``lfdkit_register_metrics``; the built-ins in :mod:`lfdkit.builtins.protocols` and
:mod:`lfdkit.builtins.metrics` are registered exactly like a plugin's): :func:`protocols` and
:func:`metric` look them up in the registry. A protocol (:class:`lfdkit.contracts.EvaluationProtocol`)
declares which ``evaluate`` settings it reads (``uses``: any of ``test``, ``test_fraction``,
``stratify``, ``variants``, ``splits``, ``metrics``, ``test_alignment``) and the model of its
``evaluate.options``; ``lfdkit validate`` then reports settings it would ignore and bad or
unknown options at their lines.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lfdkit.data.demonstration import Dataset
from lfdkit.errors import DataError, SpecError
from lfdkit.spec.types import PositiveFloat, PositiveInt

if TYPE_CHECKING:
    from lfdkit.runcontext import RunContext


class NoOptions(BaseModel):
    """A protocol without options: every key of ``evaluate.options`` is an error."""

    model_config = ConfigDict(extra="forbid")


#: Upper bound of ``online_adaptation``'s ``max_obs``. Each step conditions on at most ``max_obs``
#: observed samples, a dense ``max_obs x max_obs`` float64 covariance (8 TB at 1e6), so no larger
#: value can be meant; it is refused at validation (e.g. a typo such as 10**20).
MAX_OBS = 1_000_000


class OnlineAdaptationOptions(BaseModel):
    """``evaluate.options`` of ``online_adaptation``."""

    model_config = ConfigDict(extra="forbid")

    step: PositiveInt = Field(5, description="adapt every step phase samples (fewer than the samples of "
                                             "a held-out demonstration)")
    via_variance: PositiveFloat = Field(1e-6, description="via-point variance of each observation, output units^2")
    max_obs: PositiveInt = Field(200, le=MAX_OBS, description="at most this many observed samples per step "
                                                              "(1 to 1000000: more would not fit in memory)")


class LeaveOneOutOptions(BaseModel):
    """``evaluate.options`` of ``leave_one_out``."""

    model_config = ConfigDict(extra="forbid")

    within: str | None = Field(None, min_length=1, description="a demonstration attribute (e.g. shape): each fold "
                               "trains only on the demonstrations with the held-out one's value of it")


def protocols() -> dict[str, Any]:
    """The registered evaluation protocols: name -> :class:`lfdkit.contracts.EvaluationProtocol`."""
    from lfdkit.registry import get_registry

    return {name: entry.component for name, entry in get_registry().entries["protocol"].items()}


def metric(name: str) -> Any:
    """The registered metric ``name`` (:class:`lfdkit.contracts.Metric`); a :class:`SpecError`
    for an unknown (or doubly registered) name."""
    from lfdkit.registry import get_registry

    return get_registry().component("metric", name)


def metric_unit_pattern(name: str) -> str | None:
    """The ``unit`` pattern of the registered metric ``name`` (None: unknown or unregistered)."""
    from lfdkit.registry import get_registry

    entry = get_registry().entries["metric"].get(name)
    return None if entry is None else entry.component.unit


def option_problems(name: str, options: dict[str, Any],
                    registered: dict[str, Any] | None = None) -> list[tuple[tuple[Any, ...], str]]:
    """Problems of ``evaluate.options`` for protocol ``name`` (of ``registered``, default: the
    registry's) as (location, message) pairs; none for an unknown protocol (reported as such)."""
    proto = (protocols() if registered is None else registered).get(name)
    if proto is None:
        return []
    model = proto.options or NoOptions
    try:
        model.model_validate(options)
    except ValidationError as exc:
        from lfdkit.spec.validate import _message

        out = []
        for err in exc.errors(include_url=False):
            loc = ("evaluate", "options", *err["loc"])
            msg = _message(err)
            if err["type"] == "extra_forbidden":
                known = ", ".join(model.model_fields) or "none"
                msg = f"protocol {name!r} has no option {err['loc'][0]!r} (its options: {known})"
            out.append((loc, msg))
        return out
    return []


def protocol_options(ctx: RunContext) -> Any:
    """The validated ``evaluate.options`` of the task's protocol (defaults filled in)."""
    name = ctx.task.evaluate.protocol
    proto = protocols().get(name)
    model = (proto.options if proto is not None else None) or NoOptions
    problems = option_problems(name, ctx.task.evaluate.options)
    if problems:
        raise SpecError([f"{'.'.join(map(str, loc))}: {msg}" for loc, msg in problems])
    return model.model_validate(ctx.task.evaluate.options)


def score(name: str, Y: np.ndarray, pred: Any) -> float:
    """Metric ``name`` (the registered :class:`lfdkit.contracts.Metric`) of a prediction against
    ``Y`` (n, m), after checking that ``Y`` and the prediction's ``mean``/``var`` have matching
    shapes, are finite and ``var >= 0``; a score that is not finite is a :class:`NumericalError`.

    The built-in ``nlpd`` and ``coverage95`` use the prediction's own distribution when it has
    one (:class:`lfdkit.contracts.PredictiveDistribution`, e.g. a Student-t predictive); other
    metrics, and Gaussian predictions, use ``mean`` and ``var``.
    """
    from lfdkit.attribution import component_errors
    from lfdkit.errors import NumericalError
    from lfdkit.metrics import _prepare

    # the prediction's own logpdf/interval bypass the metrics' checks: a NaN mean or variance
    # gave a NaN NLPD and a coverage of 0 (NaN never lies inside an interval), silently
    _prepare(Y, pred.mean, pred.var)
    scorer = metric(name)
    with component_errors("evaluate", "metric", name):
        value = float(scorer.score(Y, pred))
    if not np.isfinite(value):
        raise NumericalError(f"metric {name}: the score is {value} (the predictive density of a test "
                             "value underflows or the prediction is degenerate)")
    return value


def score_per_output(name: str, Y: np.ndarray, pred: Any) -> np.ndarray:
    """``(m,)`` metric ``name`` of each output of a prediction against ``Y`` (n, m)
    (``Metric.per_output``, checked as :func:`score`)."""
    from lfdkit.attribution import component_errors
    from lfdkit.errors import NumericalError
    from lfdkit.metrics import _prepare

    _prepare(Y, pred.mean, pred.var)
    scorer = metric(name)
    with component_errors("evaluate", "metric", name):
        value = np.asarray(scorer.per_output(Y, pred), dtype=np.float64)
    if value.shape != (np.shape(Y)[1] if np.ndim(Y) == 2 else 1,):
        raise NumericalError(f"metric {name}: per_output returned shape {value.shape}, not one value per output")
    if not np.all(np.isfinite(value)):
        raise NumericalError(f"metric {name}: a per-output score is not finite")
    return value


def _output_units(ctx: RunContext) -> dict[str, str | None]:
    """Output -> its unit in the demonstrations (``Demonstration.units``; None where none says)."""
    data = ctx.raw if ctx.raw is not None else ctx.dataset
    units: dict[str, str | None] = {}
    for out in ctx.task.outputs:
        given = [d.units[out] for d in data if d.units.get(out)]
        units[out] = given[0] if given and all(u == given[0] for u in given) else (
            f"inconsistent ({', '.join(sorted(set(given)))})" if given else None)
    return units


def _record_units(ctx: RunContext, names: list[str]) -> None:
    """``details.metric_units``: the unit of each aggregate metric and of each per-output one
    (``<metric>[<output>]``); they apply to every prefixed name (``<variant>.<split>.<metric>``)."""
    from lfdkit.metrics import aggregate_unit_of, unit_of

    units = _output_units(ctx)
    table = ctx.details.setdefault("metric_units", {})
    for name in names:
        pattern = metric_unit_pattern(name)
        table[name] = aggregate_unit_of(pattern, units)
        for out, unit in units.items():
            table[f"{name}[{out}]"] = unit_of(pattern, unit)


def _score(ctx: RunContext, policy: Any, test: Dataset, alignment: Any = None) -> dict[str, Any]:
    """Metrics of ``policy`` on every recorded sample of ``test`` (:meth:`RunContext.test_design`),
    aggregate and per output, plus its predictions and the test demonstrations' ``names`` and
    ``lengths`` (their rows in ``X``/``Y``, in order: the plots draw one line per demonstration)."""
    X, Y = ctx.test_design(test, alignment, policy)
    pred = policy.predict(X)
    names = ctx.task.evaluate.metrics
    skipped = unscorable_metrics(names, policy)
    scores: dict[str, float | None] = {name: None if name in skipped else score(name, Y, pred) for name in names}
    per_output = {name: dict(zip(ctx.task.outputs, score_per_output(name, Y, pred).tolist())) for name in names
                  if name not in skipped}
    return {"scores": scores, "per_output": per_output, "skipped": skipped, "X": X, "Y": Y,
            "mean": np.asarray(pred.mean), "var": np.asarray(pred.var),
            "names": list(test.names), "lengths": [len(d) for d in test]}


def unscorable_metrics(names: list[str], policy: Any) -> dict[str, str]:
    """Metric name -> why it is not computed for ``policy``: those whose ``needs_variance`` is
    True, for a policy that declares ``predicts_variance = False`` (e.g. a DMP)."""
    if policy.predicts_variance:  # declared by every policy (lfdkit.contracts.Policy)
        return {}
    return {name: f"not computed: the policy ({type(policy).__name__}) "
                  "predicts no variance (predicts_variance = False) and the metric needs one"
            for name in names if metric(name).needs_variance}  # lfdkit.contracts.Metric


def _summarise(ctx: RunContext, folds: list[tuple[str, dict[str, Any]]], prefix: str = "") -> None:
    """Mean metrics (and per-fold lists) into ``ctx.metrics`` under ``prefix``; per output as
    ``<prefix><metric>[<output>]``. A metric not computed for the policy (:func:`unscorable_metrics`)
    is null, without per-fold or per-output values, and its reason is in ``details.metric_notes``."""
    names = ctx.task.evaluate.metrics
    for name in names:
        skipped = [f["skipped"][name] for _, f in folds if name in f.get("skipped", {})]
        if skipped:
            ctx.metrics[f"{prefix}{name}"] = None
            ctx.details.setdefault("metric_notes", {})[f"{prefix}{name}"] = skipped[0]
            continue
        values = [f["scores"][name] for _, f in folds]
        ctx.metrics[f"{prefix}{name}"] = float(np.mean(values))
        if len(folds) > 1:
            ctx.metrics[f"{prefix}{name}_per_fold"] = values
        for out in ctx.task.outputs:
            ctx.metrics[f"{prefix}{name}[{out}]"] = float(np.mean([f["per_output"][name][out] for _, f in folds]))
    key = prefix.rstrip(".") or "main"
    ctx.details.setdefault("folds", {})[key] = [
        {"test": label, **({"reference": f["reference"]} if f.get("reference") is not None else {}),
         "n_test_samples": int(len(f["Y"])), **f["scores"], "per_output": f["per_output"]} for label, f in folds]
    ctx.cache.setdefault("folds", {})[key] = folds


#: A fold: (label, training demonstrations, test demonstrations), both as recorded (unaligned).
Fold = tuple[str, Dataset, Dataset]


#: A group of folds scored for one policy: (folds, policy spec or None for the task's, metric prefix).
FoldGroup = tuple[list[Fold], Any, str]


@dataclass(frozen=True)
class FoldJob:
    """One fold of one policy, self-contained so that any worker can run it
    (:func:`fit_and_score`, :mod:`lfdkit.executors`): the task spec, the job's seed
    (:func:`lfdkit.executors.job_seed`), the fold's aligned training demonstrations and fitted
    alignment, its test demonstrations as recorded, and the policy spec (None: the task's)."""

    task: Any
    seed: int
    name: str
    train: Dataset
    alignment: Any
    test: Dataset
    spec: Any


@dataclass(frozen=True)
class AlignJob:
    """The alignment of one fold's training demonstrations (:func:`fit_alignment`)."""

    task: Any
    seed: int
    train: Dataset


def _job_context(task: Any, seed: int) -> RunContext:
    """A fresh context holding only the task and the job's seed: a job reads nothing else."""
    from pathlib import Path

    from lfdkit.runcontext import RunContext
    from lfdkit.report.progress import StageProgress

    return RunContext(task=task, out_dir=Path("."), rng=np.random.default_rng(seed),
                      progress=StageProgress(False), seed=seed)


def fit_alignment(job: AlignJob) -> tuple[Dataset, Any]:
    """:meth:`RunContext.align` of the job's training demonstrations (a job of an executor)."""
    return _job_context(job.task, job.seed).align(job.train)


def fit_and_score(job: FoldJob) -> dict[str, Any]:
    """Fit the policy on the fold's training part only and score its test part (a job of an
    executor; the same in this process and in a worker)."""
    ctx = _job_context(job.task, job.seed)
    policy = ctx.fit_policy(job.train, job.spec)
    result = _score(ctx, policy, job.test, job.alignment)
    from lfdkit.contracts import DescribedAlignment

    described = isinstance(job.alignment, DescribedAlignment)
    result["reference"] = job.alignment.info().get("reference") if described else None
    return result


def _run_folds(ctx: RunContext, groups: list[FoldGroup], what: str) -> None:
    """Fit (alignment and policy) on each fold's training part only and score its test part, for
    every group; all folds are jobs of ``ctx.executor`` (in this process without one): first the
    alignment of each distinct training set (shared by the groups), then one fit per fold and
    group. Results are summarised in the order of the groups and folds, however they ran."""
    from lfdkit.executors import SerialExecutor, job_seed

    executor = ctx.executor if ctx.executor is not None else SerialExecutor()
    trains = list({tuple(train.names): train for folds, _, _ in groups for _, train, _ in folds}.items())
    cache = ctx.cache.setdefault("fold_alignments", {})
    todo = [(key, train) for key, train in trains if key not in cache]
    if ctx.task.align is None:
        cache.update((key, (train, None)) for key, train in todo)
    else:
        align_jobs = [AlignJob(ctx.task, job_seed(ctx.seed, i), train) for i, (_, train) in enumerate(todo)]
        cache.update(zip([key for key, _ in todo], executor.map(fit_alignment, align_jobs)))
    jobs = []
    for folds, spec, _ in groups:
        for name, train, test in folds:
            aligned, alignment = cache[tuple(train.names)]
            jobs.append(FoldJob(ctx.task, job_seed(ctx.seed, len(jobs)), name, aligned, alignment, test, spec))
    if executor.workers > 1 and len(jobs) > 1:
        ctx.progress.note(f"{len(jobs)} fold fits on {executor.workers} workers")
    results = executor.map(fit_and_score, jobs)
    if len(jobs) > 1:
        results = ctx.progress.track(results, what, total=len(jobs))
    results = iter(list(results))
    for folds, _, prefix in groups:
        _summarise(ctx, [(name, next(results)) for name, _, _ in folds], prefix)


def _learning_set(ctx: RunContext) -> Dataset:
    """The demonstrations protocols split, as recorded (before any alignment)."""
    return ctx.raw if ctx.raw is not None else ctx.dataset


def _leave_one_out(ctx: RunContext) -> list[Fold]:
    """Refit (alignment and policy) without each demonstration in turn and score on every recorded
    sample of the held-out one."""
    data = _learning_set(ctx)
    if len(data) < 2:
        raise DataError("evaluate: leave_one_out needs at least 2 demonstrations")
    within = protocol_options(ctx).within
    if within is None:
        return [(held.name, rest, Dataset([held])) for held, rest in data.leave_one_out()]
    # leave one out within each group: the held-out demonstration's group, less itself, is learnt from
    groups = strata(data, [within])
    small = [f"{key[0]!r} ({len(names)})" for key, names in groups.items() if len(names) < 2]
    if small:
        raise DataError(f"evaluate.options.within: {within!r} groups with fewer than 2 demonstrations leave "
                        f"nothing to learn from: {', '.join(small)}")
    folds = []
    for held in data:
        rest = data.filter(lambda d, h=held: d.name != h.name and d.attrs[within] == h.attrs[within])
        folds.append((held.name, rest, Dataset([held])))
    return folds


def _stratified_split(ctx: RunContext) -> tuple[Dataset, Dataset]:
    """The train_test split: named test demonstrations, or a seeded random (stratified) fraction."""
    spec = ctx.task.evaluate
    data = _learning_set(ctx)
    if spec.test is not None:
        train, test = data.split(spec.test)
        if len(train) == 0:
            held = f" ({len(ctx.holdout)} more are held out by evaluate.holdout)" if ctx.holdout is not None else ""
            raise DataError(f"evaluate.test names every one of the {len(data)} demonstrations to learn from"
                            f"{held}; the training set is empty: leave at least one out of 'test'")
        return train, test
    rng = np.random.default_rng(ctx.seed)  # the same split for every variant
    buckets = strata(data, spec.stratify)
    problem = split_size_problem(buckets, spec.test_fraction, spec.stratify)
    if problem is not None:
        raise DataError(f"evaluate.test_fraction: {problem}")
    test: list[str] = []
    for names, k in zip(buckets.values(), test_counts(buckets, spec.test_fraction)):
        test += [names[i] for i in rng.choice(len(names), size=k, replace=False)]
    return data.split(test)


def strata(data: Any, stratify: list[str] | None) -> dict[tuple[Any, ...], list[str]]:
    """The names of the demonstrations ``data`` grouped by their values of the ``stratify``
    attributes (one group of all of them without ``stratify``), in the order met."""
    buckets: dict[tuple[Any, ...], list[str]] = {}
    for d in data:
        try:
            key = tuple(d.attrs[a] for a in stratify or ())
        except KeyError as exc:
            raise DataError(f"evaluate.stratify: demonstration {d.name!r} has no attribute {exc.args[0]!r}") from None
        buckets.setdefault(key, []).append(d.name)
    return buckets


def test_counts(buckets: dict[tuple[Any, ...], list[str]], test_fraction: float) -> list[int]:
    """How many demonstrations of each group :func:`strata` the random ``train_test`` split tests:
    ``round(test_fraction * size)`` each."""
    return [int(round(test_fraction * len(names))) for names in buckets.values()]


def split_size_problem(buckets: dict[tuple[Any, ...], list[str]], test_fraction: float,
                       stratify: list[str] | None = None) -> str | None:
    """Why the random ``train_test`` split of ``buckets`` (:func:`strata`) at ``test_fraction``
    cannot be made (it tests no demonstration, or every one), else ``None``. Used by the run and by
    ``lfdkit validate --data`` alike (without the ``evaluate.test_fraction:`` prefix)."""
    total = sum(len(names) for names in buckets.values())
    tested = sum(test_counts(buckets, test_fraction))
    if 0 < tested < total:
        return None
    part = "test" if tested == 0 else "training"
    groups = ""
    if stratify:
        sizes = sorted(len(v) for v in buckets.values())
        groups = (f" (evaluate.stratify {list(stratify)}: {len(buckets)} groups of sizes {sizes}, "
                  f"round(test_fraction * size) demonstrations tested in each)")
    return f"{test_fraction} of the {total} demonstrations leaves no {part} demonstration{groups}"


def _train_test(ctx: RunContext) -> list[Fold]:
    """Fit on the training part and score on the test part (``test`` names, or a seeded random
    ``test_fraction`` stratified by ``stratify``), alignment and policy fitted on the training
    part only, every recorded sample of the test part scored. With ``splits`` and none of ``test``,
    ``test_fraction``, ``stratify`` given, only the named splits are run (no random split)."""
    spec = ctx.task.evaluate
    if not runs_main_split(spec):
        return []
    train, test = _stratified_split(ctx)
    ctx.details["split"] = {"train": train.names, "test": test.names}
    return [("test", train, test)]


def runs_main_split(spec: Any) -> bool:
    """Whether ``train_test`` with the ``evaluate`` settings ``spec`` makes its main split (``test``
    or the random ``test_fraction`` one): not when only named ``splits`` are given."""
    return not (spec.splits and not {"test", "test_fraction", "stratify"} & spec.model_fields_set)


def matches(d: Any, selector: dict[str, list[Any]]) -> bool:
    """Whether every attribute named in ``selector`` has one of its listed values in ``d``."""
    return all(d.attrs.get(k) in vals for k, vals in selector.items())


def _named_splits(ctx: RunContext) -> list[Fold]:
    """Each ``evaluate.splits`` entry as a fold: its train part and its test part."""
    data = _learning_set(ctx)
    folds = []
    for name, split in ctx.task.evaluate.splits.items():
        train = data.filter(lambda d, s=split.train: matches(d, s))
        test = data.filter(lambda d, s=split.test: matches(d, s))
        if len(train) == 0 or len(test) == 0:
            part = "train" if len(train) == 0 else "test"
            raise DataError(f"evaluate.splits.{name}.{part}: no demonstration matches {getattr(split, part)}")
        both = sorted(set(train.names) & set(test.names))
        if both:
            raise DataError(f"evaluate.splits.{name}: the demonstrations {both} match both the train part "
                            f"{split.train} and the test part {split.test}; a test demonstration must not "
                            "be learnt from")
        ctx.details.setdefault("splits", {})[name] = {"train": len(train), "test": len(test)}
        folds.append((name, train, test))
    return folds


def _record_evaluation(ctx: RunContext) -> None:
    """``details.evaluation``: how test demonstrations were placed and what the alignment saw."""
    info: dict[str, Any] = {"test_samples": "every recorded sample of each test demonstration"}
    if ctx.task.align is not None:
        info["alignment"] = ("fitted on the training demonstrations of each fold only; the reference of "
                             "each fold is in details.folds")
        info["test_alignment"] = ctx.task.evaluate.test_alignment
        if ctx.task.evaluate.test_alignment == "causal":
            info["causal_reference"] = ("open-end DTW of the samples before each one onto the fold's policy mean "
                                        "at the test demonstration's task inputs (onto the fold's reference "
                                        "demonstration where the inputs vary along a demonstration)")
    else:
        info["test_alignment"] = "none (no align section: every demonstration at its own phase)"
    ctx.details["evaluation"] = info


def run_with_variants(ctx: RunContext, make_folds: Callable[[RunContext], list[Fold]], what: str) -> None:
    """Run the protocol's folds (``make_folds(ctx)``), then the named splits, for the task's policy
    and then for every variant on exactly the same folds (the same training and test
    demonstrations): the work of the built-in ``leave_one_out`` and ``train_test`` protocols
    (:mod:`lfdkit.builtins.protocols`), usable by a plugin's protocol with its own folds."""
    protocol_options(ctx)
    _record_evaluation(ctx)
    _record_units(ctx, list(ctx.task.evaluate.metrics))
    main = make_folds(ctx)
    named = _named_splits(ctx)
    policies: list[tuple[Any, str]] = [(None, "")]
    policies += [(v.policy, f"{name}.") for name, v in ctx.task.evaluate.variants.items()]
    groups: list[FoldGroup] = []  # every fold of every policy: independent jobs (ctx.executor)
    for spec, prefix in policies:
        if main:
            groups.append((main, spec, prefix))
        groups += [([(name, train, test)], spec, f"{prefix}{name}.") for name, train, test in named]
    _run_folds(ctx, groups, what)


def online_adaptation(ctx: RunContext) -> None:
    """For each held-out demonstration (``evaluate.holdout``): at every ``step`` phase samples,
    condition the learnt policy on the motion observed so far (via-points) and measure the MSPE
    (thesis 6.114) of the rest against the truth, demonstrations-only vs adaptive; reports the
    final-third MSPEs and their ratio, averaged over outputs and per output (``[<output>]``). The
    held-out demonstrations take no part in the alignment and are used at their own phase, every
    recorded sample. Options: ``step`` (samples, integer >= 1 and fewer than a
    held-out demonstration's samples, default 5), ``via_variance`` (output units squared, > 0,
    default 1e-6), ``max_obs`` (integer 1 to 1000000, default 200)."""
    from lfdkit.adaptation.online import online_adaptation_mspe

    if ctx.holdout is None:
        raise DataError("evaluate: online_adaptation needs held-out demonstrations (evaluate.holdout)")
    opts = protocol_options(ctx)
    _record_evaluation(ctx)
    if ctx.task.align is not None:
        ctx.details["evaluation"]["alignment"] = ("fitted on the demonstrations learnt from; the held-out "
                                                  "demonstrations take no part in it (details.alignment)")
    runs = []
    for d in ctx.progress.track(list(ctx.holdout), "online adaptation"):
        X, Y = ctx.test_design(Dataset([d]), ctx.alignment)
        if opts.step >= len(d):
            raise DataError(f"evaluate.options.step: {opts.step} is not fewer than the {len(d)} samples of the "
                            f"held-out demonstration {d.name!r}")
        res = online_adaptation_mspe(ctx.policy, X, Y, step=opts.step, variance=opts.via_variance,
                                     max_obs=opts.max_obs)
        runs.append((d, Y, res))
    prior = [r["final_prior"] for _, _, r in runs]
    adaptive = [r["final_adaptive"] for _, _, r in runs]
    ctx.metrics["mspe_final_prior"] = float(np.mean(prior))
    ctx.metrics["mspe_final_adaptive"] = float(np.mean(adaptive))
    ctx.metrics["mspe_ratio"] = float(np.mean(prior) / np.mean(adaptive))
    from lfdkit.metrics import aggregate_unit, metric_unit

    units = _output_units(ctx)
    table = ctx.details.setdefault("metric_units", {})
    for j, out in enumerate(ctx.task.outputs):  # per output: each in its own units squared
        p = float(np.mean([_final(r["mspe_prior_outputs"][:, j]) for _, _, r in runs]))
        a = float(np.mean([_final(r["mspe_adaptive_outputs"][:, j]) for _, _, r in runs]))
        ctx.metrics[f"mspe_final_prior[{out}]"] = p
        ctx.metrics[f"mspe_final_adaptive[{out}]"] = a
        ctx.metrics[f"mspe_ratio[{out}]"] = p / a if a > 0 else None
        table[f"mspe_final_prior[{out}]"] = table[f"mspe_final_adaptive[{out}]"] = metric_unit("mspe", units[out])
        table[f"mspe_ratio[{out}]"] = "1"
    table["mspe_final_prior"] = table["mspe_final_adaptive"] = aggregate_unit("mspe", units)
    table["mspe_ratio"] = ("mixed: 1, a ratio of MSPEs averaged over outputs of different units (see the "
                           "per-output ratios)" if len(set(units.values())) > 1 else "1")
    ctx.details["online_adaptation"] = [
        {"test": d.name, "final_prior": r["final_prior"], "final_adaptive": r["final_adaptive"],
         "ratio": r["ratio"], "phase": r["phase"], "mspe_prior": r["mspe_prior"], "mspe_adaptive": r["mspe_adaptive"]}
        for d, _, r in runs
    ]
    ctx.cache["online_adaptation"] = runs


def _final(values: np.ndarray, final_fraction: float = 1.0 / 3.0) -> float:
    """Mean of the last ``final_fraction`` of ``values`` (T,), as ``online_adaptation_mspe``'s
    ``final_*`` summaries."""
    start = int(np.floor(len(values) * (1.0 - final_fraction)))
    return float(np.mean(values[start:]))


#: the fold makers of the built-in protocols (:mod:`lfdkit.builtins.protocols`)
leave_one_out_folds = _leave_one_out
train_test_folds = _train_test
