"""Derivative GP policy: fit on positions and velocities, predict both, phase scaling, save/load."""

import json

import numpy as np
import pytest

import lfdkit
from lfdkit.gp.kernels import SE
from lfdkit.persist import load_policy
from lfdkit.policies.derivative import DerivativeGPPolicy
from lfdkit.policies.gp import GPPolicy

# one demonstration of duration T = 2 s: positions (mm) and velocities (mm/s), as LASA ships them
T = 2.0
t = np.linspace(0.0, T, 41)
s = t / T  # phase input
pos = np.c_[30 * np.sin(np.pi * s), 10 * np.cos(2 * np.pi * s) + 5]
vel_t = np.c_[30 * np.pi / T * np.cos(np.pi * s), -20 * np.pi / T * np.sin(2 * np.pi * s)]  # d/dt, mm/s
vel_s = T * vel_t  # d/ds = T d/dt, mm per unit phase
ss = np.linspace(0, 1, 23)[:, None]

SPEC = {"type": "gp_derivative", "kernel": {"type": "se", "lengthscale": 0.3}, "restarts": 0}


def test_positions_and_velocities_fit_and_predict_both():
    pol = lfdkit.build("policy", SPEC)
    assert isinstance(pol, DerivativeGPPolicy)
    pol.fit(s[::8, None], pos[::8], dY=vel_s[::2], dX=s[::2, None])
    assert pol.fit_info["N"] == 6 and pol.fit_info["N_derivative"] == 21
    p, d = pol.predict(ss), pol.predict_derivative(ss)
    assert p.mean.shape == d.mean.shape == d.var.shape == (23, 2)
    truth = np.c_[30 * np.sin(np.pi * ss[:, 0]), 10 * np.cos(2 * np.pi * ss[:, 0]) + 5]
    dtruth = T * np.c_[30 * np.pi / T * np.cos(np.pi * ss[:, 0]), -20 * np.pi / T * np.sin(2 * np.pi * ss[:, 0])]
    assert np.abs(p.mean - truth).max() < 0.5  # mm
    assert np.abs(d.mean - dtruth).max() < 2.0  # mm per unit phase
    assert np.abs(d.mean / T - dtruth / T).max() < 1.0  # back to mm/s by dividing by T
    assert np.all(d.var > 0) and np.all(d.latent_var <= d.var)
    # values only, 6 points: far worse
    ref = GPPolicy(SE(0.3), restarts=0).fit(s[::8, None], pos[::8])
    assert np.abs(ref.predict(ss).mean - truth).max() > 5 * np.abs(p.mean - truth).max()
    json.dumps(pol.fit_info)


def test_derivative_prediction_is_derivative_of_the_mean_in_original_units():
    pol = DerivativeGPPolicy(SE(0.3, 1.0), optimize=False).fit(s[::4, None], pos[::4], dY=vel_s[::5], dX=s[::5, None])
    h = 1e-5
    fd = (pol.predict(ss + h).mean - pol.predict(ss - h).mean) / (2 * h)
    np.testing.assert_allclose(pol.predict_derivative(ss).mean, fd, rtol=1e-6, atol=1e-4)
    # derivative observations reduce the derivative variance
    plain = DerivativeGPPolicy(SE(0.3, 1.0), optimize=False).fit(s[::4, None], pos[::4])
    assert np.all(pol.predict_derivative(ss).latent_var <= plain.predict_derivative(ss).latent_var + 1e-9)
    assert pol.predict_derivative(ss).latent_var.mean() < 0.5 * plain.predict_derivative(ss).latent_var.mean()


def test_derivative_dim_selects_the_input_column():
    X = np.c_[s, np.full_like(s, 3.0)]  # phase plus a constant task parameter
    pol = DerivativeGPPolicy(SE([0.3, 1.0]), derivative_dim=0, optimize=False).fit(X[::4], pos[::4], dY=vel_s[::4])
    other = pol.predict_derivative(X[::4], dim=1)
    assert other.mean.shape == (11, 2) and np.all(other.noise_var == 0)
    assert np.all(pol.predict_derivative(X[::4]).noise_var > 0)
    with pytest.raises(ValueError, match="derivative_dim"):
        DerivativeGPPolicy(SE(), derivative_dim=2).fit(X, pos)
    with pytest.raises(ValueError, match="dX given without dY"):
        DerivativeGPPolicy(SE()).fit(X, pos, dX=X)
    with pytest.raises(ValueError, match="columns"):
        DerivativeGPPolicy(SE()).fit(X, pos, dY=vel_s[:, :1])


def test_save_load_roundtrip_identical(tmp_path):
    pol = lfdkit.build("policy", dict(SPEC, maxiter=20)).fit(
        s[::4, None], pos[::4], dY=vel_s[::3], dX=s[::3, None], noise_var=np.full((11, 1), 1e-3)
    )
    pol.save(tmp_path / "p")
    back = load_policy(tmp_path / "p")
    assert isinstance(back, DerivativeGPPolicy) and DerivativeGPPolicy.load(tmp_path / "p").output_dim == 2
    for fn in ("predict", "predict_derivative"):
        a, b = getattr(pol, fn)(ss, full_cov=True), getattr(back, fn)(ss, full_cov=True)
        for field in ("mean", "var", "cov"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    meta = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert meta["policy"]["type"] == "gp_derivative" and meta["shapes"]["N_derivative"] == 14
    # values only also round-trips
    v = DerivativeGPPolicy(SE(0.3), optimize=False).fit(s[:, None], pos)
    v.save(tmp_path / "v")
    np.testing.assert_array_equal(load_policy(tmp_path / "v").predict_derivative(ss).mean, v.predict_derivative(ss).mean)


def test_missing_derivatives_dim_override_and_mapping_inputs():
    from lfdkit.inputs import InputSchema, Variable

    X = np.c_[np.full_like(s, 3.0), s]  # the phase is column 1 here
    dY = vel_s.copy()
    dY[:, 1] = np.nan  # output 1 has no derivative channel
    pol = DerivativeGPPolicy(SE([1.0, 0.3]), optimize=False).fit(X[::8], pos[::8], dY=dY[::2], dX=X[::2], derivative_dim=1)
    assert pol.derivative_dim == 1 and pol.to_spec()["derivative_dim"] == 1
    assert pol.gps[0].X.shape[0] == 6 + 21 and pol.gps[1].X.shape[0] == 6
    pol.input_schema = InputSchema([Variable("size"), Variable("phase")])
    a = pol.predict_derivative({"size": 3.0, "phase": ss[:, 0]})
    np.testing.assert_array_equal(a.mean, pol.predict_derivative(np.c_[np.full(23, 3.0), ss]).mean)
    assert a.latent_var[:, 0].mean() < a.latent_var[:, 1].mean()


def test_warm_start_avoids_the_all_noise_optimum_on_unaligned_lasa():
    """Velocities of 6 unaligned LASA demonstrations pooled at each phase spread widely; from the
    default start alone L-BFGS-B ended in the all-noise optimum (lengthscale at its upper bound);
    the extra start from the values-only fit must give a sensible fit."""
    from lfdkit.data.lasa import load_lasa
    from lfdkit.gp.derivatives import time_to_input_derivative
    from lfdkit.gp.kernels import Matern

    data = load_lasa(["GShape"], subsample=50)[:6]
    X, Y = data.design(["phase"], ["x"])
    dY = np.concatenate([time_to_input_derivative(d["dx"], d.t, d.phase) for d in data])[:, None]
    fits = {ws: DerivativeGPPolicy(Matern(2.5, 0.2), restarts=1, warm_start=ws).fit(X[::5], Y[::5], dY=dY, dX=X)
            for ws in (False, True)}
    cold, warm = (fits[w].fit_info["outputs"][0] for w in (False, True))
    # measured with the optimiser of this commit: cold lengthscale 1e5 (its bound), LML -437.6 vs -252.0
    assert warm["lml"] >= cold["lml"] - 1e-6 and "warm_start" in warm
    assert 0.1 < warm["kernel"]["lengthscale"] < 1.0


def test_anova_over_phase_and_a_categorical_input():
    """Letters-like inputs (phase, category code): ANOVA (6.75) of SE(phase) and compound symmetry."""
    spec = {"type": "gp_derivative", "optimize": False, "kernel": {"type": "anova", "kernels": [
        {"type": "se", "lengthscale": 0.3, "active_dims": [0]},
        {"type": "compound_symmetry", "levels": 2, "active_dims": [1]}]}}
    Xc = np.r_[np.c_[s, np.zeros_like(s)], np.c_[s, np.ones_like(s)]]
    Yc = np.r_[pos, 0.5 * pos]
    dYc = np.r_[vel_s, 0.5 * vel_s]
    pol = lfdkit.build("policy", spec).fit(Xc[::8], Yc[::8], dY=dYc[::2], dX=Xc[::2])
    Xq = np.c_[ss, np.ones_like(ss)]
    h = 1e-5
    fd = (pol.predict(Xq + [h, 0]).mean - pol.predict(Xq - [h, 0]).mean) / (2 * h)
    np.testing.assert_allclose(pol.predict_derivative(Xq).mean, fd, rtol=1e-6, atol=1e-3)
    truth = 0.5 * np.c_[30 * np.sin(np.pi * ss[:, 0]), 10 * np.cos(2 * np.pi * ss[:, 0]) + 5]
    assert np.abs(pol.predict(Xq).mean - truth).max() < 1.0


def test_joint_value_and_derivative_prediction():
    pol = DerivativeGPPolicy(SE(0.3, 1.0), optimize=False).fit(s[::4, None], pos[::4], dY=vel_s[::5], dX=s[::5, None])
    j = pol.predict_with_derivative(ss)
    p, d = pol.predict(ss), pol.predict_derivative(ss)
    np.testing.assert_allclose(j["mean"], p.mean, rtol=1e-12)
    np.testing.assert_allclose(j["derivative_mean"], d.mean, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(j["cov"][:, :, 0, 0], p.latent_var, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(j["cov"][:, :, 1, 1], d.latent_var, rtol=1e-9, atol=1e-10)
    assert np.all(j["cov"][:, :, 0, 1] ** 2 <= j["cov"][:, :, 0, 0] * j["cov"][:, :, 1, 1] + 1e-12)



@pytest.mark.parametrize("kernel,why", [
    ({"type": "matern", "nu": 1.5}, r"kernel \(matern\): Matérn nu = 1.5 is differentiable only once"),
    ({"type": "matern", "nu": 0.5}, r"kernel \(matern\): Matérn nu = 0.5 is not mean-square differentiable"),
    ({"type": "periodic"}, r"kernel \(periodic\) has no derivative rule"),
    ({"type": "white"}, r"kernel \(white\) has no derivative rule"),
    ({"type": "product", "kernels": [{"type": "se"}, {"type": "periodic", "active_dims": [0]}]},
     r"kernel.kernels\[1\] \(periodic\) has no derivative rule"),
])
def test_kernel_without_derivatives_is_a_spec_error_when_built(kernel, why):
    """Refused when the policy is built with its derivative column (before any data), naming the kernel
    and what has derivatives; without ``derivative_dim`` the column is checked at fit (and by
    ``lfdkit validate`` against the task's ``derivatives.wrt``)."""
    from lfdkit.errors import SpecError

    with pytest.raises(SpecError, match=r"^gp_derivative policy setting 'kernel': derivatives with respect to input "
                       r"column 0 \(derivative_dim\) need a kernel with derivatives on that column, but " + why) as err:
        lfdkit.build("policy", {"type": "gp_derivative", "kernel": kernel, "derivative_dim": 0})
    assert "Kernels with derivatives: constant, linear, matern (nu = 2.5 only), rq, se, and anova/product/sum" in str(err.value)


def test_kernel_check_follows_active_dims_and_the_fitted_column():
    from lfdkit.errors import SpecError

    spec = {"type": "gp_derivative", "optimize": False, "kernel": {"type": "product", "kernels": [
        {"type": "se", "lengthscale": 0.3, "active_dims": [0]}, {"type": "periodic", "active_dims": [1]}]}}
    pol = lfdkit.build("policy", spec)  # the periodic factor does not see column 0
    Xc = np.c_[s, np.cos(s)]
    pol.fit(Xc[::8], pos[::8], dY=vel_s[::4], dX=Xc[::4])
    assert pol.predict_derivative(Xc[:3]).mean.shape == (3, 2)
    with pytest.raises(SpecError, match=r"input column 1 .*kernel.kernels\[1\] \(periodic\) has no derivative rule"):
        lfdkit.build("policy", spec).fit(Xc[::8], pos[::8], dY=vel_s[::4], dX=Xc[::4], derivative_dim=1)
    with pytest.raises(SpecError, match=r"input column 1"):
        lfdkit.build("policy", dict(spec, derivative_dim=1))


def test_input_not_increasing_is_a_data_error_naming_demonstration_and_input():
    from lfdkit.errors import DataError
    from lfdkit.gp.derivatives import time_to_input_derivative

    u = np.r_[s[:20], s[19:-1]]  # holds at sample 19-20
    with pytest.raises(DataError, match=r"^derivatives: input 'phase' must be strictly increasing along "
                       r"demonstration 'demo 3' .* at samples 19-20"):
        time_to_input_derivative(vel_t, t, u, demonstration="demo 3", input_name="phase")
    with pytest.raises(ValueError, match="the input u must be strictly increasing along the demonstration"):
        time_to_input_derivative(vel_t, t, u[::-1])  # still a ValueError for callers that catch one
