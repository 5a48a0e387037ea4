"""Via-points and products on fitted GP policies: closed forms, no refit, no mutation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.adaptation.product import ProductPolicy
from lfdkit.adaptation.via_points import ViaPointPolicy, ViaPoints
from lfdkit.errors import DataError


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def gp_policy(X, Y, ls=0.2, noise=0.01):
    spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": ls, "variance": 1.0},
            "noise": noise, "optimize": False, "normalize_y": False}
    return lfdkit.build("policy", spec).fit(X, Y)


def data():
    X = np.linspace(0, 1, 15)[:, None]
    Y = np.column_stack([np.sin(2 * np.pi * X[:, 0]), np.cos(2 * np.pi * X[:, 0])])
    return X, Y


def _se(A, B, ls=0.2, var=1.0):
    d = A[:, None, 0] - B[None, :, 0]
    return var * np.exp(-0.5 * (d / ls) ** 2)


def test_via_point_is_exact_gp_conditioning():
    """A via-point (x_v, y_v, s2) on pi = f + eps conditions the latent f: it is one more
    observation of f with noise s2 only (the white noise eps is not conditioned, and stays in
    the predictive). Reference: the closed-form Gaussian conditioning in numpy."""
    X, Y = data()
    pol = gp_policy(X, Y)
    xv, yv, s2, noise = np.array([[0.37]]), 0.8, 1e-3, 0.01
    adapted = lfdkit.build("adaptation", {"type": "via_points", "variance": s2,
                                          "points": [{"input": 0.37, "output": [0.8, None]}]}).apply(pol)
    assert isinstance(adapted, ViaPointPolicy)
    xs = np.array([[0.1], [0.3], [0.37], [0.6]])
    p = adapted.predict(xs, full_cov=True)
    # f | data, via-point: GP regression on [X; x_v] with noise variances [noise..., s2]
    Xa = np.vstack([X, xv])
    ya = np.append(Y[:, 0], yv)
    Ka = _se(Xa, Xa) + np.diag(np.append(np.full(len(X), noise), s2))
    Ksa = _se(xs, Xa)
    mean = Ksa @ np.linalg.solve(Ka, ya)
    cov_f = _se(xs, xs) - Ksa @ np.linalg.solve(Ka, Ksa.T)
    np.testing.assert_allclose(p.mean[:, 0], mean, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(p.cov[0], cov_f + noise * np.eye(len(xs)), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(p.latent_cov[0], cov_f, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(p.white_var[:, 0], noise)
    # output 1 was unconstrained (NaN): unchanged
    base = pol.predict(xs, full_cov=True)
    np.testing.assert_allclose(p.mean[:, 1], base.mean[:, 1], atol=1e-12)
    np.testing.assert_allclose(p.cov[1], base.cov[1], atol=1e-12)


def test_via_point_pulls_the_policy_and_leaves_the_original_untouched():
    X, Y = data()
    pol = gp_policy(X, Y)
    xs = np.linspace(0, 1, 41)[:, None]
    before = pol.predict(xs)
    tight = ViaPoints([[0.5]], [[1.5, 0.0]], variance=1e-8).apply(pol)
    loose = ViaPoints([[0.5]], [[1.5, 0.0]], variance=1e4).apply(pol)
    at = np.array([[0.5]])
    assert tight.predict(at).mean[0, 0] == pytest.approx(1.5, abs=1e-3)
    # the smooth part is pinned; the white noise (0.01) is kept in the predictive
    assert tight.predict(at).latent_var[0, 0] < 1e-6
    assert tight.predict(at).var[0, 0] == pytest.approx(0.01, rel=1e-4)
    np.testing.assert_allclose(loose.predict(xs).mean, before.mean, atol=1e-4)
    after = pol.predict(xs)
    np.testing.assert_array_equal(after.mean, before.mean)
    np.testing.assert_array_equal(after.var, before.var)
    # adapting an adapted policy works (chaining)
    twice = ViaPoints([[0.9]], [[0.0, 2.0]], variance=1e-8).apply(tight)
    assert twice.predict(np.array([[0.9]])).mean[0, 1] == pytest.approx(2.0, abs=1e-3)
    assert twice.predict(at).mean[0, 0] == pytest.approx(1.5, abs=1e-3)


def test_variance_profile_and_correlation():
    X, Y = data()
    pol = gp_policy(X, Y)
    vp = lfdkit.build("adaptation", {
        "type": "via_points", "points": [{"input": 0.2, "output": [1.0, 0.0]}, {"input": 0.8, "output": [1.0, 0.0]}],
        "profile": {"inputs": [0.0, 1.0], "variances": [1e-6, 1e-2]},
        "correlation": {"type": "se", "lengthscale": 0.3}})
    np.testing.assert_allclose(vp.variance[:, 0], np.exp(np.interp([0.2, 0.8], [0, 1], np.log([1e-6, 1e-2]))))
    C = vp.constraint_cov(0, np.array([0, 1]))
    assert C[0, 1] == pytest.approx(np.sqrt(C[0, 0] * C[1, 1]) * np.exp(-0.5 * (0.6 / 0.3) ** 2))
    p = vp.apply(pol).predict(np.array([[0.2], [0.8]]))
    # the stronger (smaller-variance) constraint is followed more closely
    assert abs(p.mean[0, 0] - 1.0) < abs(p.mean[1, 0] - 1.0)


def test_product_of_policies():
    X, Y = data()
    p1 = gp_policy(X, Y)
    p2 = gp_policy(X, Y + 1.0, noise=0.04)
    xs = np.linspace(0, 1, 9)[:, None]
    a, b = p1.predict(xs, full_cov=True), p2.predict(xs, full_cov=True)
    comb = lfdkit.build("adaptation", {"type": "product"}).apply(p1, p2)
    assert isinstance(comb, ProductPolicy)
    c = comb.predict(xs)
    v_ref = 1.0 / (1.0 / a.var + 1.0 / b.var)
    np.testing.assert_allclose(c.var, v_ref, rtol=1e-10)
    np.testing.assert_allclose(c.mean, v_ref * (a.mean / a.var + b.mean / b.var), rtol=1e-10)
    # the product with itself: same mean, half the variance
    same = lfdkit.build("adaptation", {"type": "product"}).apply(p1, p1).predict(xs)
    np.testing.assert_allclose(same.mean, a.mean, atol=1e-12)
    np.testing.assert_allclose(same.var, a.var / 2, rtol=1e-10)
    # joint product (6.94-6.96 over the query set)
    j = lfdkit.build("adaptation", {"type": "product", "joint": True}).apply(p1, p2).predict(xs, full_cov=True)
    S_ref = np.linalg.inv(np.linalg.inv(a.cov[0]) + np.linalg.inv(b.cov[0]))
    np.testing.assert_allclose(j.cov[0], S_ref, rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(j.mean[:, 0], S_ref @ (np.linalg.solve(a.cov[0], a.mean[:, 0])
                                                      + np.linalg.solve(b.cov[0], b.mean[:, 0])), rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(p1.predict(xs).mean, a.mean)  # untouched


def test_via_points_spec_errors():
    for bad in ({"type": "via_points", "points": []},
                {"type": "via_points", "points": [{"input": 0.1, "output": [1.0]}, {"input": 0.2, "output": [1.0, 2.0]}]},
                {"type": "via_points", "points": [{"input": 0.1, "output": [1.0, 2.0], "variance": [1.0, 2.0, 3.0]}]},
                {"type": "via_points", "points": [{"input": 0.1, "output": [1.0]}], "variance": -1.0},
                {"type": "via_points", "points": [{"input": 0.1, "output": [1.0]}],
                 "profile": {"inputs": [1.0, 0.0], "variances": [1.0, 1.0]}}):
        with pytest.raises(lfdkit.errors.SpecError):
            lfdkit.build("adaptation", bad)


def test_via_points_variance_shapes():
    vp = ViaPoints([[0.1], [0.2]], [[1.0, 2.0], [3.0, 4.0]], variance=[1e-3, 1e-2])
    np.testing.assert_allclose(vp.variance, [[1e-3, 1e-3], [1e-2, 1e-2]])
    vp = ViaPoints([[0.1], [0.2]], [[1.0, 2.0], [3.0, 4.0]], variance=2e-3)
    np.testing.assert_allclose(vp.variance, 2e-3)
    with pytest.raises(ValueError):
        ViaPoints([[0.1], [0.2]], [[1.0, 2.0], [3.0, 4.0]], variance=[1e-3, 1e-2, 1.0])
    with pytest.raises(ValueError):
        ViaPoints([[0.1]], [[1.0, 2.0]], variance=0.0)


def _policy_with_inputs(tmp_path):
    """A GP over (phase, letter) saved with its typed inputs and loaded back (as after ``lfdkit run``)."""
    from lfdkit.inputs import InputSchema, Variable
    from lfdkit.pipeline import save_policy

    s = np.linspace(0, 1, 15)
    X = np.vstack([np.column_stack([s, np.zeros(15)]), np.column_stack([s, np.ones(15)])])
    Y = np.column_stack([np.where(X[:, 1] == 0, 1.0, -1.0) * np.sin(3 * X[:, 0]), np.cos(3 * X[:, 0])])
    spec = {"type": "gp", "kernel": {"type": "se", "lengthscale": [0.2, 1.0], "variance": 1.0},
            "noise": 0.01, "optimize": False, "normalize_y": False}
    pol = lfdkit.build("policy", spec).fit(X, Y)
    pol.input_schema = InputSchema([Variable("phase"), Variable("letter", "categorical", ("C", "G"))])
    save_policy(pol, tmp_path / "policy")
    return lfdkit.load_policy(tmp_path / "policy")


def test_adapted_policies_take_mappings_like_the_base_policy(tmp_path):
    from lfdkit.adaptation.product import PolicyProduct

    pol = _policy_with_inputs(tmp_path)
    s = np.linspace(0, 1, 7)
    mapping = {"phase": s, "letter": "G"}
    array = np.column_stack([s, np.ones(7)])
    via = ViaPoints([[0.5, 1.0]], [[2.0, np.nan]], variance=1e-8).apply(pol)
    assert via.input_schema == pol.input_schema
    a, b = via.predict(mapping, full_cov=True), via.predict(array, full_cov=True)
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.cov, b.cov)
    assert via.predict({"phase": [0.5], "letter": "G"}).mean[0, 0] == pytest.approx(2.0, abs=1e-3)
    twice = ViaPoints([[0.2, 0.0]], [[np.nan, 0.5]], variance=1e-8).apply(via)  # chained
    assert twice.predict({"phase": [0.2], "letter": "C"}).mean[0, 1] == pytest.approx(0.5, abs=1e-3)
    product = PolicyProduct().apply(pol, via)
    assert product.input_schema == pol.input_schema
    np.testing.assert_array_equal(product.predict(mapping).mean, product.predict(array).mean)
    # the schema comes from the first policy that has one
    bare = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": [0.2, 1.0]},
                                   "optimize": False}).fit(array, np.zeros((7, 2)))
    assert PolicyProduct().apply(bare, pol).input_schema == pol.input_schema
    with pytest.raises(DataError, match="no input schema"):
        ViaPoints([[0.5, 1.0]], [[2.0, 0.0]]).apply(bare).predict(mapping)


def test_product_of_policies_with_different_inputs_is_an_error(tmp_path):
    from lfdkit.adaptation.product import PolicyProduct
    from lfdkit.inputs import InputSchema, Variable

    pol = _policy_with_inputs(tmp_path)
    other = _policy_with_inputs(tmp_path / "other")
    other.input_schema = InputSchema([Variable("phase"), Variable("letter", "categorical", ("G", "C"))])
    with pytest.raises(DataError, match="policy 1 has the inputs .* must share their inputs"):
        PolicyProduct().apply(pol, other)
