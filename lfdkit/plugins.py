"""The plugin manager: built-ins first, then the ``lfdkit`` entry points.

Built-in components are plugin modules registered exactly like third-party
ones; they only differ in being registered without an entry point, so that
``LFDKIT_DISABLE_PLUGIN_AUTOLOAD=1`` (which skips entry points) keeps them.
``LFDKIT_TRACE_HOOKS=1`` (or ``lfdkit --trace-hooks``) prints every hook
call and its results on stderr.

One plugin is switched off by name (compare pytest's ``-p no:NAME``) with
``LFDKIT_DISABLE_PLUGINS=NAME[,NAME...]`` or ``lfdkit --disable-plugin NAME`` (repeatable): NAME is
an entry-point name (the first column of ``lfdkit plugins``' module), a distribution name
(``lfdkit-tiago``) or a built-in module (``lfdkit.builtins.commands``). A type name two packages
register is left out of the registry with both recorded (:attr:`Registry.conflicts`): only a task
that uses it fails, naming both.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import os
import sys
from typing import Any

import pluggy

from lfdkit import hookspecs
from lfdkit.errors import PluginError
from lfdkit.hookspecs import KINDS, OBJECT_KINDS, hook_name
from lfdkit.registry import Entry, Registry

#: Modules holding the built-in hook implementations.
BUILTIN_MODULES: tuple[str, ...] = (
    "lfdkit.builtins.kernels",
    "lfdkit.builtins.structured_kernels",
    "lfdkit.builtins.policies",
    "lfdkit.builtins.multioutput",
    "lfdkit.builtins.interfaces",
    "lfdkit.builtins.aligners",
    "lfdkit.builtins.uncertainties",
    "lfdkit.builtins.adaptations",
    "lfdkit.builtins.protocols",
    "lfdkit.builtins.metrics",
    "lfdkit.builtins.commands",
)

ENTRY_POINT_GROUP = "lfdkit"

#: names of plugins to leave out, comma-separated (``lfdkit --disable-plugin NAME`` sets it too)
DISABLE_ENV = "LFDKIT_DISABLE_PLUGINS"


def disabled_plugins() -> list[str]:
    """The plugin names ``LFDKIT_DISABLE_PLUGINS`` lists (entry-point, distribution or built-in
    module names), in order, without blanks."""
    return [n.strip() for n in os.environ.get(DISABLE_ENV, "").split(",") if n.strip()]


def _normal(name: str) -> str:
    """A distribution name as compared (PEP 503: ``LfdKit_Tiago`` -> ``lfdkit-tiago``)."""
    return "-".join(name.replace("_", "-").replace(".", "-").lower().split("-"))


def _lfdkit_version() -> str:
    from lfdkit import __version__

    return __version__


def make_plugin_manager(autoload: bool | None = None, trace: bool | None = None) -> pluggy.PluginManager:
    """A plugin manager with the built-ins and (unless disabled) the entry-point plugins."""
    pm = pluggy.PluginManager("lfdkit")
    pm.add_hookspecs(hookspecs)
    if trace if trace is not None else os.environ.get("LFDKIT_TRACE_HOOKS") == "1":
        pm.trace.root.setwriter(lambda s: sys.stderr.write(f"[lfdkit hooks] {s}"))
        pm.enable_tracing()
    disabled = set(disabled_plugins())
    for modname in BUILTIN_MODULES:
        if modname in disabled:
            pm.set_blocked(modname)
            continue
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue  # a built-in group not shipped in this version
            raise
        pm.register(module, name=modname)
    if autoload if autoload is not None else os.environ.get("LFDKIT_DISABLE_PLUGIN_AUTOLOAD") != "1":
        _load_entry_points(pm, disabled)
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {exc.plugin!r} implements an unknown hook: {exc}") from exc
    return pm


#: id(plugin module) -> (distribution name, version), for plugins loaded from entry points.
_DISTRIBUTIONS: dict[int, tuple[str, str]] = {}


def _load_entry_points(pm: pluggy.PluginManager, disabled: set[str] | None = None) -> None:
    """Import and register every ``lfdkit`` entry point except the ``disabled`` ones (by entry-point
    or distribution name; not imported at all); a failure names the plugin and package."""
    off = {_normal(n) for n in disabled or ()} | set(disabled or ())
    for ep in md.entry_points(group=ENTRY_POINT_GROUP):
        if pm.get_plugin(ep.name) is not None or pm.is_blocked(ep.name):
            continue
        dist = ep.dist
        if ep.name in off or (dist is not None and _normal(dist.metadata["name"]) in off):
            pm.set_blocked(ep.name)
            continue
        package = f"{dist.metadata['name']} {dist.version}" if dist is not None else "an unknown package"
        try:
            module = ep.load()
        except Exception as exc:  # a broken third-party plugin is a user-facing error
            raise PluginError(
                f"the lfdkit plugin {ep.name!r} ({ep.value}) of {package} failed to import: "
                f"{type(exc).__name__}: {exc}; fix or uninstall that package, or switch it off with "
                f"lfdkit --disable-plugin {ep.name} (LFDKIT_DISABLE_PLUGINS={ep.name})"
            ) from exc
        pm.register(module, name=ep.name)
        if dist is not None:
            _DISTRIBUTIONS[id(module)] = (dist.metadata["name"], dist.version)


def _providers(pm: pluggy.PluginManager) -> dict[int, tuple[str, str]]:
    """id(plugin) -> (distribution name, version)."""
    out = dict(_DISTRIBUTIONS)
    for plugin, dist in pm.list_plugin_distinfo():
        out[id(plugin)] = (dist.metadata["name"], dist.version)
    return out


def collect(pm: pluggy.PluginManager | None = None) -> Registry:
    """Call every registration hook of every plugin and fill a :class:`Registry`."""
    pm = pm or make_plugin_manager()
    providers = _providers(pm)
    registry = Registry(disabled=disabled_plugins())
    for kind in KINDS:
        caller = getattr(pm.hook, hook_name(kind))
        for impl in caller.get_hookimpls():
            plugin_name = impl.plugin_name
            package, version = providers.get(id(impl.plugin), ("lfdkit", _lfdkit_version()))
            others = [p for p in pm.get_plugins() if p is not impl.plugin]
            where = f"the lfdkit plugin {plugin_name!r} of {package} {version}"
            try:
                results: list[Any] = pm.subset_hook_caller(hook_name(kind), remove_plugins=others)()
            except Exception as exc:  # a broken third-party hook is a user-facing error
                raise PluginError(
                    f"{where}: {hook_name(kind)} failed: {type(exc).__name__}: {exc}; fix or uninstall "
                    f"that package, or switch it off with lfdkit --disable-plugin {plugin_name}"
                ) from exc
            for classes in results:
                if classes is None:
                    continue
                if not isinstance(classes, (list, tuple)):
                    raise PluginError(f"{where}: {hook_name(kind)} returned {classes!r}, not a list of "
                                      "ComponentSpec subclasses")
                for cls in classes:
                    if kind in OBJECT_KINDS:
                        name = _check_object(cls, kind, where)
                        registry.add(Entry(kind, name, type(cls), plugin_name, package, version, component=cls))
                        continue
                    _check_spec_class(cls, kind, where)
                    registry.add(Entry(kind, cls.type_name(), cls, plugin_name, package, version))
    _collect_commands(pm, providers, registry)
    return registry


def _collect_commands(pm: pluggy.PluginManager, providers: dict[int, tuple[str, str]],
                      registry: Registry) -> None:
    """Fill ``registry.commands`` from ``lfdkit_register_commands``; a name claimed twice (or a
    core command's name) is left out and recorded in ``registry.command_conflicts``."""
    from lfdkit.command import Command, CommandEntry

    claimed: dict[tuple[str, ...], list[CommandEntry]] = {}
    for impl in pm.hook.lfdkit_register_commands.get_hookimpls():
        package, version = providers.get(id(impl.plugin), ("lfdkit", _lfdkit_version()))
        where = f"the lfdkit plugin {impl.plugin_name!r} of {package} {version}"
        try:
            result = impl.function()
        except Exception as exc:
            raise PluginError(f"{where}: lfdkit_register_commands failed: {type(exc).__name__}: {exc}; "
                              "fix or uninstall that package, or switch it off with "
                              f"lfdkit --disable-plugin {impl.plugin_name}") from exc
        if not isinstance(result, (list, tuple)) or not all(isinstance(c, Command) for c in result):
            raise PluginError(f"{where}: lfdkit_register_commands returned {result!r}, not a list of "
                              "lfdkit.plugin.Command")
        for command in result:
            if not command.words:
                raise PluginError(f"{where}: a command with an empty name")
            claimed.setdefault(command.words, []).append(CommandEntry(command, package, version))
    for words, entries in claimed.items():
        name = " ".join(words)
        if len(entries) > 1:
            registry.command_conflicts.append(
                f"command {name!r} is registered by {' and by '.join(e.provider for e in entries)}; "
                "it is left out until one of them is uninstalled or disabled")
        elif words[0] in CORE_COMMANDS and (len(words) == 1 or words[0] != "record"):
            registry.command_conflicts.append(
                f"command {name!r} of {entries[0].provider} clashes with lfdkit's own {words[0]!r}; left out")
        else:
            registry.commands[words] = entries[0]


#: sub-commands of the core CLI (``record`` is a group that plugins fill: ``lfdkit record tablet``)
CORE_COMMANDS = frozenset({"run", "validate", "init", "plot", "plugins", "schema", "record"})


def _check_spec_class(cls: Any, kind: str, where: str) -> None:
    """``where`` names the plugin and its package (``the lfdkit plugin 'x' of pkg 1.0``)."""
    from lfdkit.spec.base import ComponentSpec

    if not (isinstance(cls, type) and issubclass(cls, ComponentSpec)):
        raise PluginError(f"{where}: {hook_name(kind)} returned {cls!r}, not a ComponentSpec subclass")
    if cls.kind != kind:
        raise PluginError(
            f"{where}: {cls.__name__} declares kind {cls.kind!r} but was returned by {hook_name(kind)}"
        )
    if "type" not in cls.model_fields or cls.model_fields["type"].default in (None, ...):
        raise PluginError(f"{where}: {cls.__name__} needs a field type: Literal[...] = '<name>'")


def _check_object(obj: Any, kind: str, where: str) -> str:
    """The name of a registered protocol or metric object, checked against its contract
    (:class:`lfdkit.contracts.EvaluationProtocol` / :class:`lfdkit.contracts.Metric`)."""
    from lfdkit.contracts import EvaluationProtocol, Metric

    contract = EvaluationProtocol if kind == "protocol" else Metric
    if isinstance(obj, type) or not isinstance(obj, contract):
        raise PluginError(f"{where}: {hook_name(kind)} returned {obj!r}, not an instance of a "
                          f"lfdkit.plugin.{'Protocol' if kind == 'protocol' else 'Metric'} subclass")
    name = obj.name
    if not isinstance(name, str) or not name.isidentifier():
        raise PluginError(f"{where}: {type(obj).__name__}.name must be a name such as 'my_{kind}', got {name!r}")
    if kind == "protocol" and name == "none":
        raise PluginError(f"{where}: the protocol name 'none' is reserved (no evaluation)")
    return name


def installed_distribution_version(name: str) -> str | None:
    try:
        return md.version(name)
    except md.PackageNotFoundError:
        return None
