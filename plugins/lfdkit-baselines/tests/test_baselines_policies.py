"""The baseline policies: the lfdkit policy contract, GMR against gmr, ProMP conditioning, DMP."""

from __future__ import annotations

import numpy as np
import pytest

import lfdkit
from lfdkit.plugin import DataError
from lfdkit.testing import check_policy
from lfdkit_baselines.gmr_model import GMRModel


def _demos(n_demos=5, n=60, seed=0):
    rng = np.random.default_rng(seed)
    X, Y, g = [], [], []
    for i in range(n_demos):
        s = np.linspace(0, 1, n)
        a, b = 1 + 0.1 * rng.standard_normal(2)
        X.append(s)
        Y.append(np.column_stack([a * np.sin(2 * np.pi * s), b * np.cos(np.pi * s)]) + 0.01 * rng.standard_normal((n, 2)))
        g.append(np.full(n, i))
    return np.concatenate(X)[:, None], np.vstack(Y), np.concatenate(g)


@pytest.mark.parametrize("spec", [{"type": "promp", "n_weights": 10}, {"type": "dmp", "n_weights": 10},
                                  {"type": "gmr", "n_components": 3}, {"type": "kmp", "n_reference": 30}])
def test_policy_contract(spec):
    X, Y, _ = _demos()
    check_policy(spec, X=X, Y=Y)


def test_gmr_closed_form_matches_gmr_condition():
    from gmr import GMM

    X, Y, _ = _demos()
    model = GMRModel.fit(X, Y, n_components=4)
    gmm = GMM(4, priors=model.priors, means=model.means, covariances=model.covariances)
    xs = np.linspace(0, 1, 9)[:, None]
    mu, S = model.predict(xs)
    for i in range(len(xs)):
        ref = gmm.condition([0], xs[i]).to_mvn()
        np.testing.assert_allclose(mu[i], ref.mean, atol=1e-12)
        np.testing.assert_allclose(S[i], ref.covariance, atol=1e-12)


@pytest.mark.parametrize("kind", ["promp", "kmp"])
def test_native_via_points_pass_the_point(kind):
    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": kind}).fit(X, Y, groups=g)
    sv, yv = np.array([[0.3]]), np.array([[1.5, 0.2]])
    adapted = policy.with_via_points(sv, yv, np.full((1, 2), 1e-6))
    p = adapted.predict(sv)
    np.testing.assert_allclose(p.mean, yv, atol=5e-3)
    assert np.all(p.var < policy.predict(sv).var)
    with pytest.raises(DataError, match="every output"):
        policy.with_via_points(sv, np.array([[np.nan, 0.2]]), np.full((1, 2), 1e-6))


def test_promp_conditioning_equals_gaussian_conditioning_of_its_weights():
    """Paraschos et al. (2013) eq. 5-6, computed independently from the weight distribution."""
    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": "promp", "n_weights": 8, "observation_noise": False}).fit(X, Y, groups=g)
    sv, yv, var = 0.4, np.array([0.9, 0.1]), np.array([1e-3, 2e-3])
    adapted = policy.with_via_points(np.array([[sv]]), yv[None], var[None])
    promp = policy._promp
    # the activations at sv (normalised RBFs as movement_primitives defines them), per output
    n = promp.n_weights_per_dim
    h = -1.0 / (8.0 * n ** 2 * np.log(0.7))
    phi = np.exp(-(sv - np.linspace(0, 1, n)) ** 2 / (2 * h))
    phi /= phi.sum()
    Psi = np.kron(np.eye(2), phi[:, None])  # (2n, 2)
    S = promp.weight_cov
    G = np.linalg.solve(np.diag(var) + Psi.T @ S @ Psi, Psi.T @ S).T
    mean_w = promp.weight_mean + G @ (yv - Psi.T @ promp.weight_mean)
    cov_w = S - G @ Psi.T @ S
    np.testing.assert_allclose(adapted._promp.weight_mean, mean_w, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(adapted._promp.weight_cov, cov_w, rtol=1e-7, atol=1e-10)


def test_dmp_is_movement_primitives_dmp_on_the_mean_demonstration():
    from movement_primitives.dmp import DMP

    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": "dmp", "n_weights": 30}).fit(X, Y, groups=g)
    assert policy.predicts_variance is False
    s = np.linspace(0, 1, 60)
    mean_demo = Y.reshape(5, 60, 2).mean(axis=0)
    dmp = DMP(n_dims=2, execution_time=1.0, dt=1 / 59, n_weights_per_dim=30)
    dmp.imitate(s, mean_demo)
    dmp.configure(start_y=mean_demo[0], goal_y=mean_demo[-1])
    _, expected = dmp.open_loop()
    np.testing.assert_allclose(policy.predict(s[:, None]).mean, expected[:60], rtol=1e-12, atol=1e-12)
    assert np.sqrt(np.mean((expected[:60] - mean_demo) ** 2)) < 0.1  # the DMP follows the demonstration
    assert policy.predict(s[:, None], full_cov=True).cov is None


@pytest.mark.parametrize("kind", ["promp", "dmp", "gmr", "kmp"])
def test_phase_only_and_in_range(kind):
    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": kind})
    with pytest.raises(DataError, match="one input"):
        policy.fit(np.column_stack([X, X]), Y, groups=g)
    with pytest.raises(DataError, match=r"\[0, 1\]"):
        policy.fit(X * 2, Y, groups=g)


def _kmp_fit(Y_scale, Y_offset, standardize=True, n_reference=30):
    X, Y, g = _demos()
    p = lfdkit.build("policy", {"type": "kmp", "n_reference": n_reference, "standardize": standardize})
    return p.fit(X, Y * Y_scale + Y_offset, groups=g), X, Y


def test_kmp_does_not_depend_on_the_output_units():
    """lambda_mean multiplies Sigma in output units^2 against a unit-variance, zero-mean kernel: without
    standardising, the same demonstrations in mm and in m gave different (shrunk) means."""
    xs = np.linspace(0, 1, 25)[:, None]
    metres, _, _ = _kmp_fit(1.0, 0.0)
    mm, _, _ = _kmp_fit(1000.0, 0.0)
    a, b = metres.predict(xs), mm.predict(xs)
    np.testing.assert_allclose(b.mean, 1000.0 * a.mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b.var, 1e6 * a.var, rtol=1e-4)


def test_kmp_mean_follows_the_demonstrations_far_from_the_origin():
    """The zero prior mean pulled the KMP mean (4.69) towards 0 where Sigma is large against k = 1."""
    xs = np.linspace(0, 1, 25)[:, None]
    fitted, X, Y = _kmp_fit(30.0, 200.0)
    truth = 200.0 + 30.0 * np.column_stack([np.sin(2 * np.pi * xs[:, 0]), np.cos(np.pi * xs[:, 0])])
    assert np.max(np.abs(fitted.predict(xs).mean - truth)) < 0.15 * 30.0
    raw, _, _ = _kmp_fit(30.0, 200.0, standardize=False)
    assert np.max(np.abs(raw.predict(xs).mean - truth)) > 0.15 * 30.0  # the unstandardised KMP is shrunk


def test_kmp_standardised_save_and_reload(tmp_path):
    fitted, _, _ = _kmp_fit(30.0, 200.0)
    fitted.save(tmp_path / "kmp")
    back = lfdkit.load_policy(tmp_path / "kmp")
    xs = np.linspace(0, 1, 7)[:, None]
    np.testing.assert_allclose(back.predict(xs).mean, fitted.predict(xs).mean, rtol=1e-10)
    np.testing.assert_allclose(back.predict(xs).var, fitted.predict(xs).var, rtol=1e-8)


@pytest.mark.parametrize("kind", ["promp", "kmp"])
def test_via_points_adaptation_uses_the_methods_own_rule_and_reloads(kind, tmp_path):
    """The task file's ``adapt: [{type: via_points, ...}]`` on a ProMP/KMP gives the method's own
    conditioning (a policy of the same type), which saves and reloads bit for bit."""
    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": kind}).fit(X, Y, groups=g)
    op = lfdkit.build("adaptation", {"type": "via_points", "variance": 1e-6,
                                     "points": [{"input": 0.3, "output": [1.5, 0.2]}]})
    adapted = op.apply(policy)
    assert type(adapted) is type(policy) and adapted is not policy
    direct = policy.with_via_points(np.array([[0.3]]), np.array([[1.5, 0.2]]), np.full((1, 2), 1e-6))
    s = np.linspace(0, 1, 11)[:, None]
    np.testing.assert_array_equal(adapted.predict(s).mean, direct.predict(s).mean)
    np.testing.assert_allclose(adapted.predict(np.array([[0.3]])).mean, [[1.5, 0.2]], atol=5e-3)
    adapted.save(tmp_path / "p")
    again = lfdkit.load_policy(tmp_path / "p")
    np.testing.assert_array_equal(again.predict(s).mean, adapted.predict(s).mean)
    np.testing.assert_array_equal(again.predict(s).var, adapted.predict(s).var)
    with pytest.raises(DataError, match="independent via-points"):
        lfdkit.build("adaptation", {"type": "via_points", "correlation": {"type": "se", "lengthscale": 0.1},
                                    "points": [{"input": 0.3, "output": [1.5, 0.2]}]}).apply(policy)


def test_gmr_has_no_via_points(tmp_path):
    X, Y, g = _demos()
    policy = lfdkit.build("policy", {"type": "gmr"}).fit(X, Y, groups=g)
    op = lfdkit.build("adaptation", {"type": "via_points", "points": [{"input": 0.3, "output": [1.5, 0.2]}]})
    with pytest.raises(DataError, match="no covariance between two inputs"):
        op.apply(policy)
