"""Exception hierarchy of lfdkit.

Every error a user can cause (bad task file, bad data, unknown plugin) is an
:class:`LfdkitError`; the CLI prints its message without a traceback and exits
non-zero. Numerical failures are typed so that callers can react to them.
"""

from __future__ import annotations


class LfdkitError(Exception):
    """Base class of every error lfdkit raises on purpose."""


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


class DataError(LfdkitError):
    """Demonstration data is missing, malformed or contains non-finite values."""


class NumericalError(LfdkitError):
    """A numerical routine failed (e.g. a matrix that is not positive definite)."""


class NotPositiveDefiniteError(NumericalError):
    """Cholesky failed even after adding the largest allowed jitter."""
