"""lfdkit's own optional commands, registered through ``lfdkit_register_commands`` exactly as a
plugin's (:mod:`lfdkit.command`); each command lives in its own module, imported only when it runs
or configures its parser."""

from __future__ import annotations

import argparse

from lfdkit import hookimpl
from lfdkit.command import Command


def _sweep_configure(parser: argparse.ArgumentParser) -> None:
    from lfdkit.sweep import configure

    configure(parser)


def _sweep_run(args: argparse.Namespace) -> int:
    from lfdkit.sweep import run

    return run(args)


def _compare_configure(parser: argparse.ArgumentParser) -> None:
    from lfdkit.compare import configure

    configure(parser)


def _compare_run(args: argparse.Namespace) -> int:
    from lfdkit.compare import run

    return run(args)


def _suggest_configure(parser: argparse.ArgumentParser) -> None:
    from lfdkit.suggest import configure

    configure(parser)


def _suggest_run(args: argparse.Namespace) -> int:
    from lfdkit.suggest import run

    return run(args)


@hookimpl
def lfdkit_register_commands() -> list[Command]:
    return [
        Command("suggest", "rank candidate settings of a task variable for the next demonstration "
                "(expected variance reduction)", _suggest_configure, _suggest_run),
        Command("compare", "run one task's evaluation for several policies; table, paired tests, plot",
                _compare_configure, _compare_run),
        Command("sweep", "run a task over the product of settings (--set KEY=V1,V2); one table + plot",
                _sweep_configure, _sweep_run),
    ]
