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

Which inputs are replicates (:func:`find_replicates`): two rows are replicates when, in every
column c, their values lie within ``tol * range_c`` of each other (``range_c`` = max - min of
column c over the N rows; default ``tol`` = :data:`REPLICATE_RTOL` = 1e-12). Phases computed per
demonstration as ``t / t_end`` differ in their last bits between demonstrations; this tolerance
makes them replicates, as a user expects. The merged rows are *snapped* to one representative
(the first of them in data order), so the replicated computation is exactly the full GP on the
snapped inputs ``unique[inverse]`` (``replication: off`` uses the inputs as given).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


#: Default relative tolerance of :func:`find_replicates`: values of one input column closer than
#: ``REPLICATE_RTOL`` times the column's range are the same input (about 4500 ulp at a phase of 1).
REPLICATE_RTOL = 1e-12


@dataclass(frozen=True)
class Replicates:
    """Grouping of N inputs into n unique ones.

    Attributes:
        unique: (n, d) the unique input rows (each the representative of its group: the first
            row of the group in data order).
        inverse: (N,) int64, ``unique[inverse]`` is X with every merged row snapped to its
            representative (``== X`` when all replicates are exactly equal).
        counts: (n,) int64, the number of replicates a_i of each unique input.
        snapped: how many of the N rows differ from their representative (merged within the
            tolerance, not bit-equal); 0 with exact replicates.
        tol: the relative tolerance used (0: exact equality).
    """

    unique: np.ndarray
    inverse: np.ndarray
    counts: np.ndarray
    snapped: int = 0
    tol: float = 0.0

    @property
    def n(self) -> int:
        return int(self.unique.shape[0])

    @property
    def N(self) -> int:
        return int(self.inverse.shape[0])

    @property
    def merged(self) -> int:
        """N - n: rows merged into another row's unique input."""
        return self.N - self.n


def _column_groups(col: np.ndarray, atol: float) -> np.ndarray:
    """(N,) int64 group ids of the values of one column, increasing with the value.

    Sorted values stay in one group while each is within ``atol`` of the group's smallest
    value (so a group spans at most ``atol``; no chaining of many small steps). Non-finite
    values (NaN) are each their own group. Vectorised: gaps > atol split first; only a group
    that still spans more than ``atol`` is split greedily.
    """
    N = col.shape[0]
    order = np.argsort(col, kind="stable")
    s = col[order]
    new = np.ones(N, dtype=bool)
    if N > 1:
        with np.errstate(invalid="ignore"):
            new[1:] = ~(np.diff(s) <= atol)  # NaN: a new group
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], N)
    wide = np.flatnonzero(s[ends - 1] - s[starts] > atol)
    for g in wide:  # rare: a chain of values each within atol of the next
        lo = s[starts[g]]
        for i in range(starts[g] + 1, ends[g]):
            if s[i] - lo > atol:
                new[i] = True
                lo = s[i]
    gid = np.empty(N, dtype=np.int64)
    gid[order] = np.cumsum(new) - 1
    return gid


def find_replicates(X: np.ndarray, tol: float = REPLICATE_RTOL) -> Replicates:
    """Group the rows of X (N, d) that are equal within ``tol`` relative to each column's range.

    In every column c the sorted values are grouped while within ``tol * (max_c - min_c)`` of
    their group's smallest value; two rows are replicates when they fall in the same group in
    every column. Each group's rows are snapped to its first row in data order, so the
    replicated computation (thesis 6.104-6.112) is exactly the full GP on ``unique[inverse]``.
    ``tol = 0`` groups bit-equal rows only (a constant column is always one group).

    Args:
        X: (N, d) or (N,) inputs, finite.
        tol: relative tolerance >= 0 (default :data:`REPLICATE_RTOL`).

    Returns:
        :class:`Replicates`, ``unique`` in lexicographic order of the groups.
    """
    if not tol >= 0.0:
        raise ValueError(f"find_replicates: tol must be >= 0, got {tol!r}")
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None]
    if X.shape[0] == 0:
        return Replicates(unique=X.copy(), inverse=np.zeros(0, np.int64), counts=np.zeros(0, np.int64), tol=float(tol))
    if tol == 0.0:
        codes = X
    else:
        codes = np.empty(X.shape, dtype=np.int64)
        for c in range(X.shape[1]):
            col = X[:, c]
            finite = col[np.isfinite(col)]
            span = float(finite.max() - finite.min()) if finite.size else 0.0
            atol = tol * span if np.isfinite(span) else 0.0
            codes[:, c] = _column_groups(col, atol)
    _, first, inverse, counts = np.unique(codes, axis=0, return_index=True, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1).astype(np.int64)
    unique = X[first]
    with np.errstate(invalid="ignore"):
        snapped = int(np.any(unique[inverse] != X, axis=1).sum()) if tol > 0.0 else 0
    return Replicates(unique=unique, inverse=inverse, counts=counts.astype(np.int64), snapped=snapped, tol=float(tol))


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
    return Replicates(unique=unique, inverse=inverse, counts=counts, snapped=rep.snapped, tol=rep.tol)


def replicate_statistics(y: np.ndarray, rep: Replicates) -> tuple[np.ndarray, np.ndarray]:
    """Per unique input, the replicate mean and the within-replicate sum of squares (numpy).

    Args:
        y: (N,) observations of one output.
        rep: the grouping of the N samples.

    Returns:
        ``(ybar (n,), ss (n,))``: ``ybar_i = mean_j y_ij`` and ``ss_i = sum_j (y_ij - ybar_i)^2``
        (0 at a single sample), the statistics of the replicated likelihood with a noise variance
        that is constant over the replicates of each input (hetGP, Binois et al. 2018).
    """
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    a = rep.counts.astype(np.float64)
    ybar = np.bincount(rep.inverse, y, minlength=rep.n) / a
    ss = np.bincount(rep.inverse, (y - ybar[rep.inverse]) ** 2, minlength=rep.n)
    return ybar, ss


def replicated_lml_offset(ss: np.ndarray, counts: np.ndarray, lam: np.ndarray) -> float:
    """The part of the log likelihood of N replicated observations that the GP on the n unique
    inputs does not hold, for noise variances ``lam_i > 0`` constant over the replicates of input i.

    With ``r_ij = lam_i`` the statistics of :func:`reduce` are ``W_i = a_i / lam_i``,
    ``s = sum_i ss_i / lam_i`` and ``c = sum_i (log a_i + (a_i - 1) log lam_i)``, so (thesis 6.112)
    the log likelihood is that of a GP on ``(x̂_i, ybar_i)`` with noise variances ``lam_i / a_i``,
    plus ``-1/2 [s + c + (N - n) log 2 pi]``, which this returns. It does not depend on the
    kernel: the kernel hyperparameters can be fitted on the n unique inputs alone.

    Args:
        ss: (n,) within-replicate sums of squares (:func:`replicate_statistics`).
        counts: (n,) replicate counts a_i >= 1.
        lam: (n,) noise variances lam_i > 0 of one sample at each unique input.
    """
    a = np.asarray(counts, dtype=np.float64)
    lam = np.asarray(lam, dtype=np.float64)
    c = float(np.sum(np.log(a) + (a - 1.0) * np.log(lam)))
    extra = float(a.sum() - a.size) * float(np.log(2.0 * np.pi))
    return -0.5 * (float(np.sum(np.asarray(ss) / lam)) + c + extra)


def identity_reduced(y: torch.Tensor, noise: torch.Tensor) -> Reduced:
    """The 'reduction' of the full path: every input its own group."""
    zero = torch.zeros((), dtype=y.dtype)
    return Reduced(y=y, noise=noise, scatter=zero, const=zero)
