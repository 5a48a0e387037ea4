"""Replicated inputs (thesis 6.5): find them and reduce the data to the unique inputs.

With x̂_i the n unique inputs, a_i the number of replicates at x̂_i and r_ij > 0 the noise
variance of replicate j there, the exact likelihood of the N observations under
K_N + R_N = U K_n U^T + R_N (thesis 6.106, R_N diagonal) only needs

- W_i = sum_j 1 / r_ij                              (precision of the averaged observation)
- ŷ_i = W_i^-1 sum_j y_ij / r_ij                   (precision-weighted average, thesis 6.104)
- s   = sum_ij (y_ij - ŷ_i)^2 / r_ij               (within-replicate scatter)
- c   = sum_i log W_i + sum_ij log r_ij

and then, by the Woodbury identities (6.108)-(6.109) (thesis 6.110-6.112),

    L = -1/2 [ s + ŷ^T (K_n + W^-1)^-1 ŷ + log|K_n + W^-1| + c + N log 2 pi ].

The posterior is that of a GP on (x̂, ŷ) with noise variances W^-1. With r_ij = r(x̂_i)
constant over the replicates (input-dependent noise), W^-1 = A_n^-1 R_n as in (6.110)-(6.111);
the weighted form above also covers replicates with different noise variances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class Replicates:
    """Grouping of N inputs into n unique ones.

    Attributes:
        unique: (n, d) the unique input rows.
        inverse: (N,) int64, ``unique[inverse] == X``.
        counts: (n,) int64, the number of replicates a_i of each unique input.
    """

    unique: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray

    @property
    def n(self) -> int:
        return int(self.unique.shape[0])

    @property
    def N(self) -> int:
        return int(self.inverse.shape[0])


def find_replicates(X: np.ndarray) -> Replicates:
    """Group the rows of X (N, d) that are exactly equal.

    Exact equality is used on purpose: the replicated computation is then identical to the
    full one. Inputs that should count as replicates must be made equal upstream (e.g. by
    resampling demonstrations on a common phase grid).
    """
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None]
    unique, inverse, counts = np.unique(X, axis=0, return_inverse=True, return_counts=True)
    return Replicates(unique=unique, inverse=inverse.reshape(-1).astype(np.int64), counts=counts.astype(np.int64))


@dataclass
class Reduced:
    """Sufficient statistics of one output on the unique inputs (all float64 tensors).

    Attributes:
        y: (n,) precision-weighted averages ŷ.
        noise: (n,) noise variances W^-1 of the averages.
        scatter: () within-replicate scatter s.
        const: () c = sum log W + sum log r (0 for the full path).
    """

    y: torch.Tensor
    noise: torch.Tensor
    scatter: torch.Tensor
    const: torch.Tensor


def reduce(y: torch.Tensor, noise: torch.Tensor, rep: Replicates) -> Reduced:
    """Reduce observations y (N,) with noise variances ``noise`` (N,) to the unique inputs.

    Differentiable in ``noise`` (and ``y``); O(N).
    """
    inv = torch.as_tensor(rep.inverse)
    prec = 1.0 / noise
    W = torch.zeros(rep.n, dtype=y.dtype).index_add(0, inv, prec)
    ybar = torch.zeros(rep.n, dtype=y.dtype).index_add(0, inv, y * prec) / W
    resid = y - ybar[inv]
    scatter = (resid * resid * prec).sum()
    const = torch.log(W).sum() + torch.log(noise).sum()
    return Reduced(y=ybar, noise=1.0 / W, scatter=scatter, const=const)


def identity_reduced(y: torch.Tensor, noise: torch.Tensor) -> Reduced:
    """The 'reduction' of the full path: every input its own group."""
    zero = torch.zeros((), dtype=y.dtype)
    return Reduced(y=y, noise=noise, scatter=zero, const=zero)
