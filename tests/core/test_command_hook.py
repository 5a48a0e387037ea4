"""Plugin CLI commands (lfdkit_register_commands): nesting, conflicts, attribution, --debug."""

from __future__ import annotations

import sys
import types

import pytest

from lfdkit import cli, hookimpl
from lfdkit.command import Command
from lfdkit.registry import get_registry, reset_registry


def _module(name: str, commands: list[Command]) -> types.ModuleType:
    mod = types.ModuleType(name)

    @hookimpl
    def lfdkit_register_commands() -> list[Command]:
        return commands

    mod.lfdkit_register_commands = lfdkit_register_commands  # type: ignore[attr-defined]
    return mod


def _hello(args) -> int:
    print(f"hello {args.who}")
    return 0


def _boom(args) -> int:
    raise KeyError("missing")


def _configure(parser) -> None:
    parser.add_argument("--who", default="world")


@pytest.fixture
def plugin_modules(monkeypatch):
    def install(*mods: types.ModuleType) -> None:
        for mod in mods:
            monkeypatch.setitem(sys.modules, mod.__name__, mod)
        import lfdkit.plugins as plugins

        monkeypatch.setattr(plugins, "BUILTIN_MODULES", plugins.BUILTIN_MODULES + tuple(m.__name__ for m in mods))
        reset_registry()

    yield install
    reset_registry()


def test_nested_plugin_command_runs_and_takes_debug_after(plugin_modules, capsys):
    plugin_modules(_module("demo_cmds", [Command("demo hello", "say hello", _configure, _hello),
                                         Command("record pad", "record from a pad", _configure, _hello)]))
    assert cli.main(["demo", "hello", "--who", "you", "--debug"]) == 0
    assert "hello you" in capsys.readouterr().out
    assert cli.main(["record", "pad"]) == 0
    assert cli.main(["demo"]) == cli.EXIT_USER_ERROR
    assert "needs a sub-command" in capsys.readouterr().err


def test_plugin_command_exception_is_one_attributed_line(plugin_modules, capsys):
    plugin_modules(_module("boom_cmds", [Command("boom", "fails", _configure, _boom)]))
    assert cli.main(["boom"]) == cli.EXIT_PLUGIN_ERROR  # every plugin failure: one exit status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "command 'boom'" in err[0] and "raised KeyError" in err[0]
    with pytest.raises(KeyError):
        cli.main(["boom", "--debug"])


def test_conflicting_command_names_leave_the_rest_working(plugin_modules, capsys):
    plugin_modules(_module("a_cmds", [Command("twice", "a", _configure, _hello)]),
                   _module("b_cmds", [Command("twice", "b", _configure, _hello),
                                      Command("run", "steals run", _configure, _hello)]))
    reg = get_registry()
    assert ("twice",) not in reg.commands and ("run",) not in reg.commands
    assert any("'twice'" in c for c in reg.command_conflicts)
    assert any("'run'" in c for c in reg.command_conflicts)
    assert cli.main(["schema"]) == 0
