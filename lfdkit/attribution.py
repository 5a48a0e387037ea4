"""Attributing errors raised inside a component's code: the one wrapper every stage uses.

Every call into a component (a spec's ``build`` or validators, an interface's ``load``, an
aligner's ``align``/``fit``, a policy's ``fit``/``predict``/``save``/``load_state``, an
adaptation's ``apply``, a backend's ``execute``, an evaluation protocol's ``run``, a metric)
runs inside :func:`component_errors`. An exception escaping it becomes one line::

    learn: kernel 'spectral_mixture' (lfdkit-spectral 0.3.1) raised RuntimeError: ...

naming the stage, the kind and type, the distribution and version that provides it (from the
registry's :class:`~lfdkit.registry.Entry`) and the exception:

- an :class:`~lfdkit.errors.LfdkitError` the component raises on purpose (``DataError``, ...)
  keeps its class and message, prefixed with the stage and component
  (``acquire: interface 'csv' (lfdkit 0.1.0): demos/a.csv: no such file``); its
  :attr:`~lfdkit.errors.LfdkitError.message` holds the message without the prefix. So does a
  ``ValueError``, which the contracts (:mod:`lfdkit.contracts`) allow for a setting or input
  that does not fit (it becomes an ``LfdkitError``: exit status 2);
- any other exception (``KeyError``, ``RuntimeError``, ``ZeroDivisionError``, ...) is a bug in
  the component: it becomes a :class:`~lfdkit.errors.ComponentError` naming the exception's type
  (the CLI's exit status 3 for every such plugin failure; the original is chained, ``--debug``
  shows its traceback);
- an ``OSError`` (disk full, permissions) passes unchanged: the CLI reports it with its path.

Nesting: wrappers nest (an evaluation protocol fits policies, a policy evaluates its kernels).
The innermost wrapper attributes the error and the outer ones pass it on unchanged; the stage
named is the outermost one (a policy fitted inside ``evaluate`` reports ``evaluate: policy ...``).
A kernel is not called through a wrapper of its own (it is called many times inside a fit);
instead, when an error escapes a wrapper, the traceback's frames are searched for the innermost
one running a method of a :class:`~lfdkit.gp.kernels.base.Kernel` (its ``self``), or of a
:class:`~lfdkit.spec.base.ComponentSpec` (a validator or ``build``, its ``self`` or ``cls``): the
error is attributed to that component (``learn: kernel 'se' (lfdkit 0.1.0) of policy 'gp'
raised ...``), so a bug in a plugin kernel names the kernel and its package, not the policy.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from types import TracebackType
from typing import Any

from lfdkit.errors import Attribution, ComponentError, LfdkitError, SpecError

#: the outermost stage of the wrappers now open (a nested wrapper reports it)
_STAGE: ContextVar[str | None] = ContextVar("lfdkit_stage", default=None)
#: how many component failures (:class:`ComponentError`) were attributed in this context: a
#: validation that turns them into problem lines still lets ``lfdkit run`` exit with status 3
_FAILURES: ContextVar[int] = ContextVar("lfdkit_component_failures", default=0)


def component_failures() -> int:
    """The number of :class:`ComponentError` attributed so far in this context."""
    return _FAILURES.get()


def provider(kind: str, name: str) -> tuple[str, str]:
    """(distribution, version) that registers ``kind`` type ``name``; both packages of a name
    claimed twice; ``("an unregistered component", "")`` when none does."""
    from lfdkit.registry import get_registry

    try:
        registry = get_registry()
    except LfdkitError:
        return ("an unregistered component", "")
    entry = registry.entries.get(kind, {}).get(name)
    if entry is not None:
        return entry.package, entry.version
    claimants = registry.conflicts.get(kind, {}).get(name)
    if claimants:
        return " / ".join(f"{e.package} {e.version}" for e in claimants), ""
    return ("an unregistered component", "")


def component_in_traceback(tb: TracebackType | None) -> tuple[str, str] | None:
    """(kind, type name) of the innermost kernel or component spec whose method is on the stack
    of ``tb``, None when there is none."""
    kernel_base = sys.modules.get("lfdkit.gp.kernels.base")
    spec_base = sys.modules.get("lfdkit.spec.base")
    found: tuple[str, str] | None = None
    for frame, _ in traceback.walk_tb(tb):  # outermost first: the last match is the innermost
        local = frame.f_locals
        obj = local.get("self", local.get("cls"))
        if kernel_base is not None and isinstance(obj, kernel_base.Kernel):
            name = obj.__dict__.get("type_name") or type(obj).type_name
            if name:
                found = ("kernel", str(name))
        elif spec_base is not None:
            cls = obj if isinstance(obj, type) else type(obj)
            if issubclass(cls, spec_base.ComponentSpec) and cls.kind and "type" in cls.model_fields:
                found = (cls.kind, cls.type_name())
    return found


def attribute(exc: BaseException, stage: str, kind: str, name: str) -> LfdkitError:
    """The attributed error for ``exc`` raised inside ``kind`` ``name``'s code during ``stage``
    (raise it ``from exc``); ``exc`` itself when it is attributed already."""
    if isinstance(exc, LfdkitError) and exc.attribution is not None:
        return exc
    inner = component_in_traceback(exc.__traceback__)
    within = ""
    if inner is not None and inner != (kind, name):
        within = f"{kind} {name!r}"
        kind, name = inner
    package, version = provider(kind, name)
    who = Attribution(stage, kind, name, package, version, within)
    prefix = who.prefix
    new: LfdkitError
    if isinstance(exc, ValueError):  # a setting or input that does not fit, by the contracts
        message = one_line(exc)
        new = LfdkitError(f"{prefix}: {message}")
    elif isinstance(exc, LfdkitError):
        message = str(exc).strip() or type(exc).__name__
        if isinstance(exc, SpecError):
            new = SpecError([f"{prefix}: {p}" for p in exc.problems] or [prefix])
        else:
            try:
                new = type(exc)(f"{prefix}: {message}")
            except TypeError:  # a subclass with another constructor
                new = LfdkitError(f"{prefix}: {message}")
    else:
        message = f"{type(exc).__name__}: {one_line(exc)}"
        new = ComponentError(f"{prefix} raised {message}")
        _FAILURES.set(_FAILURES.get() + 1)
    new.attribution = who
    new.message = message
    return new


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (``KeyError('x')`` -> ``'x'``; empty -> its type)."""
    text = " ".join(part.strip() for part in str(exc).splitlines() if part.strip())
    return text or type(exc).__name__


@contextmanager
def component_errors(stage: str, kind: str, name: str) -> Iterator[None]:
    """Run a call into the code of component ``kind`` ``name`` (its registered type name) during
    ``stage``; an exception escaping it is attributed (:func:`attribute`). ``KeyboardInterrupt``
    and ``SystemExit`` pass through."""
    outer = _STAGE.get()
    token = _STAGE.set(outer or stage)
    try:
        yield
    except OSError:
        raise  # the system's (disk full, permissions): reported with its path
    except Exception as exc:
        attributed = attribute(exc, outer or stage, kind, name)
        if attributed is exc:
            raise
        raise attributed from exc
    finally:
        _STAGE.reset(token)


def current_stage() -> str | None:
    """The stage of the outermost open :func:`component_errors` (None outside one)."""
    return _STAGE.get()


def described(spec: Any) -> tuple[str, str]:
    """(kind, type name) of a component spec object."""
    return str(type(spec).kind), str(spec.type)


__all__ = ["attribute", "component_failures", "component_in_traceback", "component_errors", "current_stage", "described", "one_line", "provider"]
