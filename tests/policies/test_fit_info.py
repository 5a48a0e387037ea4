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
        f_gp = pol.gps[j]
        assert mean["kernel"] == f_gp.kernel.to_spec() and noise["kernel"] == pol._zgps[j].kernel.to_spec()
        with torch.no_grad():
            assert mean["lml"] == pytest.approx(pol.log_marginal_likelihood(j), rel=1e-10)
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


def _sides_data():
    """y = +-(1 + h) sin(2 pi s): the two sides are perfectly anti-correlated."""
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 12)
    rows, ys = [], []
    for h in (0.1, 0.2, 0.3):
        for side in (0, 1):
            rows.append(np.column_stack([s, np.full_like(s, h), np.full_like(s, side)]))
            ys.append((1 if side else -1) * np.sin(2 * np.pi * s) * (1 + h) + 0.02 * rng.standard_normal(s.size))
    return np.vstack(rows), np.concatenate(ys)[:, None]


def _product(scales=None):
    k = {"type": "product", "kernels": [{"type": "se", "lengthscale": 0.2, "active_dims": [0]},
                                        {"type": "se", "lengthscale": 0.2, "active_dims": [1]},
                                        {"type": "compound_symmetry", "levels": 2, "active_dims": [2]}]}
    return k if scales is None else {**k, "scales": scales}


def test_hyperparameters_at_a_bound_are_warnings_and_redundant_scales_are_fixed():
    """Issue 10.6: phase x height x side, every scale free: the category variance ran to its
    upper bound 1e5 (the redundant scales drift) and the fit said success with no note."""
    X, Y = _sides_data()
    free = lfdkit.build("policy", {"type": "gp", "kernel": _product("all"), "restarts": 1}).fit(X, Y)
    out = free.fit_info["outputs"][0]
    assert out["success"]
    hits = {h["parameter"]: h for h in out["at_bounds"]}
    assert hits["kernel.2(compound_symmetry).category_variance"]["bound"] == "upper"
    assert hits["kernel.2(compound_symmetry).category_variance"]["limit"] == 1e5
    assert any("category_variance = 1e+05 is at its upper bound 1e+05" in w for w in free.fit_info["warnings"])
    json.dumps(free.fit_info)  # report.json-ready
    # default: one scale (the compound symmetry's, whose ratio matters) learnt, the others fixed
    pol = lfdkit.build("policy", {"type": "gp", "kernel": _product(), "restarts": 0}).fit(X, Y)
    spec = pol.fit_info["outputs"][0]["kernel"]
    assert spec["scales"] == "one"
    assert [k.get("fixed") for k in spec["kernels"]] == [["variance"], ["variance"], None]
    assert spec["kernels"][0]["variance"] == 1.0
    names = {h["parameter"] for h in pol.fit_info["outputs"][0]["at_bounds"]}
    assert "kernel.2(compound_symmetry).category_variance" not in names
    assert 0.1 < spec["kernels"][2]["category_variance"] < 1e3
    # the same fit up to the (bounded) shared part: the redundancy cost nothing
    assert pol.fit_info["lml"] == pytest.approx(free.fit_info["lml"], abs=2.0)


def test_no_warnings_for_a_fit_inside_its_bounds():
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.3}, "restarts": 0}).fit(X, Y)
    assert pol.fit_info["warnings"] == []
    assert all(o["at_bounds"] == [] for o in pol.fit_info["outputs"])
    fixed = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}, "optimize": False}).fit(X, Y)
    assert fixed.fit_info["warnings"] == [] and "at_bounds" not in fixed.fit_info["outputs"][0]
