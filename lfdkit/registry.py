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
    #: the registered object itself for the kinds a task file names by a bare string
    #: (``protocol``, ``metric``: :class:`lfdkit.contracts.EvaluationProtocol` / ``Metric``);
    #: None for spec-class kinds
    component: Any = None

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
    #: kind -> {type name -> every entry claiming it}: names registered by more than one
    #: package. Such a name is left out of :attr:`entries` (no package wins): only a task that
    #: uses it fails (:meth:`get`, :meth:`conflict_message`); ``lfdkit plugins`` lists them.
    conflicts: dict[str, dict[str, list[Entry]]] = field(default_factory=dict)
    #: plugins switched off by the user (``--disable-plugin`` / ``LFDKIT_DISABLE_PLUGINS``)
    disabled: list[str] = field(default_factory=list)

    def add(self, entry: Entry) -> None:
        """Register ``entry``. A name that another entry (another spec class or object) already
        claims goes to :attr:`conflicts` with both, and is no longer registered."""
        if entry.kind not in self.entries:
            raise PluginError(f"{entry.provider}: unknown component kind {entry.kind!r}")
        claimed = self.conflicts.setdefault(entry.kind, {})
        if entry.name in claimed:
            claimed[entry.name].append(entry)
            return
        known = self.entries[entry.kind].get(entry.name)
        if known is not None and not _same(known, entry):
            claimed[entry.name] = [known, entry]
            del self.entries[entry.kind][entry.name]
            return
        self.entries[entry.kind][entry.name] = entry

    def conflict_message(self, kind: str, name: Any) -> str | None:
        """``kernel type 'x' is registered by pkg-a 1.0 (mod) and by pkg-b 2.0 (mod); ...``, or
        None when ``name`` is not claimed twice."""
        claimants = self.conflicts.get(kind, {}).get(name) if isinstance(name, str) else None
        if not claimants:
            return None
        return (f"{kind} type {name!r} is registered by {' and by '.join(e.provider for e in claimants)}; "
                "uninstall one of them, or switch one off with lfdkit --disable-plugin NAME "
                "(or LFDKIT_DISABLE_PLUGINS=NAME)")

    def conflict_lines(self) -> list[str]:
        """One :meth:`conflict_message` per doubly claimed type name, kind by kind."""
        return [msg for kind in self.conflicts for name in sorted(self.conflicts[kind])
                if (msg := self.conflict_message(kind, name)) is not None]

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
            conflict = self.conflict_message(kind, name) if kind in self.entries else None
            if conflict is not None:
                raise SpecError([conflict]) from None
            if kind not in self.entries:
                raise SpecError([f"unknown component kind {kind!r}; kinds are {', '.join(KINDS)}"]) from None
            raise SpecError([unknown_type_message(kind, name, self.names(kind))]) from None

    def component(self, kind: str, name: str) -> Any:
        """The registered object of a bare-name kind (``protocol``, ``metric``); a
        :class:`SpecError` as :meth:`get` for an unknown or doubly claimed name."""
        return self.get(kind, name).component

    def all(self) -> list[Entry]:
        return [self.entries[k][n] for k in KINDS for n in self.names(k)]


def _same(a: Entry, b: Entry) -> bool:
    """Whether two entries are one registration seen twice (the same class or object)."""
    return a.spec_class is b.spec_class and a.component is b.component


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
