"""lfdkit hook implementations of lfdkit-xsens: the ``mvnx`` interface and ``lfdkit xsens`` commands."""

from __future__ import annotations

from lfdkit.plugin import hookimpl


@hookimpl
def lfdkit_register_interfaces() -> list[type]:
    from lfdkit_xsens.generated import XsensGeneratedSpec
    from lfdkit_xsens.interface import MvnxSpec

    return [MvnxSpec, XsensGeneratedSpec]


@hookimpl
def lfdkit_register_backends() -> list[type]:
    from lfdkit_xsens.teleop_spec import TeleopSpec

    return [TeleopSpec]


@hookimpl
def lfdkit_register_commands() -> list[object]:
    from lfdkit_xsens.commands import commands

    return commands()
