"""Built-in evaluation protocols (kind ``protocol``), registered through
``lfdkit_register_protocols`` exactly as a plugin's would be. The work is done by
:mod:`lfdkit.evaluation` (imported when a protocol runs, so that registering stays cheap)."""

from __future__ import annotations

from typing import Any

from lfdkit import hookimpl
from lfdkit.contracts import EvaluationProtocol

#: ``evaluate`` settings every fold-based protocol reads
_FOLDS_USE = frozenset({"variants", "splits", "metrics", "test_alignment"})


class LeaveOneOut(EvaluationProtocol):
    """Refit (alignment and policy) without each demonstration in turn and score on every recorded
    sample of the held-out one; then the named splits; the same folds for every variant. Option
    ``within`` (a demonstration attribute): learn each fold only from the other demonstrations of
    the held-out one's group (``within: shape``: leave one out within each LASA shape)."""

    name = "leave_one_out"
    uses = _FOLDS_USE

    @property
    def options(self) -> Any:  # type: ignore[override]
        """``within``: a demonstration attribute (e.g. ``shape``); each fold then trains only on the
        other demonstrations with the held-out one's value of it (LASA: per shape)."""
        from lfdkit.evaluation import LeaveOneOutOptions

        return LeaveOneOutOptions

    def run(self, context: Any) -> None:
        from lfdkit.evaluation import leave_one_out_folds, run_with_variants

        run_with_variants(context, leave_one_out_folds, "leave-one-out folds")


class TrainTest(EvaluationProtocol):
    """Fit on the training part and score on the test part (``test`` names, or a seeded random
    ``test_fraction`` stratified by ``stratify``), alignment and policy fitted on the training
    part only, every recorded sample of the test part scored. With ``splits`` and none of ``test``,
    ``test_fraction``, ``stratify`` given, only the named splits are run (no random split)."""

    name = "train_test"
    uses = _FOLDS_USE | {"test", "test_fraction", "stratify"}

    def run(self, context: Any) -> None:
        from lfdkit.evaluation import run_with_variants, train_test_folds

        run_with_variants(context, train_test_folds, "train/test split")


class OnlineAdaptation(EvaluationProtocol):
    """For each held-out demonstration (``evaluate.holdout``): at every ``step`` phase samples,
    condition the learnt policy on the motion observed so far (via-points) and measure the MSPE
    (thesis 6.114) of the rest against the truth, demonstrations-only vs adaptive; reports the
    final-third MSPEs and their ratio, averaged over outputs and per output (``[<output>]``). The
    held-out demonstrations take no part in the alignment and are used at their own phase, every
    recorded sample. Options: ``step`` (samples, integer >= 1 and fewer than a
    held-out demonstration's samples, default 5), ``via_variance`` (output units squared, > 0,
    default 1e-6), ``max_obs`` (integer 1 to 1000000, default 200)."""

    name = "online_adaptation"
    uses: frozenset[str] = frozenset()

    @property
    def options(self) -> Any:  # type: ignore[override]
        from lfdkit.evaluation import OnlineAdaptationOptions

        return OnlineAdaptationOptions

    def run(self, context: Any) -> None:
        from lfdkit.evaluation import online_adaptation

        online_adaptation(context)


@hookimpl
def lfdkit_register_protocols() -> list[EvaluationProtocol]:
    return [LeaveOneOut(), TrainTest(), OnlineAdaptation()]
