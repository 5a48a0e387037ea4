"""Exception hierarchy of lfdkit.

Every error a user can cause (bad task file, bad data, unknown plugin) is an
:class:`LfdkitError`; the CLI prints its message without a traceback and exits
non-zero. Numerical failures are typed so that callers can react to them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Attribution:
    """Who raised an error inside a component's code (:mod:`lfdkit.attribution`)."""

    stage: str  #: pipeline stage (``acquire``, ``learn``, ...) or command step (``validate``, ``load``)
    kind: str  #: component kind (``kernel``, ``policy``, ...)
    name: str  #: registered type name
    package: str  #: distribution that provides it
    version: str  #: its version
    within: str = ""  #: the enclosing component (``policy 'gp'``) when a nested one raised

    @property
    def prefix(self) -> str:
        """``learn: kernel 'se' (lfdkit 0.1.0)`` (``... of policy 'gp'`` when nested)."""
        inside = f" of {self.within}" if self.within else ""
        who = " ".join(part for part in (self.package, self.version) if part)
        return f"{self.stage}: {self.kind} {self.name!r}{f' ({who})' if who else ''}{inside}"


class LfdkitError(Exception):
    """Base class of every error lfdkit raises on purpose."""

    #: set when the error was raised inside a component's code (its message then starts with
    #: :attr:`Attribution.prefix`); ``message`` is then the component's own message
    attribution: Attribution | None = None
    message: str = ""


class SpecError(LfdkitError):
    """A task file or component mapping is invalid.

    ``problems`` holds one line per problem, each formatted as
    ``FILE:LINE:COL: dotted.field.path: message`` when the source is known.
    """

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class PluginError(LfdkitError):
    """A plugin could not be loaded, or two plugins register the same type name."""


class ComponentError(LfdkitError):
    """An exception that is not an :class:`LfdkitError` escaped a component's code (a bug in the
    component, or a case it does not handle): one line ``STAGE: KIND 'TYPE' (PACKAGE VERSION)
    raised EXCEPTION: MESSAGE`` (:mod:`lfdkit.attribution`); the CLI exits with status 3
    (``lfdkit.cli.EXIT_PLUGIN_ERROR``), the original exception is chained (``--debug``)."""


class DataError(LfdkitError):
    """Demonstration data is missing, malformed or contains non-finite values."""


class NumericalError(LfdkitError):
    """A numerical routine failed (e.g. a matrix that is not positive definite)."""


class NotPositiveDefiniteError(NumericalError):
    """Cholesky failed even after adding the largest allowed jitter."""
