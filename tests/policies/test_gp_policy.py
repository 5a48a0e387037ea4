import json

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as skk

import lfdkit
from lfdkit.gp.kernels import SE, Matern
from lfdkit.policies.gp import GPPolicy

rng = np.random.default_rng(0)
X = rng.uniform(0, 5, (40, 2))
Y = np.c_[np.sin(X[:, 0]) + 0.1 * rng.normal(size=40), 3.0 * np.cos(X[:, 1]) + 5.0]
Xs = rng.uniform(0, 5, (30, 2))


@pytest.mark.parametrize("normalize_y", [False, True])
@pytest.mark.parametrize(
    "kernel,sk",
    [
        (SE([0.7, 1.3], 2.0), skk.ConstantKernel(2.0) * skk.RBF([0.7, 1.3])),
        (Matern(2.5, 0.8, 1.5), skk.ConstantKernel(1.5) * skk.Matern(0.8, nu=2.5)),
    ],
)
def test_fixed_hyperparameters_equal_sklearn(kernel, sk, normalize_y):
    pol = GPPolicy(kernel, noise=0.05, optimize=False, normalize_y=normalize_y).fit(X, Y)
    p = pol.predict(Xs, full_cov=True)
    ref = GaussianProcessRegressor(sk + skk.WhiteKernel(0.05), alpha=0.0, optimizer=None, normalize_y=normalize_y)
    ref.fit(X, Y)
    mean, std = ref.predict(Xs, return_std=True)
    assert p.mean.shape == p.var.shape == (30, 2) and p.cov.shape == (2, 30, 30)
    np.testing.assert_allclose(p.mean, mean, atol=1e-10)
    np.testing.assert_allclose(p.std, std, atol=1e-10)
    np.testing.assert_allclose(np.diagonal(p.cov, axis1=1, axis2=2).T, p.var, atol=1e-12)
    np.testing.assert_allclose(p.latent_var + p.noise_var, p.var)
    assert pol.log_marginal_likelihood() == pytest.approx(ref.log_marginal_likelihood_value_, rel=1e-10)


def test_optimised_fit_matches_sklearn_and_reports():
    pol = GPPolicy(SE(1.0, 1.0), noise=0.1, restarts=2, normalize_y=True).fit(X, Y[:, :1])
    ref = GaussianProcessRegressor(
        skk.ConstantKernel(1.0) * skk.RBF(1.0) + skk.WhiteKernel(0.1), alpha=0.0, normalize_y=True, n_restarts_optimizer=2
    ).fit(X, Y[:, 0])
    info = pol.fit_info
    assert info["lml"] == pytest.approx(ref.log_marginal_likelihood_value_, abs=1e-6)
    assert info["outputs"][0]["success"] and info["N"] == 40 and not info["replicated"]
    json.dumps(info)


def test_per_sample_noise_is_added():
    nv = np.full((40, 2), 0.02)
    a = GPPolicy(SE(1.0), noise=0.05, optimize=False, normalize_y=False).fit(X, Y, noise_var=nv)
    b = GPPolicy(SE(1.0), noise=0.07, optimize=False, normalize_y=False).fit(X, Y)
    np.testing.assert_allclose(a.predict(Xs).mean, b.predict(Xs).mean, atol=1e-12)
    pa = a.predict(Xs, noise_var=np.full((30, 1), 0.5))
    np.testing.assert_allclose(pa.noise_var, 0.55)


def test_save_load_roundtrip_identical(tmp_path):
    Xr = np.repeat(X, 3, axis=0)
    Yr = np.repeat(Y, 3, axis=0) + 0.1 * rng.normal(size=(120, 2))
    pol = lfdkit.build(
        "policy", {"type": "gp", "kernel": {"type": "matern", "nu": 1.5, "lengthscale": [1.0, 1.0]}, "restarts": 1}
    ).fit(Xr, Yr)
    assert pol.fit_info["replicated"] and pol.fit_info["n_unique"] == 40
    pol.save(tmp_path / "policy")
    meta = json.loads((tmp_path / "policy" / "policy.json").read_text())
    assert meta["lfdkit_version"] == lfdkit.__version__ and meta["shapes"]["N"] == 120
    for loaded in (lfdkit.load_policy(tmp_path / "policy"), GPPolicy.load(tmp_path / "policy")):
        a, b = pol.predict(Xs, full_cov=True), loaded.predict(Xs, full_cov=True)
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.var, b.var) and np.array_equal(a.cov, b.cov)
        assert loaded.gps[1].kernel.to_spec() == pol.gps[1].kernel.to_spec()
    with np.load(tmp_path / "policy" / "arrays.npz", allow_pickle=False) as z:
        assert "X" in z.files


def test_predict_before_fit_and_shape_errors():
    pol = GPPolicy(SE(1.0))
    with pytest.raises(RuntimeError):
        pol.predict(Xs)
    pol.optimize = False
    pol.fit(X, Y)
    with pytest.raises(ValueError):
        pol.predict(Xs[:, :1])


def test_replication_option_and_white_kernel_force_full_path():
    Xr = np.repeat(X, 2, axis=0)
    Yr = np.repeat(Y, 2, axis=0) + 0.05 * rng.normal(size=(80, 2))
    auto = GPPolicy(SE(1.0), noise=0.05, optimize=False).fit(Xr, Yr)
    off = GPPolicy(SE(1.0), noise=0.05, optimize=False, replication="off").fit(Xr, Yr)
    assert auto.fit_info["replicated"] and not off.fit_info["replicated"]
    a, b = auto.predict(Xs), off.predict(Xs)
    np.testing.assert_allclose(a.mean, b.mean, rtol=1e-9)
    np.testing.assert_allclose(a.var, b.var, rtol=1e-9)
    assert auto.log_marginal_likelihood() == pytest.approx(off.log_marginal_likelihood(), rel=1e-12)
    from lfdkit.gp.kernels import White

    white = GPPolicy(SE(1.0) + White(0.01), noise=0.05, optimize=False).fit(Xr, Yr)
    assert not white.fit_info["replicated"]


def test_one_dimensional_targets_and_spec_roundtrip():
    pol = GPPolicy(Matern(1.5, 1.0), optimize=False).fit(X, Y[:, 0])
    assert pol.predict(Xs).mean.shape == (30, 1)
    again = lfdkit.build("policy", pol.to_spec())
    assert again.to_spec() == pol.to_spec()


def test_not_positive_definite_is_a_typed_error_with_a_message():
    import torch

    from lfdkit.errors import NotPositiveDefiniteError
    from lfdkit.gp.kernels.base import Kernel

    class Indefinite(Kernel):
        type_name = "indefinite"

        def forward(self, X1, X2):
            return -torch.ones(X1.shape[0], X2.shape[0], dtype=torch.float64)

    with pytest.raises(NotPositiveDefiniteError, match="not positive definite"):
        GPPolicy(Indefinite(), noise=1e-3, optimize=False).fit(X, Y)


def test_fixed_noise_stays_and_fit_info_reports_it():
    pol = GPPolicy(SE(1.0), noise=0.2, noise_fixed=True, restarts=0).fit(X, Y[:, 0])
    assert pol.fit_info["outputs"][0]["noise"] == pytest.approx(0.2, rel=1e-14)


def test_save_writes_the_input_schema_and_load_restores_it(tmp_path):
    """Policy.save writes the typed inputs like the pipeline does: load -> save -> load still
    predicts from a mapping; a policy without inputs saved over it leaves none behind."""
    from lfdkit.errors import DataError
    from lfdkit.inputs import InputSchema, Variable

    INPUTS_FILE = "inputs.json"
    schema = InputSchema([Variable("phase"), Variable("size", "integer")])
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": [1.0, 2.0]},
                                  "optimize": False}).fit(X, Y)
    pol.input_schema = schema
    pol.save(tmp_path / "a")
    assert json.loads((tmp_path / "a" / INPUTS_FILE).read_text()) == schema.to_json()
    lfdkit.load_policy(tmp_path / "a").save(tmp_path / "b")
    for again in (lfdkit.load_policy(tmp_path / "b"), GPPolicy.load(tmp_path / "b")):
        assert again.input_schema == schema
        s = np.linspace(0, 5, 4)
        from_mapping = again.predict({"phase": s, "size": 3})
        from_array = pol.predict(np.column_stack([s, np.full(4, 3.0)]))
        np.testing.assert_array_equal(from_mapping.mean, from_array.mean)
    plain = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}, "optimize": False}).fit(X, Y)
    plain.save(tmp_path / "b")
    assert not (tmp_path / "b" / INPUTS_FILE).exists()
    assert lfdkit.load_policy(tmp_path / "b").input_schema is None
    (tmp_path / "b" / INPUTS_FILE).write_text(json.dumps([{"name": "phase"}]))
    with pytest.raises(DataError, match=r"the inputs \['phase'\] take 1 columns but the policy was fitted on 2"):
        lfdkit.load_policy(tmp_path / "b")


def test_phases_per_demonstration_replicate_and_fit_info_counts_merges():
    """t / t_end per demonstration differs in the last bits; within the tolerance the inputs are
    replicates (fit_info counts them), and ``replication: off`` in the spec gives the plain GP."""
    from lfdkit.gp.exact import log_marginal_likelihood
    import torch

    r = np.random.default_rng(7)
    phases = [np.arange(50) * dt / (49 * dt) for dt in r.uniform(0.001, 0.02, 4)]
    Xp = np.concatenate(phases)[:, None]
    assert np.unique(Xp).size > 50
    Yp = np.c_[np.sin(5 * Xp[:, 0]), np.cos(3 * Xp[:, 0])] + 0.05 * r.normal(size=(200, 2))
    spec = {"type": "gp", "kernel": {"type": "matern", "nu": 2.5, "lengthscale": 0.2}, "noise": 0.05, "optimize": False}
    auto = lfdkit.build("policy", spec).fit(Xp, Yp)
    info = auto.fit_info
    assert info["replicated"] and info["n_unique"] == 50 and info["N"] == 200
    assert 0 < info["n_snapped"] <= 150 and info["replication_tol"] == 1e-12
    off = lfdkit.build("policy", {**spec, "replication": "off"}).fit(Xp, Yp)
    assert not off.fit_info["replicated"] and off.fit_info["n_unique"] == 200 and off.fit_info["n_snapped"] == 0
    # off: the full GP on the inputs as given
    yj = (Yp[:, 0] - Yp[:, 0].mean()) / Yp[:, 0].std()
    with torch.no_grad():
        ref = float(log_marginal_likelihood(Matern(2.5, 0.2), Xp, yj, torch.full((200,), 0.05, dtype=torch.float64)))
    assert off.fit_info["outputs"][0]["lml"] == pytest.approx(ref, rel=1e-12)
    # the two differ only by the 1e-12 snap of the inputs
    assert auto.log_marginal_likelihood() == pytest.approx(off.log_marginal_likelihood(), rel=1e-8)
