"""Check, when a task file is validated, that each policy kernel fits the task's inputs.

Kernels are validated field by field, but whether a kernel can read the task's design matrix
(its ``active_dims`` inside the columns, an ``se3`` kernel on six pose columns, one lengthscale
per column it sees, as many categories as the categorical input has levels) only shows when it
is evaluated. :func:`kernel_problems` evaluates every kernel a policy spec holds on a few
synthetic rows of the task's inputs (reals 0.1-0.9, integers 1-3, every category code, small
poses) and reports what fails, so that ``lfdkit validate`` catches it, not the fit.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from lfdkit.spec.base import ComponentSpec


def dry_design(variables: Sequence[Any]) -> np.ndarray:
    """``(n, D)`` valid inputs of the task's variables (``VariableSpec``-like: name, type, levels)."""
    n = max([3] + [len(v.levels or []) for v in variables if v.type == "categorical"])
    cols: list[np.ndarray] = []
    i = np.arange(n, dtype=np.float64)
    for v in variables:
        if v.type == "integer":
            cols.append(1.0 + i % 3)
        elif v.type == "categorical":
            cols.append(i % max(len(v.levels or []), 1))
        elif v.type == "se3":
            small = 0.1 * (1 + i % 3)
            cols += [small, 0.5 * small, 0 * i, small, -small, 0 * i]
        else:
            cols.append(np.linspace(0.1, 0.9, n))
    return np.column_stack(cols) if cols else np.zeros((n, 0))


def _kernel_fields(spec: ComponentSpec) -> list[tuple[tuple[Any, ...], ComponentSpec]]:
    """(location inside ``spec``, kernel spec) of the kernels ``spec``'s fields hold directly."""
    found = []
    for name in type(spec).model_fields:
        value = getattr(spec, name, None)
        items = list(enumerate(value)) if isinstance(value, list) else [(None, value)]
        for i, item in items:
            if isinstance(item, ComponentSpec) and item.kind == "kernel":
                found.append(((name,) if i is None else (name, i), item))
    return found


def kernel_problems(policy: ComponentSpec, variables: Sequence[Any],
                    at: tuple[Any, ...] = ("policy",)) -> list[tuple[tuple[Any, ...], str]]:
    """(location, message) for every kernel of ``policy`` that cannot be evaluated on the inputs."""
    X = dry_design(variables)
    names = ", ".join(f"{v.name} ({v.type})" for v in variables)
    problems = []
    for loc, spec in _kernel_fields(policy):
        try:
            kernel = spec.build()
        except Exception as exc:  # noqa: BLE001 - e.g. a starting value outside its bounds
            problems.append((at + loc, str(exc).strip() or type(exc).__name__))
            continue
        try:
            kernel(X)
            kernel.diag(X)
        except Exception as exc:  # noqa: BLE001 - any failure is a mismatch to report
            msg = str(exc).strip() or type(exc).__name__
            problems.append((at + loc, f"this kernel does not fit the task's inputs [{names}], "
                                       f"{X.shape[1]} design column(s): {msg}"))
    return problems


def derivative_problems(policy: ComponentSpec, variables: Sequence[Any], wrt: str,
                        at: tuple[Any, ...] = ("policy",)) -> list[tuple[tuple[Any, ...], str]]:
    """(location, message) when ``policy`` cannot take derivatives with respect to input ``wrt``.

    A policy that takes derivative observations says which columns it can differentiate through
    a ``check_derivative_dim(column)`` method (``gp_derivative``); others are checked at run time.
    """
    column, dim = 0, None
    for v in variables:
        if v.name == wrt:
            dim = column
        column += 6 if v.type == "se3" else 1
    if dim is None:
        return []  # reported by the task's own check of derivatives.wrt
    given = getattr(policy, "derivative_dim", None)
    try:
        built = policy.build()
    except Exception:  # noqa: BLE001 - a build failure is reported by kernel_problems
        return []
    check = getattr(built, "check_derivative_dim", None)
    if check is None:
        return []
    try:
        check(dim if given is None else given)
    except Exception as exc:  # noqa: BLE001
        return [(at + ("kernel",), str(exc).strip())]
    return []


__all__ = ["derivative_problems", "dry_design", "kernel_problems"]
