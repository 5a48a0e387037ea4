"""LMC policy: task-file spec, learnt output correlation, heterotopic transfer, save/load."""

import json

import numpy as np
import pytest

import lfdkit
from lfdkit.errors import LfdkitError, SpecError
from lfdkit.gp.kernels import SE
from lfdkit.persist import load_policy
from lfdkit.policies.gp import GPPolicy
from lfdkit.policies.lmc import LMCPolicy

N = 30
X = np.linspace(0, 1, N)[:, None]
G, H = np.sin(4 * np.pi * X[:, 0]), np.cos(4 * np.pi * X[:, 0])
noise = 0.02 * np.random.default_rng(0).normal(size=(N, 2))


def toy(rho):
    """Two outputs whose (empirical) correlation is rho: y1 = g, y2 = 2 (rho g + sqrt(1 - rho^2) h) + 1."""
    return np.c_[G, 2 * (rho * G + np.sqrt(1 - rho**2) * H) + 1] + noise


SPEC = {"type": "lmc", "kernels": [{"type": "se", "lengthscale": 0.3, "fixed": ["variance"]}], "rank": 1, "restarts": 0}


@pytest.mark.parametrize("rho", [0.6, -0.8])
def test_learnt_correlation_recovers_the_toy(rho):
    pol = lfdkit.build("policy", SPEC).fit(X, toy(rho))
    assert isinstance(pol, LMCPolicy)
    assert pol.fit_info["success"]
    assert pol.output_correlation()[0, 1] == pytest.approx(rho, abs=0.07)
    B = np.asarray(pol.fit_info["B"])
    assert B.shape == (1, 2, 2) and np.linalg.eigvalsh(B[0]).min() > 0
    json.dumps(pol.fit_info)


def test_correlated_output_fills_in_missing_values():
    Y = toy(0.95)
    Ym = Y.copy()
    Ym[N // 2:, 1] = np.nan  # output 1 only observed on the first half
    lmc = lfdkit.build("policy", SPEC).fit(X, Ym)
    ind = GPPolicy(SE(0.3), noise=0.01, restarts=0).fit(X[: N // 2], Y[: N // 2, 1])
    err_lmc = np.abs(lmc.predict(X[N // 2:]).mean[:, 1] - Y[N // 2:, 1]).mean()
    err_ind = np.abs(ind.predict(X[N // 2:]).mean[:, 0] - Y[N // 2:, 1]).mean()
    assert err_lmc < 0.3 * err_ind


def test_prediction_shapes_and_consistency():
    pol = LMCPolicy([SE(0.3, fixed=["variance"])], rank=1, noise=[0.01, 0.02], optimize=False).fit(X, toy(0.6))
    Xs = np.linspace(0, 1, 7)[:, None]
    p = pol.predict(Xs, full_cov=True, output_cov=True)
    assert p.mean.shape == p.var.shape == (7, 2) and p.output_cov.shape == (7, 2, 2)
    assert p.cov.shape == p.latent_cov.shape == (2, 7, 7) and p.joint_latent_cov.shape == (14, 14)
    np.testing.assert_allclose(np.diagonal(p.output_cov, axis1=1, axis2=2), p.var, rtol=1e-12)
    np.testing.assert_allclose(np.diagonal(p.cov, axis1=1, axis2=2).T, p.var, rtol=1e-10)
    np.testing.assert_allclose(p.latent_output_cov[:, 0, 1], p.joint_latent_cov[np.arange(7), 7 + np.arange(7)], rtol=1e-10)
    np.testing.assert_allclose(p.latent_var + p.noise_var, p.var)
    assert p.latent_output_cov[:, 0, 1].min() > 0  # positively correlated outputs
    np.testing.assert_allclose(pol(Xs), p.mean)
    with pytest.raises(ValueError, match="columns"):
        pol.predict(np.zeros((2, 3)))


def test_save_load_roundtrip_identical(tmp_path):
    Y = toy(0.6)
    Y[3, 0] = np.nan
    pol = LMCPolicy([SE(0.3, fixed=["variance"]), SE(0.05, fixed=["variance"])], rank=1, restarts=0, maxiter=15).fit(
        X, Y, noise_var=np.full((N, 1), 1e-4)
    )
    pol.save(tmp_path / "policy")
    meta = json.loads((tmp_path / "policy" / "policy.json").read_text())
    assert meta["policy"]["type"] == "lmc" and len(meta["policy"]["coregionalization"]) == 2
    back = load_policy(tmp_path / "policy")
    assert isinstance(back, LMCPolicy) and LMCPolicy.load(tmp_path / "policy").output_dim == 2
    Xs = np.linspace(-0.1, 1.1, 9)[:, None]
    a, b = pol.predict(Xs, full_cov=True, output_cov=True), back.predict(Xs, full_cov=True, output_cov=True)
    for field in ("mean", "var", "output_cov", "joint_latent_cov"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert back.log_marginal_likelihood() == pol.log_marginal_likelihood()
    # the saved spec rebuilds (with the learnt values) and predicts alike without optimising
    spec = dict(meta["policy"], optimize=False)
    again = lfdkit.build("policy", spec).fit(X, Y, noise_var=np.full((N, 1), 1e-4))
    np.testing.assert_allclose(again.predict(Xs).mean, a.mean, rtol=1e-9, atol=1e-10)


def test_spec_errors():
    with pytest.raises(LfdkitError, match="coregionalization"):
        lfdkit.build("policy", dict(SPEC, coregionalization=[{"L": [[1.0], [0.5]], "kappa": [0.1, 0.1]}] * 2))
    with pytest.raises(LfdkitError, match="rank"):
        lfdkit.build("policy", dict(SPEC, coregionalization=[{"L": [[1.0, 0.0], [0.5, 0.0]], "kappa": [0.1, 0.1]}]))
    with pytest.raises(LfdkitError, match="kappa"):
        lfdkit.build("policy", dict(SPEC, coregionalization=[{"L": [[1.0], [0.5]], "kappa": [0.1]}]))
    pol = lfdkit.build("policy", dict(SPEC, coregionalization=[{"L": [[1.0], [0.5], [0.2]], "kappa": [0.1] * 3}]))
    with pytest.raises(SpecError) as err:  # sizes that need the data: at fit, naming setting and sizes
        pol.fit(X, toy(0.6))
    assert err.value.problems == [
        "lmc policy setting 'coregionalization[0].L': 3 rows given for 2 outputs (Y has 2 columns); "
        "expected 2 (one per output)",
        "lmc policy setting 'coregionalization[0].kappa': 3 values given for 2 outputs (Y has 2 columns); "
        "expected 2 (one per output)"]


def test_noise_of_the_wrong_size_is_a_spec_error():
    pol = lfdkit.build("policy", dict(SPEC, noise=[0.1, 0.1, 0.1]))
    with pytest.raises(SpecError, match=r"^lmc policy setting 'noise': 3 values given for 2 outputs \(Y has 2 columns\); "
                       r"expected 1 \(for every output\) or 2 \(one per output\)$"):
        pol.fit(X, toy(0.6))
    # known when built: the noise against the outputs of the coregionalization values
    with pytest.raises(SpecError, match="'noise': 2 values given for 3 outputs"):
        lfdkit.build("policy", dict(SPEC, noise=[0.1, 0.2],
                                    coregionalization=[{"L": [[1.0], [0.5], [0.2]], "kappa": [0.1] * 3}]))
    with pytest.raises(SpecError, match=r"'coregionalization\[0\].L': 2 columns given; expected 1 \(rank\)"):
        LMCPolicy([SE(0.3)], coregionalization=[{"L": [[1.0, 0.0], [0.5, 0.0]], "kappa": [0.1, 0.1]}]).fit(X, toy(0.6))
    # a valid one still fits
    assert LMCPolicy([SE(0.3)], noise=[0.1, 0.2], optimize=False).fit(X, toy(0.6)).is_fitted


def test_nonstationary_latent_kernel_saves(tmp_path):
    from lfdkit.gp.kernels import Linear

    pol = LMCPolicy([Linear(1.0, fixed=["variance"]), SE(0.3, fixed=["variance"])], optimize=False).fit(X, toy(0.6))
    C = pol.output_covariance()
    assert C.shape == (2, 2) and np.all(np.isfinite(pol.output_correlation()))
    np.testing.assert_allclose(pol.output_covariance(X[:1]), pol.output_covariance(X[:1]).T)
    pol.save(tmp_path / "p")
    np.testing.assert_array_equal(load_policy(tmp_path / "p").predict(X).mean, pol.predict(X).mean)
