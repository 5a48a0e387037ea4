"""ANOVA composition of kernels across input dimensions, thesis (6.75).

    k(x, x') = prod_i (1 + k_i(x, x')) - 1 = sum over non-empty subsets S of prod_{i in S} k_i

i.e. every interaction order at once: the sum (6.73) is the order-1 part and the product
(6.74) the order-D part. With ``max_order = q`` only orders 1..q are kept,
``sum_{n=1}^{q} e_n(k_1, ..., k_D)`` with the elementary symmetric polynomials e_n computed by
the Newton-Girard identities (Duvenaud et al., additive GPs). Each order is a sum of products
of PSD kernels, so the result is PSD. Each child applies its own ``active_dims``.

With ``order_variances`` each kept order n gets its own learnt weight sigma_n^2 >= 0
(Duvenaud, Nickisch and Rasmussen, "Additive Gaussian processes", 2011):

    k(x, x') = sum_{n=1}^{q} sigma_n^2 e_n(k_1, ..., k_D)

which is still PSD (a non-negative combination of PSD kernels) and contains both the sum
(only sigma_1 > 0) and the product (only sigma_D > 0) as limits. In (6.75) all weights are 1,
so the share of each order is fixed by the children's variances: the lower orders cannot be
switched off without driving every child variance up. The weighted form lets maximum
likelihood choose the share of every order.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch

from lfdkit.gp.kernels.base import Composite, Kernel


def elementary_symmetric(parts: Sequence[torch.Tensor], max_order: int) -> list[torch.Tensor]:
    """``[e_1, ..., e_q]`` of the tensors ``parts`` (elementwise), Newton-Girard."""
    p = [None] + [sum(t**j for t in parts) for j in range(1, max_order + 1)]
    e = [torch.ones_like(parts[0])]
    for n in range(1, max_order + 1):
        acc = torch.zeros_like(parts[0])
        for j in range(1, n + 1):
            acc = acc + (-1) ** (j - 1) * e[n - j] * p[j]
        e.append(acc / n)
    return e[1:]


def elementary_symmetric_dp(parts: Sequence[torch.Tensor], max_order: int) -> list[torch.Tensor]:
    """``[e_1, ..., e_q]`` of ``parts`` by the recursion e_n <- e_n + k_j e_{n-1} over j.

    Only sums of products (no subtraction), so it stays accurate where Newton-Girard's
    alternating sums cancel; O(q D) elementwise products.
    """
    e = [torch.ones_like(parts[0])] + [torch.zeros_like(parts[0]) for _ in range(max_order)]
    for j, k in enumerate(parts):
        for n in range(min(j + 1, max_order), 0, -1):
            e[n] = e[n] + k * e[n - 1]
    return e[1:]


class Anova(Composite):
    """ANOVA kernel (6.75) of the child kernels.

    Args:
        kernels: the one-dimensional (or any) kernels, each with its own ``active_dims``.
        max_order: keep interaction orders 1..max_order (default: all, exactly (6.75)).
        order_variances: initial weights ``(q,)`` of the kept orders 1..q (``q = max_order`` or
            the number of kernels), a learnt positive hyperparameter ``order_variances``;
            ``None`` (default) keeps (6.75) unweighted.
        **hp: ``fixed`` / ``bounds`` / ``priors`` / ``transform`` of ``order_variances``.
    """

    type_name = "anova"

    def __init__(self, kernels: Sequence[Kernel], max_order: int | None = None,
                 active_dims: Sequence[int] | None = None,
                 order_variances: Sequence[float] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        ks = list(kernels)
        if not ks or not all(isinstance(k, Kernel) for k in ks):
            raise ValueError("anova needs at least one kernel")
        if max_order is not None and int(max_order) < 1:
            raise ValueError(f"anova max_order must be >= 1, got {max_order}")
        self.kernels = ks
        self.max_order = None if max_order is None or int(max_order) >= len(ks) else int(max_order)
        self.weighted = order_variances is not None
        if self.weighted:
            q = self.max_order or len(ks)
            w = list(order_variances.value.detach().numpy()) if hasattr(order_variances, "value") \
                else [float(v) for v in order_variances]  # type: ignore[union-attr]
            if len(w) != q:
                raise ValueError(f"anova order_variances needs one value per kept order (1..{q}), got {len(w)}")
            self._add_parameter("order_variances", order_variances if hasattr(order_variances, "value") else w)

    def _combine(self, parts: list[torch.Tensor]) -> torch.Tensor:
        if self.weighted:
            e = elementary_symmetric_dp(parts, self.max_order or len(parts))
            w = self.order_variances.value
            return sum(w[n] * e[n] for n in range(len(e)))  # type: ignore[return-value]
        if self.max_order is None:
            out = 1.0 + parts[0]
            for t in parts[1:]:
                out = out * (1.0 + t)
            return out - 1.0
        return sum(elementary_symmetric(parts, self.max_order))  # type: ignore[return-value]

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        return self._combine([k.K(X1) if X2 is X1 else k.K(X1, X2) for k in self.kernels])

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        return self._combine([k.Kdiag(X) for k in self.kernels])

    def spec_extra(self) -> dict[str, Any]:
        extra: dict[str, Any] = {"kernels": [k.to_spec() for k in self.kernels]}
        if self.max_order is not None:
            extra["max_order"] = self.max_order
        return extra


__all__ = ["Anova", "elementary_symmetric", "elementary_symmetric_dp"]
