"""Sums and products of kernels, thesis (3.48)-(3.51).

``k1 + k2`` and ``k1 * k2`` build these; nested sums (products) are flattened, so
``(k1 + k2) + k3`` is one :class:`Sum` of three kernels.

In a product only the product of the factors' scales (their variances) is identifiable: ``v1 k1 *
v2 k2`` depends on ``v1 v2`` alone, so a likelihood fit of both lets them drift apart until bounds
stop them. :func:`fix_redundant_scales` (``Product(..., scales="one")``, the default of the task
file's ``type: product``) leaves one factor's scale free and fixes the others' at their values. Each child applies its own
``active_dims``, which is how kernels over different input columns are combined
(thesis 6.3.3: sum and product composition across input dimensions); contract tests draw
each child's columns from that child (:class:`lfdkit.gp.kernels.base.Composite`).
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Composite, Kernel


class _Combination(Composite):
    def __init__(self, kernels: Sequence[Kernel], active_dims: Sequence[int] | None = None):
        super().__init__(active_dims=active_dims)
        flat: list[Kernel] = []
        for k in kernels:
            if not isinstance(k, Kernel):
                raise TypeError(f"{type(self).__name__} takes kernels, got {type(k).__name__}")
            # flatten only children of the same kind that do not restrict columns themselves
            if type(k) is type(self) and k.active_dims is None:
                flat.extend(k.kernels)
            else:
                flat.append(k)
        if not flat:
            raise ValueError(f"{type(self).__name__} needs at least one kernel")
        self.kernels: list[Kernel] = flat

    def to_spec(self) -> dict[str, Any]:
        spec: dict[str, Any] = {"type": self.type_name, "kernels": [k.to_spec() for k in self.kernels]}
        if self.active_dims is not None:
            spec["active_dims"] = list(self.active_dims)
        return spec

    def _parts(self, X1: torch.Tensor, X2: torch.Tensor) -> list[torch.Tensor]:
        return [k.K(X1, X2) for k in self.kernels]

    def _parts_diag(self, X: torch.Tensor) -> list[torch.Tensor]:
        return [k.Kdiag(X) for k in self.kernels]


class Sum(_Combination):
    """k(x, x') = sum_i k_i(x, x'), thesis (3.49)."""

    type_name = "sum"

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        parts = self._parts(X1, X2)
        out = parts[0]
        for p in parts[1:]:
            out = out + p
        return out

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        parts = self._parts_diag(X)
        out = parts[0]
        for p in parts[1:]:
            out = out + p
        return out

    def __add__(self, other: Kernel) -> Kernel:
        return Sum([self, other])


def fix_redundant_scales(kernels: Sequence[Kernel]) -> list[int]:
    """Fix the scale hyperparameters of all factors of a product but one; the indices fixed.

    A factor's scale is :meth:`Kernel.scale` (``variance``; ``shared_variance`` and
    ``category_variance`` together for compound symmetry, ...). It counts as *free* when every
    one of its parameters is free and has no prior (a prior identifies it). When two or more
    factors have a free scale, the one kept free is the first whose scale has several parameters
    (compound symmetry: its ratio is identifiable and must stay free), else the first; every
    other factor with a one-parameter scale gets it fixed at its current value. Factors with
    several scale parameters besides the kept one stay free (fixing one would restrict them):
    their redundancy is left to the at-bound warnings of the fit.
    """
    free = [i for i, k in enumerate(kernels)
            if k.scale() and all(not p.fixed and p.prior is None for p in k.scale())]
    if len(free) < 2:
        return []
    keep = next((i for i in free if len(kernels[i].scale()) > 1), free[0])
    done = []
    for i in free:
        params = kernels[i].scale()
        if i != keep and len(params) == 1 and params[0].size == 1:
            params[0].fixed = True
            params[0].raw.requires_grad_(False)
            done.append(i)
    return done


class Product(_Combination):
    """k(x, x') = prod_i k_i(x, x') (zero-mean factors), thesis (3.51).

    Args:
        kernels: the factors (nested products without ``active_dims`` are flattened).
        scales: ``"all"`` (default here; ``k1 * k2`` too) leaves every factor's scale as given;
            ``"one"`` fixes the redundant ones (:func:`fix_redundant_scales`; the task file's default).
    """

    type_name = "product"

    def __init__(self, kernels: Sequence[Kernel], active_dims: Sequence[int] | None = None, scales: str = "all"):
        super().__init__(kernels, active_dims=active_dims)
        if scales not in ("all", "one"):
            raise ValueError(f"product scales must be 'all' or 'one', got {scales!r}")
        self.scales = scales
        #: the factors whose scale this product fixed (``scales="one"``)
        self.fixed_scales: list[int] = fix_redundant_scales(self.kernels) if scales == "one" else []

    def to_spec(self) -> dict[str, Any]:
        spec = super().to_spec()
        spec["scales"] = self.scales
        return spec

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        parts = self._parts(X1, X2)
        out = parts[0]
        for p in parts[1:]:
            out = out * p
        return out

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        parts = self._parts_diag(X)
        out = parts[0]
        for p in parts[1:]:
            out = out * p
        return out
