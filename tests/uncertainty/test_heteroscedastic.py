"""Most-likely heteroscedastic GP (Algorithm 4): noise recovery (6.113), predictive (6.41-6.42)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.special as sp
import scipy.stats as st
import torch

import lfdkit
from lfdkit.data.eq6113 import eq6113_noise_sd, eq6113_sample
from lfdkit.uncertainty.correlation import SECorrelation, WhiteCorrelation
from lfdkit.uncertainty.heteroscedastic import (
    HeteroscedasticGPPolicy,
    inverse_trigamma,
    log_variance_moments,
    textbook_fixed_point,
)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)  # small matrices: threads only add overhead
    yield
    torch.set_num_threads(n)


def true_sd(x):
    """Noise standard deviation of thesis eq. (6.113), lfdkit's one reading (lfdkit.data.eq6113)."""
    return eq6113_noise_sd(x)


def data_6113(seed=0, n=40, reps=50):
    """(6.113) at n evenly spaced inputs on [0, 10], reps replicates each: X (n reps, 1), Y (n reps, 1)."""
    rng = np.random.default_rng(seed)
    X = np.repeat(np.linspace(0.0, 10.0, n), reps)
    return X[:, None], eq6113_sample(X, rng)[:, None]


def het_policy(**unc):
    spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": 1.0}, "restarts": 1,
            "uncertainty": {"type": "heteroscedastic", "kernel": {"type": "se", "lengthscale": 2.0}, **unc}}
    return lfdkit.build("policy", spec)


def test_recovers_the_noise_profile_of_6113():
    X, Y = data_6113()
    pol = het_policy().fit(X, Y)
    assert isinstance(pol, HeteroscedasticGPPolicy)
    xs = np.linspace(0.0, 10.0, 101)[:, None]
    rel = pol.noise_sd(xs)[:, 0] / true_sd(xs[:, 0]) - 1.0
    assert np.max(np.abs(rel)) < 0.20
    assert pol.fit_info["iterations"] >= 1 and pol.fit_info["n_unique"] == 40


def test_textbook_estimate_is_biased_low():
    X, Y = data_6113(reps=10)
    corrected = het_policy(max_iter=3).fit(X, Y)
    textbook = het_policy(max_iter=3, bias_correction=False).fit(X, Y)
    xs = np.linspace(0.0, 10.0, 21)[:, None]
    assert np.mean(textbook.noise_sd(xs) / corrected.noise_sd(xs)) < 0.9


def test_textbook_loop_settles_at_the_fixed_point_of_6_54():
    """Without the correction the loop converges to sigma_r sqrt(c), c = 0.655 (not exp(-1.27 / 2))."""
    X, Y = data_6113()
    textbook = het_policy(max_iter=30, bias_correction=False).fit(X, Y)
    assert textbook.fit_info["converged"]
    xs = np.linspace(0.0, 10.0, 21)[:, None]
    ratio = float(np.mean(textbook.noise_sd(xs)[:, 0] / true_sd(xs[:, 0])))
    assert ratio == pytest.approx(np.sqrt(textbook_fixed_point(1.0)), abs=0.05)


def test_bias_correction_is_the_fixed_point_of_6_54():
    """(6.54) with (y - mu)^2 ~ sigma_r^2 chi^2_1 and the fed-back sigma^2 = c sigma_r^2:
    the loop settles at c = exp E log((chi^2_1 + c) / 2); computed here independently."""
    # scipy quadrature over z ~ N(0, 1), chi^2_1 = z^2, and a root finder on u = log c
    import scipy.integrate as si
    import scipy.optimize as so

    def elog(c):
        f = lambda z: np.log(0.5 * (z * z + c)) * st.norm.pdf(z)  # noqa: E731
        return si.quad(f, -np.inf, np.inf, epsabs=1e-13, epsrel=1e-13)[0]

    c_quad = float(np.exp(so.brentq(lambda u: u - elog(np.exp(u)), -3.0, 0.0, xtol=1e-14)))
    assert textbook_fixed_point(1.0) == pytest.approx(c_quad, abs=1e-9)
    assert c_quad == pytest.approx(0.655, abs=5e-4)
    # Monte Carlo: the same fixed point by iterating the map on chi^2_1 draws
    x = np.random.default_rng(0).chisquare(1.0, size=1_000_000)
    c = 1.0
    for _ in range(60):
        c = float(np.exp(np.mean(np.log(0.5 * (x + c)))))
    assert c == pytest.approx(c_quad, abs=3e-3)
    # the constant lfdkit subtracts, b(1) = E log((chi^2_1 + 1) / 2), makes c = 1 the fixed point
    b = log_variance_moments(1.0)[0]
    assert b == pytest.approx(elog(1.0), abs=1e-8)
    assert float(np.exp(np.mean(np.log(0.5 * (x + 1.0))) - b)) == pytest.approx(1.0, abs=3e-3)
    # E[log chi^2_1] = -1.27 (the old explanation) is the bias of log (y - mu)^2 alone, not the loop's
    assert sp.digamma(0.5) + np.log(2.0) == pytest.approx(-1.2704, abs=1e-4)
    assert np.log(c_quad) == pytest.approx(-0.4229, abs=1e-4)


def _jittered_demos(seed, K=5, T=30):
    """K demonstrations of (6.113), each at its own jittered inputs: K T distinct inputs, no replicates."""
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, 10.0, T)
    step = grid[1] - grid[0]
    X = np.concatenate([grid + rng.uniform(-0.4, 0.4, T) * step for _ in range(K)])
    return X[:, None], eq6113_sample(X, rng)[:, None]


def _scores(pred, Y):
    """(NLPD per point, 95% coverage) of a prediction, Student-t or Gaussian, on Y."""
    lo, hi = pred.interval(0.95)
    return float(-np.mean(pred.logpdf(Y))), float(np.mean((Y >= lo) & (Y <= hi)))


def test_predictive_without_replicates_is_calibrated_like_the_gaussian():
    """Issue 9: without replicates the Student-t had dof = 1 (a Cauchy) and covered 100%."""
    from lfdkit.gp.replication import find_replicates

    X, Y = _jittered_demos(0)
    assert find_replicates(X).n == X.shape[0] == 150
    tests = [_jittered_demos(s) for s in (1, 2)]
    Xs, Ys = np.concatenate([t[0] for t in tests]), np.concatenate([t[1] for t in tests])
    default = het_policy(max_iter=3).fit(X, Y)
    gauss = het_policy(max_iter=3, predictive="gaussian").fit(X, Y)
    p, g = default.predict(Xs), gauss.predict(Xs)
    nlpd, cover = _scores(p, Ys)
    nlpd_g, cover_g = _scores(g, Ys)
    assert 0.90 <= cover_g <= 0.985  # the reference: the Gaussian (6.41) is calibrated here
    assert 0.90 <= cover <= 0.985
    assert nlpd <= nlpd_g + 0.02
    lo, hi = p.interval(0.95)
    assert np.median((hi - p.mean) / np.sqrt(g.var)) < 1.2 * st.norm.ppf(0.975)
    assert p.dof is None or np.all(p.dof > 30)
    assert default.fit_info["predictive"] == "gaussian"
    assert "no replicated inputs" in default.fit_info["predictive_reason"]
    assert default.fit_info["replicated_fraction"] == 0.0


def test_student_t_only_where_the_design_is_replicated():
    rng = np.random.default_rng(4)
    xr = np.linspace(0.0, 10.0, 20)
    xs1 = xr[:-1] + 0.5 * (xr[1] - xr[0])  # single samples midway between the replicated inputs
    X = np.concatenate([np.repeat(xr, 6), xs1])
    pol = het_policy(max_iter=2).fit(X[:, None], eq6113_sample(X, rng)[:, None])
    info = pol.fit_info
    assert info["predictive"] == "student_t" and info["replicated_fraction"] == pytest.approx(120 / 139)
    p = pol.predict(np.concatenate([xr, xs1])[:, None])
    rep, single = slice(0, 20), slice(20, None)
    assert np.all(np.isfinite(p.dof[rep])) and np.all(p.dof[rep] > 2)
    assert np.all(np.isinf(p.dof[single]))  # Gaussian where the nearest input has one sample
    np.testing.assert_allclose(p.scale[single], np.sqrt(p.var[single]))
    np.testing.assert_allclose(p.logpdf(p.mean)[single], st.norm.logpdf(0, scale=np.sqrt(p.var[single])))
    lo, hi = p.interval(0.95)
    np.testing.assert_allclose((hi - p.mean)[single], st.norm.ppf(0.975) * np.sqrt(p.var[single]))
    # a few accidental duplicates in an unreplicated design do not make it replicated
    grid = np.linspace(0.0, 10.0, 60)
    Xd = np.concatenate([grid, grid[[12, 30]]])
    few = het_policy(max_iter=2).fit(Xd[:, None], eq6113_sample(Xd, rng)[:, None])
    assert few.fit_info["predictive"] == "gaussian" and "too few" in few.fit_info["predictive_reason"]
    assert few.predict(grid[[12, 30], None]).dof is None


def test_predictive_choice():
    from lfdkit.uncertainty.heteroscedastic import predictive_choice

    assert predictive_choice(np.ones(10), "student_t", None)[0] == "gaussian"
    assert predictive_choice(np.full(10, 6), "student_t", None)[0] == "student_t"
    assert predictive_choice(np.array([2, 1, 1, 1, 1, 1]), "student_t", None)[0] == "gaussian"
    assert predictive_choice(np.array([2, 2, 1, 1]), "student_t", None)[0] == "student_t"
    assert predictive_choice(np.full(10, 6), "gaussian", None)[0] == "gaussian"
    mode, reason = predictive_choice(np.ones(10), "student_t", 4.0)
    assert mode == "student_t" and "fixed dof = 4" in reason


def test_predictive_is_6_41_to_6_42_with_white_noise():
    """mean/cov against a direct numpy evaluation of (6.38) and (6.42) with the fitted parts."""
    X, Y = data_6113(n=15, reps=4)
    pol = het_policy(max_iter=2, predictive="gaussian").fit(X, Y)
    xs = np.linspace(0.0, 10.0, 7)[:, None]
    p = pol.predict(xs, full_cov=True)
    gp = pol.gps[0]
    s_y, m_y = pol._y_std[0], pol._y_mean[0]
    k = lambda a, b: gp.kernel(a, b) * s_y ** 2  # noqa: E731
    r2 = pol.noise_sd(X)[:, 0] ** 2 + pol.model.nugget * s_y ** 2
    r2s = pol.noise_sd(xs)[:, 0] ** 2 + pol.model.nugget * s_y ** 2
    A = k(X, X) + np.diag(r2)
    mu = m_y + k(xs, X) @ np.linalg.solve(A, Y[:, 0] - m_y)
    latent = k(xs, xs) - k(xs, X) @ np.linalg.solve(A, k(X, xs))
    np.testing.assert_allclose(p.mean[:, 0], mu, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(p.latent_cov[0], latent, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(p.cov[0], latent + np.diag(r2s), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(p.var[:, 0], p.latent_var[:, 0] + p.task_var[:, 0] + pol.model.nugget * s_y ** 2,
                               rtol=1e-8)


def _demos(K=5, T=30, seed=1):
    """K smooth demonstrations over a common phase grid: mean curve + smooth random offsets."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, T)
    Y = []
    for _ in range(K):
        a, b = rng.normal(size=2)
        Y.append(np.sin(2 * np.pi * s) + (0.05 + 0.3 * s) * (a + b * np.cos(np.pi * s)))
    X = np.tile(s, K)[:, None]
    return X, np.concatenate(Y)[:, None], np.repeat(np.arange(K), T)


@pytest.mark.parametrize("ragged", [False, True])
def test_se_correlated_noise_matches_the_closed_form(ragged):
    """Shared grid (reduced O(n^3) path) and ragged demonstrations (full O(N^3) path)."""
    X, Y, groups = _demos()
    if ragged:
        X, Y, groups = X[:-1], Y[:-1], groups[:-1]
    pol = het_policy(max_iter=2, predictive="gaussian",
                     correlation={"type": "se", "lengthscale": 0.3}).fit(X, Y, groups=groups)
    xs = np.linspace(0, 1, 9)[:, None]
    p = pol.predict(xs, full_cov=True)
    gp = pol.gps[0]
    s_y, m_y = pol._y_std[0], pol._y_mean[0]
    k = lambda a, b: gp.kernel(a, b) * s_y ** 2  # noqa: E731
    c = SECorrelation(0.3)
    sd = pol.noise_sd(X)[:, 0]
    nug = float(gp.noise.numpy()) * s_y ** 2  # the learnt white noise
    Kr = sd[:, None] * sd[None, :] * c(X, X) * (groups[:, None] == groups[None, :]) + nug * np.eye(len(X))
    A = k(X, X) + Kr
    mu = m_y + k(xs, X) @ np.linalg.solve(A, Y[:, 0] - m_y)
    sds = pol.noise_sd(xs)[:, 0]
    Sr = k(xs, xs) + sds[:, None] * sds[None, :] * c(xs, xs) + nug * np.eye(9) - k(xs, X) @ np.linalg.solve(A, k(X, xs))
    np.testing.assert_allclose(p.mean[:, 0], mu, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(p.cov[0], Sr, rtol=1e-5, atol=1e-7)
    # correlated task uncertainty: neighbouring phases strongly correlated in the predictive
    corr = p.cov[0][3, 4] / np.sqrt(p.cov[0][3, 3] * p.cov[0][4, 4])
    assert corr > 0.8


def test_default_groups_split_where_the_phase_restarts():
    from lfdkit.uncertainty.heteroscedastic import _default_groups

    X, _, groups = _demos(K=3, T=5)
    np.testing.assert_array_equal(_default_groups(X), groups)


def test_student_t_predictive():
    X, Y = data_6113(n=20, reps=6)
    pol = het_policy(max_iter=3).fit(X, Y)
    xs = np.linspace(0, 10, 11)[:, None]
    p = pol.predict(xs)
    assert p.dof is not None and np.all(p.dof > 2) and np.all(p.dof < 60)
    lo, hi = p.interval(0.95)
    np.testing.assert_allclose(hi - p.mean, st.t.ppf(0.975, p.dof) * p.scale)
    np.testing.assert_allclose(p.logpdf(p.mean), st.t.logpdf(0, p.dof, scale=p.scale))
    # the mean's uncertainty is at least that of a mean of 6 replicates: scale^2 >= s^2 (1 + 1/6)
    alpha = p.dof / 2
    s2 = np.exp(p.log_task_var + sp.digamma(alpha)) / alpha
    assert np.all(p.scale ** 2 >= s2 * (1 + 1 / 6) * (1 - 1e-12))
    fixed = het_policy(max_iter=3, dof=4.0).fit(X, Y).predict(xs)
    np.testing.assert_allclose(fixed.dof, 4.0)
    g = het_policy(max_iter=3, predictive="gaussian").fit(X, Y).predict(xs)
    assert g.dof is None
    np.testing.assert_allclose(g.logpdf(g.mean), st.norm.logpdf(0, scale=np.sqrt(g.var)))


def test_log_variance_moments_against_monte_carlo():
    rng = np.random.default_rng(0)
    for nu in (1.0, 5.0, 20.0):
        x = rng.chisquare(nu, size=400_000)
        g = np.log(0.5 * (x / nu + 1))
        m, v = log_variance_moments(nu)
        assert m == pytest.approx(g.mean(), abs=3e-3)
        assert v == pytest.approx(g.var(), rel=2e-2)


def test_inverse_trigamma():
    y = np.array([1e-3, 0.1, 1.0, 5.0, 100.0])
    np.testing.assert_allclose(sp.polygamma(1, inverse_trigamma(y)), y, rtol=1e-9)


def test_correlations():
    X = np.array([[0.0], [0.1], [0.0]])
    np.testing.assert_array_equal(WhiteCorrelation()(X, X), [[1, 0, 1], [0, 1, 0], [1, 0, 1]])
    c = SECorrelation(0.1)(X)
    assert c[0, 1] == pytest.approx(np.exp(-0.5)) and c[0, 2] == 1.0


def test_specs():
    hom = lfdkit.build("uncertainty", {"type": "homoscedastic"})
    base = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}})
    assert hom.make_policy(base) is base
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"},
                                  "uncertainty": {"type": "homoscedastic"}})
    assert type(pol).__name__ == "GPPolicy"
    u = lfdkit.build("uncertainty", {"type": "heteroscedastic", "correlation": {"type": "se", "lengthscale": 0.2}})
    assert u.to_spec()["correlation"] == {"type": "se", "lengthscale": 0.2}
    for bad in ({"type": "heteroscedastic", "correlation": {"type": "se", "lengthscale": -1.0}},
                {"type": "heteroscedastic", "predictive": "cauchy"},
                {"type": "heteroscedastic", "correlation": {"type": "matern"}}):
        with pytest.raises(lfdkit.errors.SpecError):
            lfdkit.build("uncertainty", bad)


@pytest.mark.parametrize("correlation", [{"type": "white"}, {"type": "se", "lengthscale": 0.3}])
def test_save_and_load_round_trip(tmp_path, correlation):
    X, Y, groups = _demos(K=4, T=12)
    pol = het_policy(max_iter=2, correlation=correlation).fit(X, Y, groups=groups)
    xs = np.linspace(0, 1, 7)[:, None]
    before = pol.predict(xs, full_cov=True)
    pol.save(tmp_path / "policy")
    again = lfdkit.load_policy(tmp_path / "policy")
    assert isinstance(again, HeteroscedasticGPPolicy)
    after = again.predict(xs, full_cov=True)
    np.testing.assert_allclose(after.mean, before.mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(after.cov, before.cov, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(after.dof, before.dof, rtol=1e-9)


def test_user_save_keeps_the_input_schema(tmp_path):
    import lfdkit
    from lfdkit.inputs import InputSchema, Variable

    rng = np.random.default_rng(3)
    X = np.repeat(np.linspace(0, 1, 15), 4)[:, None]
    Y = np.sin(4 * X) + (0.02 + 0.1 * X) * rng.standard_normal(X.shape)
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3}, "restarts": 0,
                                     "uncertainty": {"type": "heteroscedastic"}})
    policy.fit(X, Y)
    policy.input_schema = InputSchema([Variable("phase")])
    policy.save(tmp_path / "p")
    loaded = lfdkit.load_policy(tmp_path / "p")
    np.testing.assert_array_equal(loaded.predict({"phase": [0.25, 0.5]}).mean, policy.predict(np.array([[0.25], [0.5]])).mean)


@pytest.mark.parametrize("kwargs,field", [
    ({"dof": 0.0}, "dof"), ({"dof": -3.0}, "dof"), ({"dof": float("nan")}, "dof"),
    ({"max_iter": 0}, "max_iter"), ({"max_iter": 2.5}, "max_iter"), ({"tol_mean": 0.0}, "tol_mean"),
    ({"tol_cov": -1.0}, "tol_cov"), ({"nugget": float("inf")}, "nugget"), ({"z_restarts": -1}, "z_restarts"),
    ({"predictive": "cauchy"}, "predictive"),
])
def test_bad_settings_from_the_python_api_are_spec_errors_naming_them(kwargs, field):
    from lfdkit.errors import SpecError
    from lfdkit.uncertainty.heteroscedastic import MostLikelyHeteroscedastic

    with pytest.raises(SpecError, match=rf"^uncertainty\.{field}: must be"):
        MostLikelyHeteroscedastic(**kwargs)


def test_white_fit_uses_the_replicate_statistics_on_the_unique_inputs():
    """Issue 13.3: the GP of f works on the n unique inputs (hetGP's likelihood), and its log
    likelihood is that of all N samples under the learnt noise (checked on the full O(N^3) path)."""
    from lfdkit.gp.exact import log_marginal_likelihood

    X, Y = data_6113(n=20, reps=6)
    pol = het_policy(max_iter=3).fit(X, Y)
    n = pol.fit_info["n_unique"]
    assert n == 20 and all(gp.X.shape[0] == n for gp in pol.gps)
    s_y, m_y = pol._y_std[0], pol._y_mean[0]
    lam = pol.model.nugget + pol.noise_sd(X)[:, 0] ** 2 / s_y ** 2  # standardised noise of every sample
    with torch.no_grad():
        full = float(log_marginal_likelihood(pol.gps[0].kernel, X, (Y[:, 0] - m_y) / s_y, torch.as_tensor(lam)))
    assert pol.log_marginal_likelihood(0) == pytest.approx(full, abs=1e-8)
    assert pol.fit_info["lml"] == pytest.approx(full, abs=1e-8)
    assert pol.fit_info["outputs"][0]["mean_gp"]["noise"] == pol.model.nugget


def test_replication_off_is_the_same_model():
    """With fixed hyperparameters the unique-input path and the full path (replication: off) agree."""
    X, Y = data_6113(n=15, reps=4)
    xs = np.linspace(0.0, 10.0, 9)[:, None]
    preds = []
    for replication in ("auto", "off"):
        spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": 1.0}, "optimize": False,
                "replication": replication,
                "uncertainty": {"type": "heteroscedastic", "kernel": {"type": "se", "lengthscale": 2.0}, "max_iter": 3}}
        pol = lfdkit.build("policy", spec).fit(X, Y)
        preds.append(pol.predict(xs))
    assert pol.gps[0].X.shape[0] == X.shape[0]  # off: all N samples
    np.testing.assert_allclose(preds[0].mean, preds[1].mean, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(preds[0].var, preds[1].var, rtol=1e-8)


def test_correlated_log_likelihood_is_that_of_all_samples():
    """SE correlation on a shared grid: the reduced O(n^3) likelihood equals log N(y; 0, K + K_r + w I)
    over all N samples (closed form with scipy)."""
    X, Y, groups = _demos(K=4, T=15)
    pol = het_policy(max_iter=2, correlation={"type": "se", "lengthscale": 0.3}).fit(X, Y, groups=groups)
    gp = pol.gps[0]
    s_y, m_y = pol._y_std[0], pol._y_mean[0]
    sd = np.sqrt(pol._sr2_train[:, 0]) / s_y
    c = SECorrelation(0.3)(X, X) * (groups[:, None] == groups[None, :])
    with torch.no_grad():
        Kf = gp.kernel.K(torch.as_tensor(X)).numpy()
    C = Kf + sd[:, None] * sd[None, :] * c + float(gp.noise.numpy()) * np.eye(len(X))
    ref = st.multivariate_normal(np.zeros(len(X)), C).logpdf((Y[:, 0] - m_y) / s_y)
    assert pol.log_marginal_likelihood(0) == pytest.approx(ref, abs=1e-7)


@pytest.mark.parametrize("name", ["white", "se"])
def test_policies_saved_by_the_previous_version_load(name):
    """Saved before the rebuild on the shared GP stack (the same arrays.npz layout, with ``nu_u``):
    they load and predict what they predicted then."""
    from pathlib import Path

    data = Path(__file__).parent / "data"
    pol = lfdkit.load_policy(data / f"het_saved_v1_{name}")
    ref = np.load(data / f"het_saved_v1_{name}_prediction.npz")
    p = pol.predict(ref["xs"], full_cov=True)
    np.testing.assert_allclose(p.mean, ref["mean"], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(p.cov, ref["cov"], rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(p.dof, ref["dof"], rtol=1e-8)


def test_every_iteration_is_warm_started_from_the_last(monkeypatch):
    """Issue 13.3: each GP of f (per output) and each log-variance GP starts where the previous
    iteration of the same output left it, without restarts (the first from the standard GP's fit)."""
    import lfdkit.uncertainty.heteroscedastic as het

    calls = []
    real = het.maximize

    def spy(objective, params, restarts=0, **kw):
        start = np.concatenate([p.get_raw() for p in params])
        res = real(objective, params, restarts=restarts, **kw)
        calls.append((start, np.concatenate([p.get_raw() for p in params]), restarts))
        return res

    monkeypatch.setattr(het, "maximize", spy)
    X, Y = data_6113(n=20, reps=6)
    Y2 = np.column_stack([Y[:, 0], 3.0 * np.sin(2.0 * X[:, 0]) + 0.1 * Y[:, 0]])  # two different outputs
    pol = het_policy(max_iter=4, tol_cov=1e-9, tol_mean=1e-12).fit(X, Y2)
    assert pol.fit_info["iterations"] == 4
    per_iter = 4  # z of output 0 and 1, then f of output 0 and 1
    assert len(calls) == 4 * per_iter
    for it in range(1, 4):
        for k in range(per_iter):
            start, _, restarts = calls[it * per_iter + k]
            _, previous_end, _ = calls[(it - 1) * per_iter + k]
            np.testing.assert_array_equal(start, previous_end)
            assert restarts == 0
    assert [c[2] for c in calls[2:4]] == [0, 0]  # f's first fit: from step 1's kernels, no restarts


@pytest.mark.parametrize("name", ["white", "se"])
def test_edited_log_variance_arrays_are_refused(tmp_path, name):
    """Fuzz finding: 'z_y_0' times 1e300 loaded and predicted infinite variances."""
    import shutil
    from pathlib import Path

    src = Path(__file__).parent / "data" / f"het_saved_v1_{name}"
    d = tmp_path / "p"
    shutil.copytree(src, d)
    with np.load(d / "arrays.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["z_y_0"] = arrays["z_y_0"] * 1e300
    np.savez(d / "arrays.npz", **arrays)
    with pytest.raises(lfdkit.errors.DataError, match="task variances that are not finite"):
        lfdkit.load_policy(d)
