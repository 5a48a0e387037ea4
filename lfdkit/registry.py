"""The registry: for each component kind, type name -> spec class and its provider.

Filled once from the plugin hooks (see :mod:`lfdkit.plugins`); no
mathematics and no component imports here.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any

from lfdkit.errors import PluginError, SpecError
from lfdkit.hookspecs import KINDS


@dataclass(frozen=True)
class Entry:
    """One registered component type."""

    kind: str
    name: str
    spec_class: type
    plugin: str  #: pluggy plugin name (module)
    package: str  #: distribution that provides it
    version: str  #: version of that distribution

    @property
    def provider(self) -> str:
        return f"{self.package} {self.version} ({self.plugin})"


@dataclass
class Registry:
    """Kind -> {type name -> :class:`Entry`}."""

    entries: dict[str, dict[str, Entry]] = field(default_factory=lambda: {k: {} for k in KINDS})
    #: CLI commands added by plugins: words -> :class:`lfdkit.command.CommandEntry`
    commands: dict[tuple[str, ...], Any] = field(default_factory=dict)
    #: one line per command name claimed twice (those commands are left out)
    command_conflicts: list[str] = field(default_factory=list)

    def add(self, entry: Entry) -> None:
        """Register ``entry``; a name registered twice is a :class:`PluginError` naming both."""
        if entry.kind not in self.entries:
            raise PluginError(f"{entry.provider}: unknown component kind {entry.kind!r}")
        known = self.entries[entry.kind].get(entry.name)
        if known is not None and known.spec_class is not entry.spec_class:
            raise PluginError(
                f"{entry.kind} type {entry.name!r} is registered twice: by {known.provider} "
                f"and by {entry.provider}; uninstall one of the two packages"
            )
        self.entries[entry.kind][entry.name] = entry

    def names(self, kind: str) -> list[str]:
        return sorted(self.entries[kind])

    def spec_classes(self, kind: str) -> list[type]:
        if kind not in self.entries:
            raise SpecError([f"unknown component kind {kind!r}; kinds are {', '.join(KINDS)}"])
        return [self.entries[kind][n].spec_class for n in self.names(kind)]

    def get(self, kind: str, name: str) -> Entry:
        """The entry of ``kind``/``name``, or a :class:`SpecError` suggesting a close name."""
        try:
            return self.entries[kind][name]
        except KeyError:
            raise SpecError([unknown_type_message(kind, name, self.names(kind))]) from None

    def all(self) -> list[Entry]:
        return [self.entries[k][n] for k in KINDS for n in self.names(k)]


def unknown_type_message(kind: str, name: Any, installed: list[str]) -> str:
    """``unknown kernel type 'sq'; installed: matern, se; did you mean 'se'?``"""
    msg = f"unknown {kind} type {name!r}; installed {kind} types: {', '.join(installed) or '(none)'}"
    close = difflib.get_close_matches(str(name), installed, n=1, cutoff=0.5)
    if close:
        msg += f"; did you mean {close[0]!r}?"
    return msg


_REGISTRY: Registry | None = None


def get_registry() -> Registry:
    """The process-wide registry, loading plugins on first use."""
    global _REGISTRY
    if _REGISTRY is None:
        from lfdkit.plugins import collect

        _REGISTRY = collect()
    return _REGISTRY


def reset_registry() -> None:
    """Forget the registry (tests); the next :func:`get_registry` reloads plugins.

    Spec classes that already built their schema keep it: call this before any
    task is validated in the process.
    """
    global _REGISTRY
    _REGISTRY = None
