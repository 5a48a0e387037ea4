"""Replicates within a relative tolerance (lfdkit.gp.replication.find_replicates, thesis 6.5)."""

import numpy as np
import pytest
import torch

from lfdkit.gp.exact import ExactGP
from lfdkit.gp.kernels import SE, Matern
from lfdkit.gp.replication import REPLICATE_RTOL, find_replicates


def _per_demo_phases(n_demos: int = 6, n: int = 100, seed: int = 0) -> np.ndarray:
    """Phases t / t_end computed per demonstration, durations differing: (n_demos * n, 1)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_demos):
        dt = rng.uniform(0.001, 0.02)
        t = np.arange(n) * dt  # equally spaced samples of a demonstration of its own duration
        out.append(t / t[-1])
    return np.concatenate(out)[:, None]


def test_phases_per_demonstration_are_replicates():
    X = _per_demo_phases()
    assert np.unique(X).size > 100  # they differ in the last bits: exact equality misses them
    rep = find_replicates(X)
    assert rep.n == 100 and rep.N == 600 and rep.merged == 500
    assert np.all(rep.counts == 6)
    assert rep.snapped > 0 and rep.tol == REPLICATE_RTOL
    snapped = rep.unique[rep.inverse]
    assert np.max(np.abs(snapped - X)) <= REPLICATE_RTOL * (X.max() - X.min())
    # the representative is the first row of its group in data order: demo 0 is kept as it is
    np.testing.assert_array_equal(snapped[:100], X[:100])
    assert find_replicates(X, tol=0.0).n == np.unique(X).size


def test_tolerance_is_relative_to_each_column_range():
    # column 0 spans 1e6, column 1 spans 1: a difference of 1e-7 is 1e-13 of the first range
    # (replicates) but 1e-7 of the second (not)
    X = np.array([[0.0, 0.0], [1e6, 1.0], [5.0, 0.5], [5.0 + 1e-7, 0.5], [7.0, 0.25], [7.0, 0.25 + 1e-7]])
    rep = find_replicates(X)
    assert rep.n == 5 and rep.snapped == 1
    assert rep.inverse[2] == rep.inverse[3] and rep.inverse[4] != rep.inverse[5]
    # scaling a column does not change the grouping
    rep2 = find_replicates(X * np.array([1e-3, 1e4]))
    np.testing.assert_array_equal(rep.inverse, rep2.inverse)


def test_values_farther_than_the_tolerance_stay_apart_and_groups_do_not_chain():
    x = np.array([0.0, 1.0, 0.5, 0.5 + 0.4e-12, 0.5 + 2e-12])
    rep = find_replicates(x)
    assert rep.n == 4 and rep.counts.tolist() == [1, 2, 1, 1]
    # a chain of steps, each below the tolerance, spans more than it: split, no group wider than tol
    chain = np.concatenate([[0.0, 1.0], 0.3 + 0.4e-12 * np.arange(20)])
    rep = find_replicates(chain)
    for g in range(rep.n):
        members = chain[rep.inverse == g]
        assert members.max() - members.min() <= REPLICATE_RTOL
    assert rep.n > 3


def test_exact_tolerance_and_bad_tolerance():
    rng = np.random.default_rng(3)
    X = np.repeat(rng.uniform(0, 1, (20, 2)), 3, axis=0)
    X = X[rng.permutation(60)]
    for tol in (0.0, REPLICATE_RTOL):
        rep = find_replicates(X, tol=tol)
        u, inv = np.unique(X, axis=0, return_inverse=True)
        np.testing.assert_array_equal(rep.unique, u)
        np.testing.assert_array_equal(rep.inverse, inv.reshape(-1))
        assert rep.snapped == 0
    with pytest.raises(ValueError, match="tol"):
        find_replicates(X, tol=-1.0)
    assert find_replicates(np.full((5, 1), 2.0)).n == 1  # a constant column: one input


@pytest.mark.parametrize("per_sample_noise", [False, True])
def test_replicated_within_tolerance_equals_full_gp_on_snapped_inputs(per_sample_noise):
    X = _per_demo_phases(seed=4)
    rng = np.random.default_rng(5)
    y = np.sin(6.0 * X[:, 0]) + 0.1 * rng.normal(size=X.shape[0])
    nv = rng.uniform(0.01, 0.1, X.shape[0]) if per_sample_noise else None
    rep = find_replicates(X)
    snapped = rep.unique[rep.inverse]
    out = {}
    for mode, inputs in (("auto", X), ("off", snapped)):
        gp = ExactGP(Matern(2.5, 0.2, 1.3), noise=0.05, replication=mode)
        gp.set_data(inputs, y, noise_var=nv)
        assert (gp.replicates is not None) == (mode == "auto")
        val = gp.log_marginal_likelihood()
        grad = torch.autograd.grad(val, [p.raw for p in gp.parameters()])
        pred = gp.predict(np.linspace(0, 1, 57)[:, None], full_cov=True)
        out[mode] = (float(val.detach()), torch.cat([g.reshape(-1) for g in grad]).numpy(), pred)
    (la, ga, pa), (lo, go, po) = out["auto"], out["off"]
    assert abs(la - lo) <= 1e-10 * abs(lo)
    np.testing.assert_allclose(ga, go, rtol=1e-9)
    np.testing.assert_allclose(pa.mean, po.mean, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(pa.cov, po.cov, rtol=1e-8, atol=1e-12)


def test_replication_off_is_the_plain_gp_on_the_inputs_as_given():
    X = _per_demo_phases(seed=6)
    y = np.cos(4.0 * X[:, 0])
    gp = ExactGP(SE(0.3), noise=0.02, replication="off")
    gp.set_data(X, y)
    assert gp.replicates is None
    from lfdkit.gp.exact import log_marginal_likelihood

    ref = log_marginal_likelihood(SE(0.3), X, y, torch.full((600,), 0.02, dtype=torch.float64))
    with torch.no_grad():
        assert float(gp.log_marginal_likelihood()) == float(ref)
