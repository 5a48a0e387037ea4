"""Commands that plugins (and lfdkit's own optional features) add to the ``lfdkit`` CLI.

A plugin returns :class:`Command` objects from the ``lfdkit_register_commands`` hook::

    from lfdkit.plugin import Command, hookimpl

    def _configure(parser):                       # an argparse.ArgumentParser of its own
        parser.add_argument("--port", type=int, default=9763)

    def _run(args) -> int:                        # the parsed argparse.Namespace; exit status
        ...
        return 0

    @hookimpl
    def lfdkit_register_commands():
        return [Command("xsens record", "record an MVN network stream", _configure, _run)]

A name of several words nests: ``"xsens record"`` and ``"xsens replay"`` become
``lfdkit xsens record ...`` and ``lfdkit xsens replay ...``. A command's ``run`` raises
:class:`lfdkit.errors.LfdkitError` (or a subclass) for bad input: the CLI prints its message
on one line and exits with status 2. A name that another package (or lfdkit itself) already
uses is left out of the CLI, and ``lfdkit plugins`` names both providers.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """One ``lfdkit`` sub-command."""

    #: the words after ``lfdkit`` (``"compare"``, ``"xsens record"``)
    name: str
    #: one line for ``lfdkit --help``
    help: str
    #: adds the command's arguments to its own parser
    configure: Callable[[argparse.ArgumentParser], None]
    #: runs the command with the parsed arguments; returns the exit status
    run: Callable[[argparse.Namespace], int]

    @property
    def words(self) -> tuple[str, ...]:
        return tuple(self.name.split())


@dataclass(frozen=True)
class CommandEntry:
    """A registered command and the distribution that provides it."""

    command: Command
    package: str
    version: str

    @property
    def provider(self) -> str:
        return f"{self.package} {self.version}"
