"""Sums and products of kernels, thesis (3.48)-(3.51).

``k1 + k2`` and ``k1 * k2`` build these; nested sums (products) are flattened, so
``(k1 + k2) + k3`` is one :class:`Sum` of three kernels. Each child applies its own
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


class Product(_Combination):
    """k(x, x') = prod_i k_i(x, x') (zero-mean factors), thesis (3.51)."""

    type_name = "product"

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
