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

Zero noise variances (allowed: a per-sample ``noise_var`` of 0 without a homoscedastic term marks
an exactly observed value) make the weights 1/r_ij infinite. A single sample (a_i = 1) is reduced
to itself exactly (ŷ_i = y_i, W_i^-1 = r_i, no scatter, c_i = 0), whatever its noise; a replicated
group with a zero noise is split into its single samples by :func:`split_zero_noise`, so that it
enters the computation as in the full path and the result equals the full one.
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

    The noise must be > 0 in every group of a_i >= 2 replicates (see :func:`split_zero_noise`);
    a single sample is kept as it is (any noise >= 0). Differentiable in ``noise`` (and ``y``); O(N).
    """
    inv = torch.as_tensor(rep.inverse)
    single_u = torch.as_tensor(rep.counts == 1)  # (n,)
    single = single_u[inv]  # (N,)
    # a single sample is its own average: weight 1 in place of 1/r_i, so that a zero noise gives
    # no 0/0 (nor a NaN gradient through the branch torch.where does not take)
    r = torch.where(single, torch.ones_like(noise), noise)
    prec = 1.0 / r
    W = torch.zeros(rep.n, dtype=y.dtype).index_add(0, inv, prec)
    ybar = torch.zeros(rep.n, dtype=y.dtype).index_add(0, inv, y * prec) / W
    resid = y - ybar[inv]
    scatter = (resid * resid * prec).sum()
    const = torch.log(W).sum() + torch.log(r).sum()  # 0 from the single samples
    noise_single = torch.zeros(rep.n, dtype=y.dtype).index_add(0, inv, torch.where(single, noise, torch.zeros_like(noise)))
    return Reduced(y=ybar, noise=torch.where(single_u, noise_single, 1.0 / W), scatter=scatter, const=const)


def split_zero_noise(rep: Replicates, noise: torch.Tensor | np.ndarray) -> Replicates | None:
    """``rep`` with each group of replicates that has a zero noise variance split into single samples.

    Such a group cannot be reduced (its weights 1/r_ij are infinite); as single samples it enters
    :func:`reduce` exactly as in the full computation, the other groups stay reduced (``unique``
    then repeats the input of a split group). Returns ``rep`` itself when no group needs it and
    ``None`` when every sample ends up alone (use the full path).

    Args:
        rep: the grouping of the N samples.
        noise: (N,) noise variances r_ij >= 0.
    """
    zero = np.asarray(torch.as_tensor(noise).detach().numpy() <= 0.0).reshape(-1)
    if not zero.any():
        return rep
    bad = np.zeros(rep.n, dtype=bool)
    bad[rep.inverse[zero]] = True
    bad &= rep.counts >= 2
    if not bad.any():
        return rep
    keep = np.flatnonzero(~bad)
    if keep.size == 0 or np.all(rep.counts[keep] == 1):
        return None
    new_id = np.full(rep.n, -1, dtype=np.int64)
    new_id[keep] = np.arange(keep.size)
    inverse = new_id[rep.inverse]
    alone = np.flatnonzero(bad[rep.inverse])  # samples of the split groups, in their order
    inverse[alone] = keep.size + np.arange(alone.size)
    unique = np.concatenate([rep.unique[keep], rep.unique[rep.inverse[alone]]])
    counts = np.concatenate([rep.counts[keep], np.ones(alone.size, dtype=np.int64)])
    return Replicates(unique=unique, inverse=inverse, counts=counts)


def identity_reduced(y: torch.Tensor, noise: torch.Tensor) -> Reduced:
    """The 'reduction' of the full path: every input its own group."""
    zero = torch.zeros((), dtype=y.dtype)
    return Reduced(y=y, noise=noise, scatter=zero, const=zero)
