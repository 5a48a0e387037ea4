"""Torch-free stand-ins of the stationary kernels for ``lfdkit validate`` (plumbing, no numerics).

:mod:`lfdkit.spec.kernelcheck` builds every kernel of a task file and evaluates it on a few
synthetic rows, so that a kernel that cannot read the task's design matrix is reported by
``lfdkit validate`` rather than by the fit. Building a real kernel imports torch (seconds),
which validation does not otherwise need. For the kernels of most task files (``se``,
``matern``, ``rq`` without priors) :func:`dry_kernel` gives a stand-in that performs the same
checks as building and evaluating the real one, in numpy, and raises the same ``ValueError``
messages:

- building: for each hyperparameter in the kernel's order (``lengthscale``, ``variance``, then
  ``alpha``), the checks of :class:`lfdkit.gp.params.Parameter` (transform, finite and > 0,
  bounds ``0 <= lower < upper``, the initial value inside its bounds with a relative slack of
  1e-9), each message prefixed with ``"<type> kernel: "`` as :meth:`Kernel._add_parameter` does;
  ``active_dims`` as :class:`lfdkit.gp.kernels.base.Kernel` checks it;
- evaluating ``K(X)``: ``active_dims`` inside the columns (:meth:`Kernel._select`) and one
  lengthscale or one per column seen (:meth:`Stationary._scaled`).

Anything else (priors, other kernel types, plugin kernels) returns ``None``: the caller builds
the real kernel. ``tests/spec/test_drykernel.py`` checks that the stand-in reports exactly what
the real kernel does, on valid and broken specs.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from lfdkit.gp.paramcheck import BOUNDS_RTOL, DEFAULT_BOUNDS, TRANSFORMS, check_parameter  # noqa: F401

#: Spec type -> (class name in messages, hyperparameters in the order the kernel declares them).
_STATIONARY: dict[str, tuple[str, tuple[str, ...]]] = {
    "se": ("SE", ("lengthscale", "variance")),
    "matern": ("Matern", ("lengthscale", "variance")),
    "rq": ("RationalQuadratic", ("lengthscale", "variance", "alpha")),
}
def _check_parameter(name: str, value: Any, transform: str, bounds: tuple[float, float] | None) -> None:
    """The checks of ``Parameter(value, transform=, bounds=, name=)``; ``ValueError`` as it raises."""
    check_parameter(value, transform, bounds, name)


class DryStationary:
    """What ``kernelcheck`` reads of a built stationary kernel, without torch: ``active_dims``,
    ``type_name``, the class's ``input_type`` ("real"), and ``__call__`` / ``diag`` that raise
    what the real kernel's evaluation raises on inputs it cannot read (nothing otherwise)."""

    input_type = "real"

    def __init__(self, type_name: str, class_name: str, active_dims: Sequence[int] | None,
                 n_lengthscales: int | None):
        self.type_name = type_name
        self._class_name = class_name
        self.active_dims: list[int] | None = None if active_dims is None else [int(i) for i in active_dims]
        self._n_ls = n_lengthscales  # None: one scalar lengthscale (fits any number of columns)

    def _seen(self, X: np.ndarray) -> int:
        """Columns the kernel sees of X (n, d), as ``Kernel._select`` and ``Stationary._scaled`` check them."""
        X = np.asarray(X)
        width = X.shape[1] if X.ndim == 2 else 1
        if self.active_dims is not None:
            if max(self.active_dims) >= width:
                raise ValueError(f"active_dims {self.active_dims} out of range for inputs with {width} columns")
            width = len(self.active_dims)
        return width

    def __call__(self, X1: np.ndarray, X2: np.ndarray | None = None) -> None:
        width = self._seen(X1)
        if self._n_ls is not None and self._n_ls != width:
            raise ValueError(f"{self._class_name} has {self._n_ls} lengthscales but the inputs have {width} columns")

    def diag(self, X: np.ndarray) -> None:
        self._seen(X)


def dry_kernel(spec: Any) -> DryStationary | None:
    """A torch-free stand-in of ``spec.build()`` for a stationary kernel spec without priors
    (raising the ``ValueError`` the real build raises), or ``None``: build the real kernel."""
    kind = getattr(spec, "kind", None)
    entry = _STATIONARY.get(getattr(spec, "type", None)) if kind == "kernel" else None
    if entry is None or type(spec).__module__ != "lfdkit.builtins.kernels" or getattr(spec, "priors", None):
        return None
    class_name, names = entry
    active_dims = getattr(spec, "active_dims", None)
    if active_dims is not None and (not list(active_dims) or min(active_dims) < 0):
        raise ValueError(f"{spec.type} kernel: active_dims must list at least one "
                         f"input column >= 0 (leave active_dims out for all columns), got {list(active_dims)}")
    transform = getattr(spec, "transform", "exp")
    given_bounds = dict(getattr(spec, "bounds", None) or {})
    for name in names:
        value = getattr(spec, name)
        bounds = tuple(given_bounds[name]) if name in given_bounds else None
        try:
            _check_parameter(name, value, transform, bounds)  # type: ignore[arg-type]
        except ValueError as exc:
            raise ValueError(f"{spec.type} kernel: {exc}") from None
    ls = getattr(spec, "lengthscale")
    if isinstance(ls, list) and not ls:
        return None  # an empty vector: leave it to the real kernel
    return DryStationary(spec.type, class_name, active_dims, len(ls) if isinstance(ls, list) else None)


__all__ = ["DryStationary", "dry_kernel"]
