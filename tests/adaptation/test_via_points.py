"""Via-point semantics (issue 10, points 4 and 5): the smooth part is conditioned, the white
noise is kept; closed forms computed independently in numpy; inputs with level names."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import lfdkit
from lfdkit.adaptation.via_points import ViaPointPolicy, ViaPoints, encode_inputs
from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema, Variable
from lfdkit.policies.gp import Prediction, white_kernel_var


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def reaching():
    """Five minimum-jerk reaches to goals 0.38 .. 0.42 m, 100 phases each, 3 mm sensor noise."""
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 100)
    mj = s**3 * (10 - 15 * s + 6 * s**2)
    X = np.tile(s, 5)[:, None]
    Y = np.concatenate([g * mj + 0.003 * rng.standard_normal(s.size) for g in (0.38, 0.39, 0.40, 0.41, 0.42)])
    return X, Y[:, None]


def test_via_point_at_the_end_moves_the_trajectory_not_one_sample():
    """Issue 10.4: on the homoscedastic GP a via-point at s = 1 (x = 0.45) gave 0.4007 at
    s = 0.999 but 0.4494 at s = 1.0 (a spike: the constraint was spent on that sample's noise)."""
    X, Y = reaching()
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se", "lengthscale": 0.45},
                                  "noise": 0.004, "optimize": False}).fit(X, Y)
    ad = lfdkit.build("adaptation", {"type": "via_points", "variance": 1e-8,
                                     "points": [{"input": 1.0, "output": [0.45]}]}).apply(pol)
    q = np.array([[0.99], [0.999], [1.0]])
    before, after = pol.predict(q), ad.predict(q)
    assert before.mean[2, 0] == pytest.approx(0.398, abs=3e-3)
    assert after.mean[2, 0] == pytest.approx(0.45, abs=1e-3)
    # the neighbours move with it: no spike
    assert after.mean[1, 0] == pytest.approx(after.mean[2, 0], abs=2e-3)
    assert after.mean[0, 0] > 0.44
    # the white noise stays in the predictive
    np.testing.assert_allclose(after.noise_var, before.noise_var)
    assert np.all(after.var >= before.noise_var)


class _FixedGaussianPolicy:
    """A policy whose predictive at inputs Z (n, 1) is N(m(Z), C_s(Z, Z) + diag(w(Z))): a smooth
    part (SE latent + SE-correlated task noise) and white noise, all in closed form."""

    input_dim, output_dim = 1, 1
    input_schema = None
    native_via_points = False  # conditioned by the via-point operator (lfdkit.contracts.Policy)
    predicts_variance = True

    @staticmethod
    def parts(Z):
        z = Z[:, 0]
        d = z[:, None] - z[None, :]
        sd = 0.1 + 0.2 * z
        Cs = 0.05 * np.exp(-0.5 * (d / 0.3) ** 2) + sd[:, None] * sd[None, :] * np.exp(-0.5 * (d / 0.1) ** 2)
        return np.sin(3 * z), Cs, 0.02 + 0.01 * z

    def predict(self, Z, full_cov=False):
        m, Cs, w = self.parts(np.asarray(Z, float))
        cov = Cs + np.diag(w)
        return Prediction(mean=m[:, None], var=np.diag(cov)[:, None], latent_var=np.diag(Cs)[:, None],
                          noise_var=w[:, None], cov=cov[None], latent_cov=Cs[None], white_var=w[:, None])


def test_correlated_noise_is_conditioned_white_noise_is_kept():
    """The smooth part (latent + correlated noise) is conditioned exactly as N(m, C_s) given
    s(x_v) = y_v + e, e ~ N(0, Sigma_v) with Sigma_v from an SE via-point correlation; the white
    part w is added back. Reference: numpy's solve on the closed form."""
    base = _FixedGaussianPolicy()
    xv = np.array([[0.2], [0.7]])
    yv = np.array([[1.0], [-0.5]])
    s2 = np.array([1e-4, 4e-4])
    from lfdkit.uncertainty.correlation import SECorrelation

    ad = ViaPoints(xv, yv, variance=s2, correlation=SECorrelation(0.5)).apply(base)
    xs = np.array([[0.0], [0.2], [0.45], [0.9]])
    p = ad.predict(xs, full_cov=True)
    Z = np.vstack([xs, xv])
    m, Cs, w = base.parts(Z)
    n = len(xs)
    sv = np.sqrt(s2)
    R = sv[:, None] * sv[None, :] * np.exp(-0.5 * ((xv[:, 0][:, None] - xv[:, 0][None, :]) / 0.5) ** 2)
    S_oo = Cs[n:, n:] + R
    gain = np.linalg.solve(S_oo, Cs[n:, :n]).T
    mean = m[:n] + gain @ (yv[:, 0] - m[n:])
    cov_s = Cs[:n, :n] - gain @ Cs[n:, :n]
    np.testing.assert_allclose(p.mean[:, 0], mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p.latent_cov[0], cov_s, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(p.cov[0], cov_s + np.diag(w[:n]), rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(p.white_var[:, 0], w[:n])
    # the query at a via-point is that via-point's random variable: close to y_v, plus white noise
    assert p.mean[1, 0] == pytest.approx(1.0, abs=0.02)
    assert p.var[1, 0] == pytest.approx(w[1], rel=0.1)
    # adapting again keeps the white part apart
    twice = ViaPoints([[0.45]], [[0.0]], variance=1e-6).apply(ad)
    assert twice.predict(xs).white_var[:, 0] == pytest.approx(w[:n])


def test_a_white_only_kernel_can_only_make_a_spike():
    """A White kernel term is white: white_kernel_var finds it inside a sum; on a policy whose
    kernel is white only, a via-point moves nothing beside its own input (what validate warns of)."""
    k = lfdkit.build("kernel", {"type": "sum", "kernels": [{"type": "se", "variance": 2.0},
                                                          {"type": "white", "variance": 0.3}]})
    np.testing.assert_allclose(white_kernel_var(k, np.array([[0.1], [0.1], [0.5]])), 0.3)
    assert not white_kernel_var(lfdkit.build("kernel", {"type": "se"}), np.zeros((2, 1))).any()
    X = np.linspace(0, 1, 11)[:, None]
    pol = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "white", "variance": 1.0}, "noise": 0.01,
                                  "optimize": False, "normalize_y": False}).fit(X, np.zeros((11, 1)))
    ad = ViaPoints([[0.5]], [[1.0]], variance=1e-6).apply(pol)
    out = ad.predict(np.array([[0.4], [0.5], [0.6]])).mean[:, 0]
    assert out[0] == pytest.approx(0.0, abs=1e-9) and out[2] == pytest.approx(0.0, abs=1e-9)


def schema():
    return InputSchema([Variable("phase"), Variable("height"), Variable("side", "categorical", ("left", "right"))])


def test_level_names_are_encoded_with_the_input_schema():
    """Issue 10.5: rows with level names, a mapping, and codes give the same design matrix."""
    sc = schema()
    by_name = encode_inputs(sc, [[1.0, 0.25, "right"], [0.5, 0.1, "left"]], 2)
    np.testing.assert_array_equal(by_name, [[1.0, 0.25, 1.0], [0.5, 0.1, 0.0]])
    mapping = encode_inputs(sc, {"phase": [1.0, 0.5], "height": [0.25, 0.1], "side": ["right", "left"]}, 2)
    np.testing.assert_array_equal(mapping, by_name)
    np.testing.assert_array_equal(encode_inputs(sc, [[1.0, 0.25, 1]], 1), [[1.0, 0.25, 1.0]])
    with pytest.raises(DataError, match=r"via-point 0: input entry 2: .*'rigth' is not one of the levels"):
        encode_inputs(sc, [[1.0, 0.25, "rigth"]], 1)
    with pytest.raises(DataError, match=r"'up' is a name, but input 'height' is real"):
        encode_inputs(sc, [[1.0, "up", "left"]], 1)
    with pytest.raises(DataError, match="has 2 value"):
        encode_inputs(sc, [[1.0, "left"]], 1)
    with pytest.raises(DataError, match="no input schema"):
        encode_inputs(None, [[1.0, 0.25, "right"]], 1)


def test_via_point_with_a_level_name_on_a_policy_with_categorical_input():
    rng = np.random.default_rng(1)
    s = np.tile(np.linspace(0, 1, 12), 2)
    side = np.repeat([0.0, 1.0], 12)
    X = np.column_stack([s, side])
    Y = (np.sin(3 * s) + side)[:, None] + 0.01 * rng.standard_normal((24, 1))
    kernel = {"type": "product", "kernels": [{"type": "se", "lengthscale": 0.3, "active_dims": [0]},
                                             {"type": "compound_symmetry", "levels": 2, "active_dims": [1]}]}
    pol = lfdkit.build("policy", {"type": "gp", "kernel": kernel, "optimize": False}).fit(X, Y)
    pol.input_schema = InputSchema([Variable("phase"), Variable("side", "categorical", ("left", "right"))])
    spec = {"type": "via_points", "variance": 1e-8, "points": [{"input": [0.5, "right"], "output": [3.0]}]}
    op = lfdkit.build("adaptation", spec)
    by_name = op.apply(pol)
    by_code = ViaPoints([[0.5, 1.0]], [[3.0]], variance=1e-8).apply(pol)
    assert op.inputs is None  # the operator itself is not changed by applying it
    q = {"phase": [0.5, 0.5], "side": ["right", "left"]}
    np.testing.assert_allclose(by_name.predict(q).mean, by_code.predict(q).mean, rtol=1e-12)
    assert by_name.predict(q).mean[0, 0] == pytest.approx(3.0, abs=1e-3)
    np.testing.assert_array_equal(by_name.via.inputs, [[0.5, 1.0]])
    assert isinstance(by_name, ViaPointPolicy)
    with pytest.raises(DataError, match="is categorical with levels"):
        ViaPoints([[0.5, 2.0]], [[3.0]]).apply(pol)
