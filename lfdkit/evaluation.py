"""Evaluation protocols of the pipeline's ``evaluate`` stage.

Each protocol takes the :class:`lfdkit.pipeline.RunContext`, refits fresh
policies from the task's spec where it needs to, and records metrics
(``ctx.metrics``: scalars and per-fold lists) and details (``ctx.details``).
The metric functions themselves are numerics in :mod:`lfdkit.metrics`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from lfdkit.data.demonstration import Dataset

if TYPE_CHECKING:
    from lfdkit.pipeline import RunContext


def _score(ctx: RunContext, policy: Any, test: Dataset) -> dict[str, Any]:
    """Metrics of ``policy`` on every sample of ``test``, plus its predictions."""
    from lfdkit.metrics import METRICS

    X, Y = ctx.design(test)
    pred = policy.predict(X)
    scores = {name: float(METRICS[name](Y, pred.mean, pred.var)) for name in ctx.task.evaluate.metrics}
    return {"scores": scores, "X": X, "Y": Y, "mean": np.asarray(pred.mean), "var": np.asarray(pred.var)}


def _summarise(ctx: RunContext, folds: list[tuple[str, dict[str, Any]]]) -> None:
    names = ctx.task.evaluate.metrics
    for name in names:
        values = [f["scores"][name] for _, f in folds]
        ctx.metrics[name] = float(np.mean(values))
        if len(folds) > 1:
            ctx.metrics[f"{name}_per_fold"] = values
    ctx.details["folds"] = [{"test": label, **f["scores"]} for label, f in folds]
    ctx.cache["folds"] = folds


def leave_one_out(ctx: RunContext) -> None:
    """Refit without each demonstration in turn; score on all samples of the held-out one."""
    data = ctx.dataset
    if len(data) < 2:
        from lfdkit.errors import DataError

        raise DataError("evaluate: leave_one_out needs at least 2 demonstrations")
    folds = []
    for held_out, rest in ctx.progress.track(list(data.leave_one_out()), "leave-one-out folds"):
        policy = ctx.fit_policy(rest)
        folds.append((held_out.name, _score(ctx, policy, Dataset([held_out]))))
    _summarise(ctx, folds)


def train_test(ctx: RunContext) -> None:
    """Fit on the training demonstrations, score on the test ones (named, or a random fraction)."""
    spec = ctx.task.evaluate
    if spec.test is not None:
        train, test = ctx.dataset.split(spec.test)
    else:
        train, test = ctx.dataset.random_split(spec.test_fraction, ctx.rng)
    policy = ctx.fit_policy(train)
    result = _score(ctx, policy, test)
    _summarise(ctx, [("test", result)])
    ctx.details["train"] = train.names
    ctx.details["test"] = test.names


PROTOCOLS: dict[str, Callable[[RunContext], None]] = {
    "leave_one_out": leave_one_out,
    "train_test": train_test,
}
