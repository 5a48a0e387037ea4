"""Hook specifications of lfdkit (specifications only, no implementations).

Each hook registers component *types*, not behaviour: it returns a list of
spec classes (subclasses of :class:`lfdkit.spec.base.ComponentSpec`), each
keyed by its ``type: Literal["name"]`` field; the hooks of ``protocol`` and ``metric``
(named in a task file by a bare string) return objects keyed by their ``name``. The core
collects them into the registry after every plugin has loaded and builds the task-file model
from them. Built-in components (protocols and metrics included) are registered through exactly
these hooks. A name two packages register is left out of the registry (only a task using it
fails, naming both; ``lfdkit plugins`` lists the conflict).

A plugin package exposes a module through the entry-point group ``lfdkit``::

    [project.entry-points.lfdkit]
    mykernels = "mykernels.plugin"

and implements any of the hooks below with ``@lfdkit.hookimpl``.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("lfdkit")
#: marks a plugin's hook implementations (re-exported as ``lfdkit.hookimpl`` and ``lfdkit.plugin.hookimpl``)
hookimpl = pluggy.HookimplMarker("lfdkit")

#: Component kinds and the hook that registers each. ``protocol`` and ``metric`` are named in a
#: task file by a bare string (``evaluate.protocol``, ``evaluate.metrics``); their hooks return
#: objects (:class:`lfdkit.contracts.EvaluationProtocol`, :class:`lfdkit.contracts.Metric`)
#: rather than spec classes.
KINDS: tuple[str, ...] = (
    "kernel",
    "uncertainty",
    "aligner",
    "adaptation",
    "interface",
    "backend",
    "policy",
    "protocol",
    "metric",
)

#: The kinds whose hooks return objects keyed by their ``name`` attribute (not spec classes).
OBJECT_KINDS: frozenset[str] = frozenset({"protocol", "metric"})


@hookspec
def lfdkit_register_kernels() -> list[type]:
    """Return covariance-function spec classes (kind ``kernel``; subclasses of
    ``lfdkit.plugin.KernelSpec``).

    Built objects are ``lfdkit.plugin.Kernel`` subclasses: ``k(X1, X2) -> (n1, n2)`` array,
    ``k.diag(X) -> (n,)``, ``k.to_spec()`` with the spec's ``type``. Contract:
    ``lfdkit.testing.check_kernel``.
    """


@hookspec
def lfdkit_register_uncertaintys() -> list[type]:
    """Return task-uncertainty (noise model) spec classes (kind ``uncertainty``).

    Built objects follow :class:`lfdkit.contracts.Uncertainty`: ``make_policy(base) -> Policy``,
    ``to_spec()``. Contract: ``lfdkit.testing.check_uncertainty``.
    """


@hookspec
def lfdkit_register_aligners() -> list[type]:
    """Return temporal-alignment spec classes (kind ``aligner``).

    Built objects follow :class:`lfdkit.contracts.Aligner`: ``align(demos, channels) ->
    list[Demonstration]``, the same number of demonstrations in the same order, every channel
    kept, phases non-decreasing from 0 to 1 (optionally ``fit(demos, channels) -> Alignment``).
    Contract: ``lfdkit.testing.check_aligner``.
    """


@hookspec
def lfdkit_register_adaptations() -> list[type]:
    """Return policy-adaptation spec classes (kind ``adaptation``).

    Built objects follow :class:`lfdkit.contracts.Adaptation`: ``apply(policy, context=None)``
    returns a *new* policy and never modifies the one given; the spec's ``restore`` reloads the
    policies it makes. Contract: ``lfdkit.testing.check_adaptation``.
    """


@hookspec
def lfdkit_register_interfaces() -> list[type]:
    """Return demonstration-source spec classes (kind ``interface``).

    Built objects follow :class:`lfdkit.contracts.Interface`: ``load(rng=None, base_dir=None)
    -> list[Demonstration]`` (both passed by keyword); relative paths are resolved against
    ``base_dir`` (the task file's folder); a missing or malformed file is a ``DataError``.
    Contract: ``lfdkit.testing.check_interface``.
    """


@hookspec
def lfdkit_register_backends() -> list[type]:
    """Return robot-backend spec classes (kind ``backend``).

    Built objects follow :class:`lfdkit.contracts.Backend`: ``execute(policy, context) -> dict``
    of finite metrics, ``context`` an :class:`lfdkit.context.ExecutionContext`. Contract:
    ``lfdkit.testing.check_backend``.
    """


@hookspec
def lfdkit_register_policys() -> list[type]:
    """Return policy (model) spec classes (kind ``policy``).

    Built objects follow :class:`lfdkit.contracts.Policy`: ``fit(X, Y, **data)``,
    ``predict(Xs, full_cov=False) -> Prediction``, ``save(dir)`` and a classmethod ``load(dir)``
    (reloading bit for bit). Contract: ``lfdkit.testing.check_policy``.
    """


@hookspec
def lfdkit_register_protocols() -> list[object]:
    """Return evaluation protocols (kind ``protocol``): objects following
    :class:`lfdkit.contracts.EvaluationProtocol` (subclass it), each keyed by its ``name``,
    the value of a task file's ``evaluate.protocol``.

    ``protocol.run(context)`` scores the task's policy (it may refit fresh ones from the task's
    spec) and records into ``context.metrics``; ``uses`` and ``options`` declare the
    ``evaluate`` settings it reads, which ``lfdkit validate`` checks.
    """


@hookspec
def lfdkit_register_metrics() -> list[object]:
    """Return metrics (kind ``metric``): objects following :class:`lfdkit.contracts.Metric`
    (subclass it), each keyed by its ``name``, as listed in a task file's ``evaluate.metrics``.

    ``metric.score(y_true, prediction) -> float`` and ``metric.per_output(y_true, prediction)
    -> (m,)`` score a prediction against ``y_true (n, m)``.
    """


@hookspec
def lfdkit_register_commands() -> list[object]:
    """Return :class:`lfdkit.command.Command` objects: sub-commands of the ``lfdkit`` CLI
    (``lfdkit xsens record ...``). Not a component kind: commands are not named in task files."""


def hook_name(kind: str) -> str:
    """Name of the registration hook of ``kind`` (``kernel`` -> ``lfdkit_register_kernels``)."""
    return f"lfdkit_register_{kind}s"
