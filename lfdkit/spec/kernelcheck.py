"""Check, when a task file is validated, that each policy kernel fits the task's inputs.

Kernels are validated field by field, but whether a kernel can read the task's design matrix
(its ``active_dims`` inside the columns, an ``se3`` kernel on six pose columns, one lengthscale
per column it sees, as many categories as the categorical input has levels) only shows when it
is evaluated. :func:`kernel_problems` evaluates every kernel a policy spec holds (also those of
its sub-specs, e.g. the log-variance kernel of a heteroscedastic ``uncertainty``) on a few
synthetic rows of the task's inputs (reals 0.1-0.9, integers 1-3, every category code, small
poses) and reports what fails, so that ``lfdkit validate`` catches it, not the fit.

It also compares each kernel's declared ``input_type`` (:attr:`lfdkit.gp.kernels.base.Kernel.input_type`)
with the types of the task inputs behind the columns it sees (following ``active_dims`` through
nested kernels as the kernels do), checks the lengthscales of SE correlations against the
columns, and, given the task's outputs and adaptations, the sizes a spec ties to them (a spec's
``size_problems(columns, outputs)``, with the names of the design columns and outputs: LMC noise and coregionalisation, via-point widths).
"""

from __future__ import annotations

from typing import Any, Iterator, Sequence

import numpy as np
from pydantic import BaseModel

from lfdkit.errors import LfdkitError
from lfdkit.inputs import InputSchema
from lfdkit.spec.base import ComponentSpec
from lfdkit.spec.drykernel import dry_kernel

Problems = list[tuple[tuple[Any, ...], str]]

#: What each kernel input type accepts (task input types) and how a message names it.
_ACCEPTS: dict[str, tuple[tuple[str, ...], str]] = {
    "real": (("real", "integer"), "real (or integer) inputs"),
    "integer": (("integer",), "integer inputs"),
    "categorical": (("categorical",), "categorical inputs (category codes)"),
    "se3": (("se3",), "se3 (pose) inputs"),
}


def dry_design(variables: Sequence[Any]) -> np.ndarray:
    """``(n, D)`` valid inputs of the task's variables (``VariableSpec``-like: name, type, levels),
    made by the one input encoder (:meth:`lfdkit.inputs.InputSchema.example`)."""
    return InputSchema.from_specs(variables).example()


def _column_variables(variables: Sequence[Any]) -> list[Any]:
    """The task variable behind each design column (an ``se3`` variable fills 6)."""

    return InputSchema.from_specs(variables).column_variables()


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


def _models(obj: Any, loc: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], BaseModel]]:
    """(location, model) of ``obj`` and every model nested in its fields, lists and mappings,
    not descending into kernels (a kernel's own kernels are checked through it)."""
    if isinstance(obj, BaseModel):
        yield loc, obj
        if isinstance(obj, ComponentSpec) and obj.kind == "kernel":
            return
        for name in type(obj).model_fields:
            yield from _models(getattr(obj, name, None), loc + (name,))
    elif isinstance(obj, (list, tuple)):
        for i, item in enumerate(obj):
            yield from _models(item, loc + (i,))
    elif isinstance(obj, dict):
        for key, item in obj.items():
            yield from _models(item, loc + (key,))


def _build(spec: ComponentSpec) -> Any:
    """``spec.build()``, or for a stationary kernel its torch-free stand-in, which checks and
    raises the same (:func:`lfdkit.spec.drykernel.dry_kernel`): validation then needs no torch."""
    return dry_kernel(spec) or spec.build()


def _kernel_name(kernel: Any) -> str:
    return getattr(kernel, "type_name", "") or type(kernel).__name__


def _input_type_problems(spec: ComponentSpec, kernel: Any, scope: list[int], columns: list[Any],
                         loc: tuple[Any, ...]) -> Problems:
    """Kernels of ``spec`` (built: ``kernel``) whose input type does not match the task inputs of
    the columns they see; ``scope``: the design columns the enclosing kernel sees."""
    dims = kernel.active_dims
    seen = list(scope) if dims is None else [scope[i] for i in dims if 0 <= i < len(scope)]
    kind = getattr(type(kernel), "input_type", "real")
    if kind is None:  # a combination: each child on the columns it selects
        problems: Problems = []
        for sub, child in _kernel_fields(spec):
            try:
                built = _build(child)
            except Exception:  # noqa: BLE001 - reported when the whole kernel is built
                continue
            problems += _input_type_problems(child, built, seen, columns, loc + sub)
        return problems
    if kind not in _ACCEPTS:  # "any" (Constant, White) or a type this check does not know
        return []
    accepts, what = _ACCEPTS[kind]
    variables = list({id(columns[c]): columns[c] for c in seen}.values())
    wrong = [v for v in variables if v.type not in accepts]
    name = _kernel_name(kernel)
    if wrong:
        listed = ", ".join(f"{v.name!r} ({v.type})" for v in wrong)
        hint = ("restrict it with active_dims to the inputs it is for" if len(wrong) < len(variables)
                else "use a kernel for that input type, or declare the input's type in 'inputs'")
        return [(loc, f"{name} kernel is for {what}, but it sees input{'s' if len(wrong) > 1 else ''} "
                      f"{listed}; {hint}")]
    if kind == "categorical" and len(variables) == 1 and variables[0].levels:
        v = variables[0]
        m = getattr(kernel, "levels", None)
        field = "groups" if "groups" in type(spec).model_fields else "levels"
        given = getattr(spec, "levels", None)
        at = loc + (field,) if field in spec.model_fields_set else loc
        if isinstance(m, int) and m != len(v.levels):
            fix = ("give one group per level" if field == "groups"
                   else f"give {len(v.levels)}, or leave levels out: they come from the input")
            return [(at, f"{name} kernel has {m} level(s), but input {v.name!r} has {len(v.levels)} "
                         f"({', '.join(v.levels)}); {fix}")]
        if isinstance(given, list) and list(given) != list(v.levels):
            return [(at, f"{name} kernel levels [{', '.join(given)}] are not those of input {v.name!r} "
                         f"[{', '.join(v.levels)}] (codes follow the input's order); leave levels out")]
    return []


def _check_kernel(spec: ComponentSpec, X: np.ndarray, variables: Sequence[Any], names: str,
                  loc: tuple[Any, ...], scope: list[int] | None = None) -> Problems:
    """Problems of the kernel ``spec`` on the design columns ``scope`` of ``X`` (default: all).

    When a combination (sum, product, ...) cannot be built or evaluated, each of its kernels is
    checked on the columns it sees, so that every failing kernel is named at its own location
    in one pass (not only the first, at the combination)."""
    top = scope is None
    scope = list(range(X.shape[1])) if scope is None else scope
    Xs = X[:, scope]
    try:
        kernel = _build(spec)
    except Exception as exc:  # noqa: BLE001 - e.g. a starting value outside its bounds
        return _build_failures(spec, loc) or [(loc, _build_message(spec, exc))]
    try:
        kernel(Xs)
        kernel.diag(Xs)
    except Exception as exc:  # noqa: BLE001 - reported, as a mismatch or as the kernel's own failure
        if not isinstance(exc, _MISMATCH):  # a bug in the kernel's code, not the task's inputs
            return [(loc, _raised(spec, exc))]
        msg = str(exc).strip() or type(exc).__name__
        if top:
            what = f"the task's inputs [{names}], {X.shape[1]} design column(s)"
        else:
            cols = _column_variables(variables)
            dims = kernel.active_dims
            own = list(scope) if dims is None else [scope[i] for i in dims if 0 <= i < len(scope)]
            seen = ", ".join(dict.fromkeys(f"{cols[c].name} ({cols[c].type})" for c in own))
            what = f"the {len(own)} design column(s) it sees [{seen}]"
        combination = getattr(type(kernel), "input_type", "real") is None  # children see its columns
        return ((_child_problems(spec, X, variables, names, loc, scope) if combination else [])
                or [(loc, f"this kernel does not fit {what}: {msg}")])
    return _input_type_problems(spec, kernel, scope, _column_variables(variables), loc)


def _build_failures(spec: ComponentSpec, loc: tuple[Any, ...]) -> Problems:
    """The kernels inside ``spec`` that cannot be built, each at its own location (the deepest
    failing one on each path); empty when every kernel ``spec`` holds builds."""
    problems: Problems = []
    for sub, child in _kernel_fields(spec):
        try:
            _build(child)
        except Exception as exc:  # noqa: BLE001 - reported as the kernel says it
            problems += _build_failures(child, loc + sub) or [(loc + sub, _build_message(child, exc))]
    return problems


#: What a kernel raises, by its contract (:class:`lfdkit.contracts.KernelLike`), for inputs it
#: cannot read: reported as "this kernel does not fit ...". Any other exception is a failure of
#: the kernel's own code, reported as such (:func:`_raised`).
_MISMATCH: tuple[type[BaseException], ...] = (ValueError, LfdkitError)


def _raised(spec: ComponentSpec, exc: BaseException) -> str:
    """``validate: kernel 'x' (package version) raised RuntimeError: ...`` (lfdkit.attribution)."""
    from lfdkit.attribution import attribute

    attributed = attribute(exc, "validate", spec.kind, spec.type)
    return str(attributed)


def _build_message(spec: ComponentSpec, exc: BaseException) -> str:
    """What a kernel's ``build`` raised: its own message for an lfdkit error or ``ValueError`` (a
    setting it refuses), else the attributed line (:func:`_raised`)."""
    if isinstance(exc, _MISMATCH):
        return str(exc).strip() or type(exc).__name__
    return _raised(spec, exc)


def _child_problems(spec: ComponentSpec, X: np.ndarray, variables: Sequence[Any], names: str,
                    loc: tuple[Any, ...], scope: list[int]) -> Problems:
    """Problems of the kernels a combination ``spec`` holds, each on the columns it sees (the
    combination's ``active_dims`` select among ``scope``); empty when ``spec`` holds none, or when
    its own ``active_dims`` leave the columns (then the combination itself is at fault)."""
    children = _kernel_fields(spec)
    dims = getattr(spec, "active_dims", None)
    if not children or (dims is not None and any(not 0 <= d < len(scope) for d in dims)):
        return []
    seen = list(scope) if dims is None else [scope[d] for d in dims]
    problems: Problems = []
    for sub, child in children:
        problems += _check_kernel(child, X, variables, names, loc + sub, seen)
    return problems


def _correlation_problems(model: BaseModel, width: int, names: str, loc: tuple[Any, ...]) -> Problems:
    """A correlation with a list ``lengthscale`` (``{type: se, lengthscale: [...]}``) needs one
    lengthscale or one per column."""
    lengthscale = getattr(model, "lengthscale", None)
    if isinstance(lengthscale, list) and len(lengthscale) not in (1, width):
        return [(loc + ("lengthscale",), f"{len(lengthscale)} lengthscales for {width} design column(s) "
                                         f"[{names}]; give one, or one per column")]
    return []


def kernel_problems(policy: ComponentSpec, variables: Sequence[Any], at: tuple[Any, ...] = ("policy",),
                    outputs: Sequence[str] | None = None,
                    adapt: Sequence[ComponentSpec] = ()) -> Problems:
    """(location, message) for every kernel of ``policy`` (and of its sub-specs) that cannot be
    evaluated on the inputs or whose input type does not match theirs, SE correlations with the
    wrong number of lengthscales, a ``derivative_dim`` outside the columns and, with ``outputs``
    (the task's output names), the sizes ``policy`` and the adaptation specs ``adapt`` (located
    at ``adapt[i]``) tie to the inputs and outputs (their ``size_problems(columns, outputs)``)."""
    X = dry_design(variables)
    width = X.shape[1]
    names = ", ".join(f"{v.name} ({v.type})" for v in variables)
    problems: Problems = []
    for loc, model in _models(policy):
        if isinstance(model, ComponentSpec) and model.kind == "kernel":
            problems += _check_kernel(model, X, variables, names, at + loc)
        else:
            problems += _correlation_problems(model, width, names, at + loc)
    dim = getattr(policy, "derivative_dim", None)
    if isinstance(dim, int) and dim >= width:
        problems.append((at + ("derivative_dim",), f"column {dim} is not an input column: the task's inputs "
                                                   f"[{names}] have {width} column(s) (0..{width - 1})"))
    if outputs is not None:
        columns = InputSchema.from_specs(variables).column_names()
        problems += _size_problems(policy, columns, list(outputs), at)
        for i, spec in enumerate(adapt):
            for loc, model in _models(spec):
                if isinstance(model, BaseModel) and not isinstance(model, ComponentSpec):
                    problems += _correlation_problems(model, width, names, ("adapt", i) + loc)
            problems += _size_problems(spec, columns, list(outputs), ("adapt", i))
    return problems


def _size_problems(spec: ComponentSpec, columns: list[str], outputs: list[str], at: tuple[Any, ...]) -> Problems:
    return [(at + tuple(loc), msg) for loc, msg in spec.size_problems(columns, outputs)]  # declared (ComponentSpec)


def derivative_problems(policy: ComponentSpec, variables: Sequence[Any], wrt: str,
                        at: tuple[Any, ...] = ("policy",)) -> Problems:
    """(location, message) when ``policy`` cannot take derivatives with respect to input ``wrt``.

    A ``derivative_dim`` the policy spec gives must be the column of ``wrt`` (the derivative
    observations refer to it). A policy that takes derivative observations says which columns
    it can differentiate through a ``check_derivative_dim(column)`` method (``gp_derivative``);
    others are checked at run time.
    """

    schema = InputSchema.from_specs(variables)
    slices = schema.slices()
    if wrt not in slices:
        return []  # reported by the task's own check of derivatives.wrt
    dim = slices[wrt].start
    given = getattr(policy, "derivative_dim", None)
    if given is not None and given != dim and given < schema.width:  # beyond the columns: kernel_problems
        return [(at + ("derivative_dim",), f"column {given} is not the column of derivatives.wrt {wrt!r} "
                                           f"(column {dim}), which the derivative observations refer to; "
                                           f"leave derivative_dim out (it follows derivatives.wrt) or give {dim}")]
    try:
        built = policy.build()
    except Exception:  # noqa: BLE001 - a build failure is reported by kernel_problems
        return []
    check = getattr(built, "check_derivative_dim", None)
    if check is None:
        return []
    try:
        check(dim)
    except Exception as exc:  # noqa: BLE001
        return [(at + ("kernel",), str(exc).strip())]
    return []


__all__ = ["derivative_problems", "dry_design", "kernel_problems"]
