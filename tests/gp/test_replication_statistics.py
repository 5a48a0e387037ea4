"""Replicate statistics (hetGP's likelihood on the unique inputs; thesis 6.112)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lfdkit.gp.exact import log_marginal_likelihood
from lfdkit.gp.kernels.stationary import SE
from lfdkit.gp.replication import find_replicates, replicate_statistics, replicated_lml_offset


def _data(seed=0):
    rng = np.random.default_rng(seed)
    xu = np.linspace(0.0, 1.0, 9)
    counts = rng.integers(1, 5, size=xu.size)  # some inputs with a single sample
    X = np.repeat(xu, counts)[:, None]
    y = np.sin(5 * X[:, 0]) + 0.3 * rng.standard_normal(X.shape[0])
    lam_u = 0.05 + 0.2 * xu  # one noise variance per unique input
    return X, y, lam_u


def test_replicate_statistics():
    X, y, _ = _data()
    rep = find_replicates(X)
    ybar, ss = replicate_statistics(y, rep)
    for i in range(rep.n):
        yi = y[rep.inverse == i]
        assert ybar[i] == pytest.approx(yi.mean(), abs=1e-14)
        assert ss[i] == pytest.approx(((yi - yi.mean()) ** 2).sum(), abs=1e-13)


def test_unique_input_gp_plus_offset_is_the_full_likelihood():
    """GP on (x̂, ybar) with noise lam / a, plus the kernel-free offset = GP on all N samples."""
    X, y, lam_u = _data()
    rep = find_replicates(X)
    ybar, ss = replicate_statistics(y, rep)
    a = rep.counts.astype(float)
    k = SE(lengthscale=0.3, variance=1.3)
    with torch.no_grad():
        full = float(log_marginal_likelihood(k, X, y, torch.as_tensor(lam_u[rep.inverse])))
        unique = float(log_marginal_likelihood(k, rep.unique, ybar, torch.as_tensor(lam_u / a)))
    assert unique + replicated_lml_offset(ss, a, lam_u) == pytest.approx(full, abs=1e-10)
    # no replicates: nothing outside the GP
    assert replicated_lml_offset(np.zeros(4), np.ones(4), np.full(4, 0.3)) == 0.0
