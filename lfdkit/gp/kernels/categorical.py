"""Kernels for categorical task variables, thesis 6.3.2 (6.69)-(6.71).

The kernel's column holds integer codes ``0 .. m-1`` (the index of the category in the task's
``levels``; the data layer maps the strings). Both kernels are parametrised so that **every**
value of their (positive) hyperparameters gives a positive semi-definite kernel, and every
PSD matrix of the structure is reachable.

Compound symmetry (6.69), :class:`CompoundSymmetry`
    ``k(a, b) = v`` if ``a = b`` else ``c``. Written with the m x m matrix of ones J and the
    centring projector ``P = I - J/m``::

        K = shared_variance * J + category_variance * P

    J and P are PSD, so K is PSD for all ``shared_variance, category_variance >= 0``; its
    eigenvalues are ``m * shared_variance`` (on the constant vector) and ``category_variance``.
    Conversely every PSD CS matrix (``v >= c >= -v/(m-1)``, the exact PSD range) is of this form:
    ``v = shared + category (1 - 1/m)``, ``c = shared - category / m``. Negative covariances
    need the number of levels m; without ``levels`` (m unknown) the kernel is
    ``shared_variance + category_variance * delta`` (``c >= 0`` only).

Group compound symmetry (6.70)-(6.71), :class:`GroupCompoundSymmetry`
    The m levels are partitioned into G groups (``groups[a]`` is the group of level a, with
    ``n_g`` levels in group g). With the G x G PSD matrix ``C`` of group covariances, the group
    indicator matrix Z (m x G) and the centring projectors ``P_g`` of each group's block::

        K = Z C Z^T + sum_g within_variance_g * P_g

    so ``k(a, a) = C_gg + w_g (1 - 1/n_g)``, ``k(a, b) = C_gg - w_g / n_g`` within group g, and
    ``k(a, b) = C_gh`` between groups g and h. ``C = D R D`` with ``D = diag(sqrt(group_variance))``
    and the correlation matrix ``R = L L^T`` in the hypersphere (spherical-angle) parametrisation:
    row i of L is the unit vector ``(cos t_i1, sin t_i1 cos t_i2, ..., prod_j sin t_ij)`` with
    ``angles`` in (0, pi); every correlation matrix has such angles. This is exactly the set of
    matrices of the necessary and sufficient conditions quoted in the thesis ([87]: each W_g
    and W_g - mean(W_g) J_g PSD, and the matrix of block means PSD), with one variance per group
    (the thesis' common v is the special case of equal diagonals). Angles pi/2 (the default)
    make the groups uncorrelated; angles near 0 (pi) make them correlated (anti-correlated).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import torch

from lfdkit.gp.kernels.base import Kernel
from lfdkit.gp.params import Parameter


def _codes(X: torch.Tensor, m: int | None, name: str) -> torch.Tensor:
    if X.shape[1] != 1:
        raise ValueError(f"{name} sees one column of category codes, got {X.shape[1]} columns (set active_dims)")
    c = torch.round(X[:, 0]).to(torch.long)
    if bool((c < 0).any()) or (m is not None and bool((c >= m).any())):
        raise ValueError(f"{name}: category codes must be integers in 0..{'m-1' if m is None else m - 1}, "
                         f"got {sorted(set(c.tolist()))}")
    return c


class CompoundSymmetry(Kernel):
    """Compound-symmetry kernel (6.69) for one categorical column (see the module docstring).

    Args:
        levels: number of categories m (enables negative covariances); None: unknown.
        shared_variance: variance of the component common to all categories (``c`` for m unknown).
        category_variance: variance of the category-specific part (``v - c``).
    """

    type_name = "compound_symmetry"
    input_type = "categorical"
    scale_parameters = ("shared_variance", "category_variance")

    def __init__(self, levels: int | None = None, shared_variance: float | Parameter = 0.5,
                 category_variance: float | Parameter = 1.0, active_dims: Sequence[int] | None = None, **hp: Any):
        super().__init__(active_dims=active_dims, **hp)
        if levels is not None and int(levels) < 1:
            raise ValueError(f"levels must be >= 1, got {levels}")
        self.levels = None if levels is None else int(levels)
        self._add_parameter("shared_variance", shared_variance)
        self._add_parameter("category_variance", category_variance)

    @classmethod
    def from_variance_covariance(cls, v: float, c: float, levels: int | None = None, **kw: Any) -> "CompoundSymmetry":
        """The kernel with ``k(a, a) = v`` and ``k(a, b) = c`` (thesis' parameters; needs PSD values)."""
        m = levels
        if not v > c or (m is None and c <= 0) or (m is not None and v + (m - 1) * c <= 0):
            raise ValueError(f"v={v}, c={c} is not a positive definite compound symmetry for levels={levels}")
        inv_m = 0.0 if m is None else 1.0 / m
        return cls(levels=m, shared_variance=c + (v - c) * inv_m, category_variance=v - c, **kw)

    def variance_covariance(self) -> tuple[float, float]:
        """The thesis' ``(v, c)`` at the current values."""
        s, w = float(self.shared_variance.numpy()), float(self.category_variance.numpy())
        inv_m = 0.0 if self.levels is None else 1.0 / self.levels
        return s + w * (1 - inv_m), s - w * inv_m

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        a = _codes(X1, self.levels, self.type_name)
        b = a if X2 is X1 else _codes(X2, self.levels, self.type_name)
        same = (a[:, None] == b[None, :]).to(X1.dtype)
        inv_m = 0.0 if self.levels is None else 1.0 / self.levels
        return self.shared_variance.value + self.category_variance.value * (same - inv_m)

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        _codes(X, self.levels, self.type_name)
        inv_m = 0.0 if self.levels is None else 1.0 / self.levels
        v = self.shared_variance.value + self.category_variance.value * (1.0 - inv_m)
        return v.expand(X.shape[0])

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.integers(0, self.levels or 4, size=(n, self.input_dim_hint())).astype(np.float64)

    def input_dim_hint(self) -> int:
        return max(self.active_dims) + 1 if self.active_dims else 1

    def spec_extra(self) -> dict[str, Any]:
        return {"levels": self.levels}


def correlation_from_angles(angles: torch.Tensor, G: int) -> torch.Tensor:
    """G x G correlation matrix ``L L^T`` of the hypersphere parametrisation (angles in (0, pi),
    ``G (G - 1) / 2`` of them, row by row)."""
    rows = [torch.cat([torch.ones(1, dtype=angles.dtype), torch.zeros(G - 1, dtype=angles.dtype)])]
    k = 0
    for i in range(1, G):
        t = angles[k:k + i]
        k += i
        sin_cum = torch.cumprod(torch.cat([torch.ones(1, dtype=t.dtype), torch.sin(t)]), 0)  # (i+1,)
        entries = torch.cat([torch.cos(t) * sin_cum[:-1], sin_cum[-1:]])  # (i+1,)
        rows.append(torch.cat([entries, torch.zeros(G - 1 - i, dtype=t.dtype)]))
    L = torch.stack(rows)
    return L @ L.T


def angles_from_correlation(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`correlation_from_angles` for a positive definite correlation matrix."""
    L = np.linalg.cholesky(np.asarray(R, dtype=np.float64))
    out = []
    for i in range(1, L.shape[0]):
        rem = 1.0
        for j in range(i):
            c = np.clip(L[i, j] / rem if rem > 0 else 1.0, -1.0, 1.0)
            t = math.acos(c)
            out.append(t)
            rem *= math.sin(t)
    return np.clip(np.array(out), 1e-6, math.pi - 1e-6)


class GroupCompoundSymmetry(Kernel):
    """Group compound-symmetry kernel (6.70)-(6.71) for one categorical column.

    Args:
        groups: group index (0..G-1) of each level code 0..m-1, e.g. ``[0, 0, 1, 1, 1]``.
        group_variance: (G,) variances ``C_gg`` of the group means.
        within_variance: (G,) variances ``w_g`` of the levels around their group mean.
        angles: ``G (G - 1) / 2`` spherical angles in (0, pi) of the group correlation matrix.
    """

    type_name = "group_compound_symmetry"
    input_type = "categorical"
    scale_parameters = ("group_variance", "within_variance")

    def __init__(self, groups: Sequence[int], group_variance: float | Sequence[float] | Parameter = 1.0,
                 within_variance: float | Sequence[float] | Parameter = 1.0,
                 angles: float | Sequence[float] | Parameter | None = None,
                 active_dims: Sequence[int] | None = None, **hp: Any):
        g = [int(x) for x in groups]
        G = max(g) + 1 if g else 0
        if not g or min(g) < 0 or set(g) != set(range(G)):
            raise ValueError(f"groups must give each level a group 0..G-1 with every group used, got {list(groups)}")
        bounds = dict(hp.pop("bounds", None) or {})
        bounds.setdefault("angles", (1e-6, math.pi - 1e-6))
        super().__init__(active_dims=active_dims, bounds=bounds, **hp)
        self.groups, self.n_groups, self.levels = g, G, len(g)
        self._add_parameter("group_variance", np.broadcast_to(np.asarray(group_variance, float), (G,)).copy()
                            if not isinstance(group_variance, Parameter) else group_variance)
        self._add_parameter("within_variance", np.broadcast_to(np.asarray(within_variance, float), (G,)).copy()
                            if not isinstance(within_variance, Parameter) else within_variance)
        n_angles = G * (G - 1) // 2
        if n_angles:
            a = math.pi / 2 if angles is None else angles
            self._add_parameter("angles", np.broadcast_to(np.asarray(a, float), (n_angles,)).copy()
                                if not isinstance(a, Parameter) else a)
        for name, size in (("group_variance", G), ("within_variance", G), ("angles", n_angles)):
            if name in self._params and self._params[name].size != size:
                raise ValueError(f"{name} needs {size} values for {G} groups")
        idx = torch.as_tensor(g)
        self._Z = torch.nn.functional.one_hot(idx, G).to(torch.float64)  # (m, G)
        counts = self._Z.sum(0)
        same_group = self._Z @ self._Z.T
        # sum_g w_g P_g as W[a, b] = w_{g(a)} [g(a) = g(b)] (delta_ab - 1/n_g(a))
        self._P = same_group * (torch.eye(len(g), dtype=torch.float64) - 1.0 / counts[idx][:, None])

    def group_covariance(self) -> torch.Tensor:
        """(G, G) covariance C of the group means."""
        G = self.n_groups
        R = correlation_from_angles(self.angles.value, G) if G > 1 else torch.ones((1, 1), dtype=torch.float64)
        d = torch.sqrt(self.group_variance.value)
        return d[:, None] * R * d[None, :]

    def level_matrix(self) -> torch.Tensor:
        """(m, m) covariance between all levels (the Gram matrix of the codes 0..m-1)."""
        w = self.within_variance.value[torch.as_tensor(self.groups)]
        return self._Z @ self.group_covariance() @ self._Z.T + w[:, None] * self._P

    def forward(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        a = _codes(X1, self.levels, self.type_name)
        b = a if X2 is X1 else _codes(X2, self.levels, self.type_name)
        return self.level_matrix()[a][:, b]

    def forward_diag(self, X: torch.Tensor) -> torch.Tensor:
        a = _codes(X, self.levels, self.type_name)
        return torch.diagonal(self.level_matrix())[a]

    def example_inputs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return rng.integers(0, self.levels, size=(n, self.input_dim_hint())).astype(np.float64)

    def input_dim_hint(self) -> int:
        return max(self.active_dims) + 1 if self.active_dims else 1

    def spec_extra(self) -> dict[str, Any]:
        return {"groups": list(self.groups)}


__all__ = ["CompoundSymmetry", "GroupCompoundSymmetry", "angles_from_correlation", "correlation_from_angles"]
