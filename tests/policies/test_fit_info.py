"""What the GP policies report in ``fit_info`` (report.json ``details.fit``): the optimiser's
convergence per fitted GP, the log marginal likelihood (3.61) apart from the log posterior when
hyperparameters have priors, and the learnt kernels, also for the heteroscedastic policy."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import lfdkit

X = np.linspace(0, 1, 25)[:, None]
Y = np.c_[np.sin(2 * np.pi * X[:, 0]), np.cos(2 * np.pi * X[:, 0])] + 0.05 * np.random.default_rng(0).normal(size=(25, 2))
PRIOR = {"lengthscale": {"type": "lognormal", "loc": float(np.log(0.5)), "scale": 0.3}}
CONVERGENCE = {"success", "nit", "nfev", "message", "starts", "lml_starts", "n_failed", "lml"}


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _log_prior(policy) -> float:
    with torch.no_grad():
        return float(sum(float(gp.log_prior()) for gp in policy.gps))


@pytest.mark.parametrize("spec", [
    {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3, "priors": PRIOR}, "restarts": 1},
    {"type": "gp_derivative", "kernel": {"type": "se", "lengthscale": 0.3, "priors": PRIOR}, "restarts": 0},
])
def test_lml_is_the_marginal_likelihood_and_the_posterior_is_apart(spec):
    pol = lfdkit.build("policy", spec).fit(X, Y)
    info = pol.fit_info
    assert info["lml"] == pytest.approx(pol.log_marginal_likelihood(), rel=1e-12)
    assert info["log_posterior"] == pytest.approx(info["lml"] + _log_prior(pol), rel=1e-12)
    assert _log_prior(pol) != 0.0  # the prior is active, so the two differ
    for out, gp in zip(info["outputs"], pol.gps):
        assert CONVERGENCE <= set(out) and {"kernel", "noise", "log_posterior"} <= set(out)
        with torch.no_grad():
            assert out["lml"] == pytest.approx(float(gp.log_marginal_likelihood()), rel=1e-12)
        # the optimiser maximised the posterior: its best objective is the log posterior
        assert max(out["lml_starts"]) == pytest.approx(out["log_posterior"], rel=1e-9)
        assert out["kernel"]["priors"]["lengthscale"]["type"] == "lognormal"
    json.dumps(info)


def test_without_priors_no_log_posterior():
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}, "restarts": 0}).fit(X, Y)
    assert "log_posterior" not in pol.fit_info
    assert all("log_posterior" not in o for o in pol.fit_info["outputs"])
    assert pol.fit_info["lml"] == pytest.approx(pol.log_marginal_likelihood(), rel=1e-12)


def test_lmc_lml_with_a_prior():
    spec = {"type": "lmc", "kernels": [{"type": "se", "lengthscale": 0.3, "fixed": ["variance"], "priors": PRIOR}],
            "restarts": 0}
    pol = lfdkit.build("policy", spec).fit(X, Y)
    with torch.no_grad():
        lp = float(pol.gp.log_prior())
    assert pol.fit_info["lml"] == pytest.approx(pol.log_marginal_likelihood(), rel=1e-12)
    assert pol.fit_info["log_posterior"] == pytest.approx(pol.fit_info["lml"] + lp, rel=1e-12) and lp != 0.0
    assert CONVERGENCE <= set(pol.fit_info)


def _demos(K=4, T=15, seed=1):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, 1, T)
    Ys = []
    for _ in range(K):
        a, b = rng.normal(size=2)
        Ys.append(np.c_[np.sin(2 * np.pi * s) + (0.05 + 0.3 * s) * (a + b * np.cos(np.pi * s)),
                        np.cos(2 * np.pi * s) + 0.1 * a])
    return np.tile(s, K)[:, None], np.concatenate(Ys), np.repeat(np.arange(K), T)


@pytest.mark.parametrize("correlation", [{"type": "white"}, {"type": "se", "lengthscale": 0.3}])
def test_heteroscedastic_reports_the_convergence_of_its_gps(tmp_path, correlation):
    """Per output: the final GP of f and the log-variance GP, with the fields of the plain gp policy."""
    spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.2, "priors": PRIOR}, "restarts": 1,
            "uncertainty": {"type": "heteroscedastic", "max_iter": 2, "correlation": correlation}}
    Xd, Yd, groups = _demos()
    pol = lfdkit.build("policy", spec).fit(Xd, Yd, groups=groups)
    info = pol.fit_info
    assert {"N", "n_unique", "iterations", "converged", "history", "correlation"} <= set(info)
    assert len(info["outputs"]) == 2
    plain = set(lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}, "restarts": 0})
                .fit(Xd, Yd).fit_info["outputs"][0])
    for j, out in enumerate(info["outputs"]):
        mean, noise = out["mean_gp"], out["noise_gp"]
        assert plain <= set(mean) and plain <= set(noise)  # what the plain gp policy reports per output
        assert CONVERGENCE <= set(mean) and CONVERGENCE <= set(noise)
        assert isinstance(mean["success"], bool) and mean["nit"] >= 0 and mean["starts"] >= 1
        assert mean["kernel"]["type"] == "se" and noise["kernel"]["type"] == "se"
        f_gp = pol._white.gps[j] if pol._white is not None else pol._corr_gps[j]
        assert mean["kernel"] == f_gp.kernel.to_spec() and noise["kernel"] == pol._zgps[j].kernel.to_spec()
        with torch.no_grad():
            assert mean["lml"] == pytest.approx(float(f_gp.log_marginal_likelihood()), rel=1e-10)
            assert noise["lml"] == pytest.approx(float(pol._zgps[j].log_marginal_likelihood()), rel=1e-10)
            lp = float(f_gp.log_prior())
        assert mean["log_posterior"] == pytest.approx(mean["lml"] + lp, rel=1e-10)  # the prior is on f's kernel
        assert noise["prior_mean"] == pytest.approx(pol._zbar[j])
        if correlation["type"] == "se":  # f's hyperparameters are fitted in the first iteration, from 2 starts
            assert mean["optimized_in_iteration"] == 1 and mean["starts"] == 2 * 2
            assert mean["noise"] == pytest.approx(float(f_gp.noise.numpy()))
    assert info["lml"] == pytest.approx(sum(o["mean_gp"]["lml"] for o in info["outputs"]))
    json.dumps(info)
    pol.save(tmp_path / "policy")
    assert lfdkit.load_policy(tmp_path / "policy").fit_info["outputs"] == json.loads(json.dumps(info["outputs"]))
