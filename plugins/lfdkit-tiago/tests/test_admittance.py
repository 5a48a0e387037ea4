"""Role-adaptive admittance (thesis (5.25), (5.35)-(5.37)) and its stability check (5.40)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit_tiago.admittance import AdmittanceParams, RoleAdaptiveAdmittance, lyapunov_v2
from lfdkit_tiago.admittance_plot import plot_role_adaptation
from lfdkit_tiago.admittance_stability import (
    alpha_least_conservative,
    check_admittance_stability,
    stability_condition,
)

THESIS_ROBOT = dict(mass=1.0, inertia=0.05, zeta=1.1, k_min=10.0, k_max=500.0, k_min_rot=10.0, k_max_rot=500.0,
                    c1=20.0, c2=0.275, c3=1.5, c4=0.2)


def _run(adm, wrench, seconds, dt=1e-2):
    for _ in range(int(round(seconds / dt))):
        adm.step(dt, wrench)


def test_force_step_makes_it_compliant_and_release_restores_reference():
    p = AdmittanceParams()
    adm = RoleAdaptiveAdmittance(p)
    f = np.array([15.0, 0, 0, 0, 0, 0])
    _run(adm, f, 0.3)
    stiff_deflection = 15.0 / p.k_max
    _run(adm, f, 4.0)
    assert adm.psi == 1.0 and adm.gamma() < 0.01
    # compliant: deflection close to F / k_min, far beyond the stiff F / k_max
    assert abs(adm.e[0] - 15.0 / adm.stiffness()[0]) < 0.02 * 15.0 / p.k_min
    assert adm.e[0] > 20 * stiff_deflection
    _run(adm, np.zeros(6), 60.0)
    assert adm.psi == 0.0
    assert np.all(np.abs(adm.e) < 1e-3) and np.all(np.abs(adm.edot) < 1e-3)


def test_torque_step_rotates_compliantly():
    adm = RoleAdaptiveAdmittance(AdmittanceParams())
    _run(adm, np.array([0, 0, 0, 0, 0, 3.0]), 4.0)
    assert adm.e[5] > 0.5 * 3.0 / AdmittanceParams().k_min_rot


def _v2_trace(p: AdmittanceParams, dt=1e-3, seconds=40.0, e0=0.1):
    """Free response (F = 0) from the compliant role while the stiffness rises."""
    adm = RoleAdaptiveAdmittance(p, psi0=1.0)
    adm.e[0] = e0
    alpha = alpha_least_conservative(p.mass, p.zeta, p.k_min)
    v = []
    for _ in range(int(seconds / dt)):
        k, b = adm.stiffness()[0], adm.damping()[0]
        v.append(lyapunov_v2(adm.e[0], adm.edot[0], p.mass, k, b, alpha))
        adm.step(dt, np.zeros(6))
    return np.array(v)


def test_lyapunov_v2_non_increasing_when_condition_holds():
    p = AdmittanceParams()
    assert stability_condition(p.mass, p.zeta, p.k_min, p.k_max, p.c1, p.c4).holds
    v = _v2_trace(p)
    assert np.all(np.diff(v) <= 1e-12 * v[0])
    assert v[-1] < 1e-6 * v[0]


def test_lyapunov_v2_can_increase_when_condition_is_badly_violated():
    p = AdmittanceParams(k_max=20000.0, c1=40.0, c4=5.0)
    assert not stability_condition(p.mass, p.zeta, p.k_min, p.k_max, p.c1, p.c4).holds
    with pytest.warns(UserWarning, match=r"violates the sufficient stability condition \(5.40\)"):
        v = _v2_trace(p, seconds=3.0)
    assert np.max(np.diff(v)) > 0.0


def test_check_admittance_stability():
    assert check_admittance_stability(AdmittanceParams()) == []
    problems = check_admittance_stability(THESIS_ROBOT)
    assert len(problems) == 2 and all("(5.40)" in s for s in problems)
    # the thesis' robot parameters do pass the tighter profile test
    assert check_admittance_stability(THESIS_ROBOT, condition="profile") == []
    bad = dict(THESIS_ROBOT, zeta=0.5, c2=1.5, k_min=-1.0)
    text = " ".join(check_admittance_stability(bad))
    assert "zeta" in text and "c2" in text and "k_min" in text


def test_plot_like_fig_5_11(tmp_path):
    out = plot_role_adaptation(tmp_path / "fig_5_11.png")
    assert out.exists() and out.stat().st_size > 10_000


def test_python_api_checks_stability_strict_error_warning_otherwise():
    """docs/admittance-stability.md: strict -> error, else a warning; it used to run unchecked."""
    import warnings as _w

    bad = AdmittanceParams(k_max=20000.0, c1=40.0, c4=5.0)
    with pytest.raises(ValueError, match=r"5\.40"):
        RoleAdaptiveAdmittance(bad, strict=True)
    with pytest.warns(UserWarning, match=r"5\.40"):
        RoleAdaptiveAdmittance(bad)
    with _w.catch_warnings():
        _w.simplefilter("error")
        RoleAdaptiveAdmittance(AdmittanceParams(), strict=True)


@pytest.mark.parametrize("bad", [dict(mass=-1.0), dict(mass=0.0), dict(zeta=float("nan")), dict(k_max=5.0),
                                 dict(c2=2.0), dict(f_thresh=float("inf"))])
def test_invalid_admittance_params_are_errors(bad):
    """Negative/zero masses gave NaN set-points (sqrt of a negative), silently."""
    with pytest.raises(ValueError, match="AdmittanceParams"):
        AdmittanceParams(**bad)
