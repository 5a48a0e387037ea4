"""The sparse GP policy (type: sparse_gp, lfdkit.policies.sparse)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.errors import DataError, NumericalError
from lfdkit.gp import memory
from lfdkit.gp.kernels.se3 import example_poses
from lfdkit.policies import sparse as sparse_policy
from lfdkit.policies.gp import GPPolicy
from lfdkit.policies.sparse import SparseGPPolicy

pytestmark = pytest.mark.filterwarnings("ignore:Converting a tensor with requires_grad")


def _poses(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = example_poses(n, rng)
    Y = np.c_[np.sin(X[:, 3]) + 0.3 * X[:, 0], np.cos(X[:, 4]) * X[:, 5]] + 0.05 * rng.standard_normal((n, 2))
    return X, Y


SE3 = {"type": "se3", "lengthscale": 1.0, "variance": 1.0}


def test_built_from_a_task_mapping_with_an_se3_kernel_fits_and_predicts() -> None:
    X, Y = _poses(300)
    policy = lfdkit.build("policy", {"type": "sparse_gp", "kernel": SE3, "inducing": 40, "maxiter": 30})
    assert isinstance(policy, SparseGPPolicy)
    policy.fit(X, Y)
    pred = policy.predict(X[:20])
    assert pred.mean.shape == (20, 2) and pred.var.shape == (20, 2)
    assert np.all(pred.var >= pred.noise_var) and np.all(pred.latent_var >= 0)
    rmse = np.sqrt(np.mean((pred.mean - Y[:20]) ** 2))
    assert rmse < 0.5 * Y.std()  # it learnt something
    info = policy.fit_info
    assert info["N"] == 300 and info["n_inducing"] == [40, 40]
    assert info["elbo"] == pytest.approx(policy.elbo(), rel=1e-9)
    assert policy.to_spec()["type"] == "sparse_gp"


def test_task_file_validates_with_a_sparse_policy(tmp_path: Path) -> None:
    text = Path("tasks/handwriting.yaml").read_text()
    start = text.index("policy:")
    end = text.index("evaluate:")
    task = tmp_path / "sparse.yaml"
    task.write_text(text[:start] + "policy:\n  type: sparse_gp\n  kernel: {type: matern, nu: 2.5, lengthscale: 0.2}\n"
                    "  inducing: 64\n" + text[end:])
    spec = lfdkit.load_task(task)
    assert spec.policy.type == "sparse_gp"
    bad = tmp_path / "bad.yaml"
    bad.write_text(task.read_text().replace("inducing: 64", "inducing: 0"))
    with pytest.raises(lfdkit.errors.SpecError, match="inducing"):
        lfdkit.load_task(bad)


def test_with_every_input_inducing_it_is_the_exact_gp() -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (60, 1))
    Y = np.sin(6 * X) + 0.1 * rng.standard_normal((60, 1))
    kernel = {"type": "se", "lengthscale": 0.2, "variance": 1.0}
    sparse = lfdkit.build("policy", {"type": "sparse_gp", "kernel": kernel, "noise": 0.05, "inducing": 100,
                                     "optimize": False, "jitter": 1e-12}).fit(X, Y)
    exact = lfdkit.build("policy", {"type": "gp", "kernel": kernel, "noise": 0.05, "optimize": False}).fit(X, Y)
    Xs = np.linspace(-0.1, 1.1, 25)[:, None]
    a, b = sparse.predict(Xs, full_cov=True), exact.predict(Xs, full_cov=True)
    np.testing.assert_allclose(a.mean, b.mean, atol=1e-6)
    np.testing.assert_allclose(a.var, b.var, atol=1e-6)
    np.testing.assert_allclose(a.cov, b.cov, atol=1e-6)
    assert sparse.fit_info["elbo"] == pytest.approx(exact.fit_info["lml"], abs=1e-5)


def test_save_and_load_without_pickle_predict_the_same(tmp_path: Path) -> None:
    X, Y = _poses(200, seed=2)
    policy = SparseGPPolicy(lfdkit.build("kernel", SE3), inducing=25, maxiter=20).fit(X, Y)
    policy.save(tmp_path / "p")
    meta = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert meta["policy"]["type"] == "sparse_gp" and meta["outputs"][0]["n_inducing"] == 25
    with np.load(tmp_path / "p" / "arrays.npz", allow_pickle=False) as npz:
        assert npz["Z_0"].shape == (25, 6)
    loaded = lfdkit.load_policy(tmp_path / "p")
    assert isinstance(loaded, SparseGPPolicy)
    Xs = example_poses(30, np.random.default_rng(9))
    a, b = policy.predict(Xs), loaded.predict(Xs)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.var, b.var)


def test_a_tampered_inducing_array_is_a_data_error_naming_the_file(tmp_path: Path) -> None:
    X, Y = _poses(120, seed=3)
    SparseGPPolicy(lfdkit.build("kernel", SE3), inducing=10, optimize=False).fit(X, Y).save(tmp_path / "p")
    path = tmp_path / "p" / "arrays.npz"
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["Z_1"] = arrays["Z_1"][:, :4]
    np.savez(path, **arrays)
    with pytest.raises(DataError, match=r"arrays.npz.*Z_1"):
        lfdkit.load_policy(tmp_path / "p")


def test_the_dense_size_guard_stops_exact_inference_but_not_the_sparse_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 1, (3000, 2))
    Y = np.sin(4 * X[:, :1]) + 0.1 * rng.standard_normal((3000, 1))
    monkeypatch.setattr(memory, "physical_memory_bytes", lambda: 400 * 2**20)  # 200 MiB planned: < 6 * 8 * 3000^2
    kernel = {"type": "se", "lengthscale": [0.3, 0.3]}
    with pytest.raises(NumericalError, match="needs about"):
        GPPolicy(lfdkit.build("kernel", kernel), optimize=False).fit(X, Y)
    policy = SparseGPPolicy(lfdkit.build("kernel", kernel), inducing=30, optimize=False).fit(X, Y)
    assert policy.predict(X[:5]).mean.shape == (5, 1)


def test_hyperparameters_on_a_subset_posterior_on_every_row() -> None:
    rng = np.random.default_rng(5)
    X = rng.uniform(0, 1, (800, 1))
    Y = np.sin(6 * X) + 0.1 * rng.standard_normal((800, 1))
    policy = SparseGPPolicy(lfdkit.build("kernel", {"type": "se", "lengthscale": 0.3}), inducing=15,
                            optimize_rows=200, maxiter=30).fit(X, Y)
    assert policy.fit_info["optimize_rows"] == 200
    assert policy.gps[0].X is not None and policy.gps[0].X.shape[0] == 800


def test_categorical_columns_of_the_inducing_inputs_keep_their_codes() -> None:
    rng = np.random.default_rng(6)
    X = np.c_[rng.uniform(0, 1, 400), rng.integers(0, 3, 400)]
    Y = np.sin(5 * X[:, 0]) + X[:, 1] + 0.1 * rng.standard_normal(400)
    kernel = {"type": "product", "kernels": [{"type": "se", "lengthscale": 0.3, "active_dims": [0]},
                                             {"type": "compound_symmetry", "levels": 3, "active_dims": [1]}]}
    policy = SparseGPPolicy(lfdkit.build("kernel", kernel), inducing=20, maxiter=25).fit(X, Y)
    Z = policy.gps[0].Z.numpy()
    assert set(np.unique(Z[:, 1])) <= {0.0, 1.0, 2.0}
    assert not np.isin(Z[:, 0], X[:, 0]).all()  # the real column did move off the training rows


def test_a_white_kernel_is_refused_with_one_line() -> None:
    with pytest.raises(ValueError, match="White"):
        lfdkit.build("policy", {"type": "sparse_gp", "kernel": {"type": "sum", "kernels": [
            {"type": "se", "lengthscale": 1.0}, {"type": "white", "variance": 0.1}]}})


def test_long_fits_report_progress(monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sparse_policy, "PROGRESS_ROWS", 100)
    monkeypatch.setattr(sparse_policy, "PROGRESS_EVERY", 1)
    rng = np.random.default_rng(7)
    X = rng.uniform(0, 1, (150, 1))
    Y = np.sin(6 * X) + 0.1 * rng.standard_normal((150, 1))
    SparseGPPolicy(lfdkit.build("kernel", {"type": "se", "lengthscale": 0.3}), inducing=10, maxiter=3).fit(X, Y)
    err = capfd.readouterr().err
    assert "sparse_gp output 0: iteration 1/3" in err and "inducing inputs" in err
    SparseGPPolicy(lfdkit.build("kernel", {"type": "se", "lengthscale": 0.3}), inducing=10, maxiter=3,
                   progress=False).fit(X, Y)
    assert "sparse_gp" not in capfd.readouterr().err
