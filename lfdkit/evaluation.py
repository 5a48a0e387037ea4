"""Evaluation protocols of the pipeline's ``evaluate`` stage.

Each protocol takes the :class:`lfdkit.pipeline.RunContext`, refits fresh
policies from the task's spec where it needs to, and records metrics
(``ctx.metrics``: scalars and per-fold lists) and details (``ctx.details``).
The metric functions themselves are numerics in :mod:`lfdkit.metrics`.

A protocol declares, with :func:`protocol`, which ``evaluate`` settings it reads (``uses``:
any of ``test``, ``test_fraction``, ``stratify``, ``variants``, ``splits``) and the model of its
``evaluate.options``; ``lfdkit validate`` then reports settings it would ignore and bad or
unknown options at their lines. A protocol registered without a declaration is not checked.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from lfdkit.data.demonstration import Dataset
from lfdkit.errors import DataError, SpecError
from lfdkit.spec.types import PositiveFloat, PositiveInt

if TYPE_CHECKING:
    from lfdkit.pipeline import RunContext


class NoOptions(BaseModel):
    """A protocol without options: every key of ``evaluate.options`` is an error."""

    model_config = ConfigDict(extra="forbid")


class OnlineAdaptationOptions(BaseModel):
    """``evaluate.options`` of ``online_adaptation``."""

    model_config = ConfigDict(extra="forbid")

    step: PositiveInt = Field(5, description="adapt every step phase samples (fewer than the samples of "
                                             "a held-out demonstration)")
    via_variance: PositiveFloat = Field(1e-6, description="via-point variance of each observation, output units^2")
    max_obs: PositiveInt = Field(200, description="at most this many observed samples per step")


def protocol(*, uses: tuple[str, ...] = (), options: type[BaseModel] = NoOptions
             ) -> Callable[[Callable[[RunContext], None]], Callable[[RunContext], None]]:
    """Declare what an evaluation protocol reads: the ``evaluate`` settings in ``uses`` and its
    ``evaluate.options`` model (pydantic, ``extra="forbid"``); see the module docstring."""

    def mark(fn: Callable[[RunContext], None]) -> Callable[[RunContext], None]:
        fn.uses = frozenset(uses)  # type: ignore[attr-defined]
        fn.options = options  # type: ignore[attr-defined]
        return fn

    return mark


def option_problems(name: str, options: dict[str, Any],
                    protocols: dict[str, Callable[..., Any]] | None = None) -> list[tuple[tuple[Any, ...], str]]:
    """Problems of ``evaluate.options`` for protocol ``name`` as (location, message) pairs."""
    fn = (PROTOCOLS if protocols is None else protocols).get(name)
    model = getattr(fn, "options", None)
    if model is None:
        return []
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
    model = getattr(PROTOCOLS.get(name), "options", None) or NoOptions
    problems = option_problems(name, ctx.task.evaluate.options)
    if problems:
        raise SpecError([f"{'.'.join(map(str, loc))}: {msg}" for loc, msg in problems])
    return model.model_validate(ctx.task.evaluate.options)


def score(name: str, Y: np.ndarray, pred: Any) -> float:
    """Metric ``name`` of a prediction against ``Y`` (n, m).

    NLPD and coverage use the prediction's own distribution when it has one
    (``logpdf(Y)`` and ``interval(level)``, e.g. a Student-t predictive); other
    metrics, and Gaussian predictions, use ``mean`` and ``var``.
    """
    from lfdkit.errors import NumericalError
    from lfdkit.metrics import METRICS, _prepare

    # the prediction's own logpdf/interval bypass the metrics' checks: a NaN mean or variance
    # gave a NaN NLPD and a coverage of 0 (NaN never lies inside an interval), silently
    _prepare(Y, pred.mean, pred.var)
    if name == "nlpd" and hasattr(pred, "logpdf"):
        value = float(-np.mean(pred.logpdf(Y)))
    elif name == "coverage95" and hasattr(pred, "interval"):
        lo, hi = pred.interval(0.95)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise NumericalError("metric coverage95: the predictive interval holds NaN or inf")
        value = float(np.mean((Y >= lo) & (Y <= hi)))
    else:
        value = float(METRICS[name](Y, pred.mean, pred.var))
    if not np.isfinite(value):
        raise NumericalError(f"metric {name}: the score is {value} (the predictive density of a test "
                             "value underflows or the prediction is degenerate)")
    return value


def _score(ctx: RunContext, policy: Any, test: Dataset) -> dict[str, Any]:
    """Metrics of ``policy`` on every sample of ``test``, plus its predictions."""
    X, Y = ctx.design(test)
    pred = policy.predict(X)
    scores = {name: score(name, Y, pred) for name in ctx.task.evaluate.metrics}
    return {"scores": scores, "X": X, "Y": Y, "mean": np.asarray(pred.mean), "var": np.asarray(pred.var)}


def _summarise(ctx: RunContext, folds: list[tuple[str, dict[str, Any]]], prefix: str = "") -> None:
    """Mean metrics (and per-fold lists) into ``ctx.metrics`` under ``prefix``."""
    names = ctx.task.evaluate.metrics
    for name in names:
        values = [f["scores"][name] for _, f in folds]
        ctx.metrics[f"{prefix}{name}"] = float(np.mean(values))
        if len(folds) > 1:
            ctx.metrics[f"{prefix}{name}_per_fold"] = values
    key = prefix.rstrip(".") or "main"
    ctx.details.setdefault("folds", {})[key] = [{"test": label, **f["scores"]} for label, f in folds]
    ctx.cache.setdefault("folds", {})[key] = folds


def _leave_one_out(ctx: RunContext, spec: Any, prefix: str) -> None:
    """Refit without each demonstration in turn and score on all samples of the held-out one."""
    data = ctx.dataset
    if len(data) < 2:
        raise DataError("evaluate: leave_one_out needs at least 2 demonstrations")
    label = f" ({prefix.rstrip('.')})" if prefix else ""
    folds = []
    for held_out, rest in ctx.progress.track(list(data.leave_one_out()), f"leave-one-out folds{label}"):
        policy = ctx.fit_policy(rest, spec)
        folds.append((held_out.name, _score(ctx, policy, Dataset([held_out]))))
    _summarise(ctx, folds, prefix)


def _stratified_split(ctx: RunContext) -> tuple[Dataset, Dataset]:
    """The train_test split: named test demonstrations, or a seeded random (stratified) fraction."""
    spec = ctx.task.evaluate
    data = ctx.dataset
    if spec.test is not None:
        train, test = data.split(spec.test)
        if len(train) == 0:
            held = f" ({len(ctx.holdout)} more are held out by evaluate.holdout)" if ctx.holdout is not None else ""
            raise DataError(f"evaluate.test names every one of the {len(data)} demonstrations to learn from"
                            f"{held}; the training set is empty: leave at least one out of 'test'")
        return train, test
    rng = np.random.default_rng(ctx.seed)  # the same split for every variant
    buckets: dict[tuple[Any, ...], list[str]] = {}
    for d in data:
        try:
            key = tuple(d.attrs[a] for a in spec.stratify or ())
        except KeyError as exc:
            raise DataError(f"evaluate.stratify: demonstration {d.name!r} has no attribute {exc.args[0]!r}") from None
        buckets.setdefault(key, []).append(d.name)
    test: list[str] = []
    for names in buckets.values():
        k = int(round(spec.test_fraction * len(names)))
        test += [names[i] for i in rng.choice(len(names), size=k, replace=False)]
    if not test or len(test) == len(data):
        part = "test" if not test else "training"
        strata = ""
        if spec.stratify:
            sizes = sorted(len(v) for v in buckets.values())
            strata = (f" (evaluate.stratify {list(spec.stratify)}: {len(buckets)} groups of sizes {sizes}, "
                      f"round(test_fraction * size) demonstrations tested in each)")
        raise DataError(f"evaluate.test_fraction: {spec.test_fraction} of the {len(data)} demonstrations leaves no "
                        f"{part} demonstration{strata}")
    return data.split(test)


def _train_test(ctx: RunContext, spec: Any, prefix: str) -> None:
    """Fit on the training part and score on the test part (``test`` names, or a seeded random
    ``test_fraction`` stratified by ``stratify``)."""
    train, test = _stratified_split(ctx)
    policy = ctx.fit_policy(train, spec)
    _summarise(ctx, [("test", _score(ctx, policy, test))], prefix)
    ctx.details["split"] = {"train": train.names, "test": test.names}


def matches(d: Any, selector: dict[str, list[Any]]) -> bool:
    """Whether every attribute named in ``selector`` has one of its listed values in ``d``."""
    return all(d.attrs.get(k) in vals for k, vals in selector.items())


def _named_splits(ctx: RunContext) -> None:
    """Each ``evaluate.splits`` entry: fit on its train part, test on its test part."""
    for name, split in ctx.task.evaluate.splits.items():
        train = ctx.dataset.filter(lambda d, s=split.train: matches(d, s))
        test = ctx.dataset.filter(lambda d, s=split.test: matches(d, s))
        if len(train) == 0 or len(test) == 0:
            part = "train" if len(train) == 0 else "test"
            raise DataError(f"evaluate.splits.{name}.{part}: no demonstration matches {getattr(split, part)}")
        both = sorted(set(train.names) & set(test.names))
        if both:
            raise DataError(f"evaluate.splits.{name}: the demonstrations {both} match both the train part "
                            f"{split.train} and the test part {split.test}; a test demonstration must not "
                            "be learnt from")
        policy = ctx.fit_policy(train)
        _summarise(ctx, [(name, _score(ctx, policy, test))], f"{name}.")
        ctx.details.setdefault("splits", {})[name] = {"train": len(train), "test": len(test)}


def _with_variants(fold: Callable[[RunContext, Any, str], None], uses: tuple[str, ...] = ()
                   ) -> Callable[[RunContext], None]:
    """Run ``fold`` for the task's policy, then for every variant, then the named splits."""

    def run(ctx: RunContext) -> None:
        protocol_options(ctx)
        fold(ctx, None, "")
        variants = ctx.task.evaluate.variants
        for name, variant in ctx.progress.track(list(variants.items()), "variants") if variants else ():
            fold(ctx, variant.policy, f"{name}.")
        _named_splits(ctx)

    run.__doc__ = fold.__doc__
    return protocol(uses=("variants", "splits", *uses))(run)


@protocol(options=OnlineAdaptationOptions)
def online_adaptation(ctx: RunContext) -> None:
    """For each held-out demonstration (``evaluate.holdout``): at every ``step`` phase samples,
    condition the learnt policy on the motion observed so far (via-points) and measure the MSPE
    (thesis 6.114) of the rest against the truth, demonstrations-only vs adaptive; reports the
    final-third MSPEs and their ratio. Options: ``step`` (samples, integer >= 1 and fewer than a
    held-out demonstration's samples, default 5), ``via_variance`` (output units squared, > 0,
    default 1e-6), ``max_obs`` (integer >= 1, default 200)."""
    from lfdkit.adaptation.online import online_adaptation_mspe

    if ctx.holdout is None:
        raise DataError("evaluate: online_adaptation needs held-out demonstrations (evaluate.holdout)")
    opts = protocol_options(ctx)
    runs = []
    for d in ctx.progress.track(list(ctx.holdout), "online adaptation"):
        X, Y = ctx.design(Dataset([d]))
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
    ctx.details["online_adaptation"] = [
        {"test": d.name, "final_prior": r["final_prior"], "final_adaptive": r["final_adaptive"],
         "ratio": r["ratio"], "phase": r["phase"], "mspe_prior": r["mspe_prior"], "mspe_adaptive": r["mspe_adaptive"]}
        for d, _, r in runs
    ]
    ctx.cache["online_adaptation"] = runs


#: Evaluation protocols by name (``evaluate.protocol``); each records into ``ctx.metrics``.
PROTOCOLS: dict[str, Callable[[RunContext], None]] = {
    "leave_one_out": _with_variants(_leave_one_out),
    "train_test": _with_variants(_train_test, uses=("test", "test_fraction", "stratify")),
    "online_adaptation": online_adaptation,
}
