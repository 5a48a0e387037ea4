"""Hook specifications of lfdkit (specifications only, no implementations).

Each hook registers component *types*, not behaviour: it returns a list of
spec classes (subclasses of :class:`lfdkit.spec.base.ComponentSpec`), each
keyed by its ``type: Literal["name"]`` field. The core collects them into the
registry after every plugin has loaded and builds the task-file model from
them. Built-in components are registered through exactly these hooks.

A plugin package exposes a module through the entry-point group ``lfdkit``::

    [project.entry-points.lfdkit]
    mykernels = "mykernels.plugin"

and implements any of the hooks below with ``@lfdkit.hookimpl``.
"""

from __future__ import annotations

import pluggy

hookspec = pluggy.HookspecMarker("lfdkit")

#: Component kinds and the hook that registers each.
KINDS: tuple[str, ...] = (
    "kernel",
    "uncertainty",
    "aligner",
    "adaptation",
    "interface",
    "backend",
    "policy",
)


@hookspec
def lfdkit_register_kernels() -> list[type]:
    """Return covariance-function spec classes (kind ``kernel``).

    Built objects follow :class:`lfdkit.gp.kernels.base.Kernel`:
    ``k(X1, X2) -> (n1, n2)`` array and ``k.diag(X) -> (n,)``.
    """


@hookspec
def lfdkit_register_uncertaintys() -> list[type]:
    """Return task-uncertainty (noise model) spec classes (kind ``uncertainty``)."""


@hookspec
def lfdkit_register_aligners() -> list[type]:
    """Return temporal-alignment spec classes (kind ``aligner``).

    Built objects take a list of demonstrations and return them aligned on a
    common phase.
    """


@hookspec
def lfdkit_register_adaptations() -> list[type]:
    """Return policy-adaptation spec classes (kind ``adaptation``).

    Built objects return a *new* policy and never modify the one given.
    """


@hookspec
def lfdkit_register_interfaces() -> list[type]:
    """Return demonstration-source spec classes (kind ``interface``).

    Built objects have ``load(rng=None, base_dir=None) -> list[Demonstration]``; relative
    paths are resolved against ``base_dir`` (the task file's folder).
    """


@hookspec
def lfdkit_register_backends() -> list[type]:
    """Return robot-backend spec classes (kind ``backend``).

    Built objects have ``execute(policy, context) -> dict`` of metrics.
    """


@hookspec
def lfdkit_register_policys() -> list[type]:
    """Return policy (model) spec classes (kind ``policy``).

    Built objects have ``fit(X, Y)``, ``predict(Xs, full_cov=False)``,
    ``save(dir)`` and a classmethod ``load(dir)``.
    """


@hookspec
def lfdkit_register_commands() -> list[object]:
    """Return :class:`lfdkit.command.Command` objects: sub-commands of the ``lfdkit`` CLI
    (``lfdkit xsens record ...``). Not a component kind: commands are not named in task files."""


def hook_name(kind: str) -> str:
    """Name of the registration hook of ``kind`` (``kernel`` -> ``lfdkit_register_kernels``)."""
    return f"lfdkit_register_{kind}s"
