"""Variance-scheduled leader stiffness: the map, its stability check at validation, a short door run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfdkit_tiago.admittance_stability import stability_condition
from lfdkit_tiago.door import DoorParams
from lfdkit_tiago.door_task import DOOR_ADMITTANCE, AnalyticDoorPolicy, DoorRunConfig, run_door
from lfdkit_tiago.spec import TiagoBackendSpec
from lfdkit_tiago.stiffness_schedule import (
    StiffnessSchedule,
    StiffnessScheduleParams,
    schedule_condition,
    stiffness_from_variance,
    variance_groups,
)

ROOT = Path(__file__).resolve().parents[3]


def test_stiffness_map_is_monotone_with_its_endpoints():
    v = np.logspace(-8, -2, 200)
    k = stiffness_from_variance(v, 200.0, 600.0)
    assert np.all(np.diff(k) <= 1e-12) and np.any(np.diff(k) < 0)
    assert k[0] == pytest.approx(600.0) and k[-1] == pytest.approx(200.0)
    # linear in log variance: the geometric middle maps to the middle of the range
    assert stiffness_from_variance(np.array([1e-8, 1e-5, 1e-2]), 200.0, 600.0)[1] == pytest.approx(400.0)
    # given endpoints clip: below var_lo stiff, above var_hi compliant
    k2 = stiffness_from_variance(np.array([1e-9, 1e-6, 1e-3]), 100.0, 500.0, var_lo=1e-8, var_hi=1e-4)
    assert k2[0] == 500.0 and k2[2] == 100.0 and k2[1] == pytest.approx(300.0)
    # a constant variance: the constant (leader) stiffness everywhere
    assert np.all(stiffness_from_variance(np.full(5, 3e-4), 200.0, 600.0) == 600.0)


def test_variance_groups_and_rise_rate_limit():
    s = np.linspace(0.0, 1.0, 11)
    var = np.stack([np.full(11, 1e-4), np.full(11, 1e-4), np.full(11, 1e-3)], axis=1)
    var[:5, 0] = 1e-2  # x uncertain in the first half: compliant there, then stiff
    vt, vr = variance_groups(var)
    assert np.allclose(vt, var[:, 0] + var[:, 1]) and np.allclose(vr, var[:, 2])
    sch = StiffnessSchedule(s, var, StiffnessScheduleParams(k_min=200, k_max=600, rate=40, rate_rot=4))
    assert sch.step(0.0, 0.01)[0] == pytest.approx(200.0)
    k = [sch.step(si, 0.01)[0] for si in np.linspace(0.5, 1.0, 300)]
    assert np.all(np.diff(k) <= 40 * 0.01 + 1e-9)  # rises limited to rate * dt
    assert k[-1] == pytest.approx(200.0 + 40 * 0.01 * 300)
    sch2 = StiffnessSchedule(s, var[::-1], StiffnessScheduleParams(k_min=200, k_max=600))
    assert sch2.step(0.0, 0.01)[0] == 600.0 and sch2.step(1.0, 0.01)[0] == pytest.approx(200.0)  # falls at once
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        variance_groups(np.ones((4, 2)))


def test_schedule_condition_is_540_plus_the_rate():
    a = DOOR_ADMITTANCE
    r = stability_condition(a.mass, a.zeta, a.k_min, a.k_max, a.c1, a.c4)
    lhs, rhs, holds = schedule_condition(a.mass, a.zeta, a.k_min, a.k_max, a.c1, a.c4, 0.0)
    assert (lhs, rhs, holds) == pytest.approx((r.lhs, r.rhs, r.holds))
    margin = rhs - lhs
    assert schedule_condition(a.mass, a.zeta, a.k_min, a.k_max, a.c1, a.c4, 0.9 * margin)[2]
    assert not schedule_condition(a.mass, a.zeta, a.k_min, a.k_max, a.c1, a.c4, 1.1 * margin)[2]


def test_constant_mode_is_the_default_and_builds_no_schedule():
    spec = TiagoBackendSpec()
    assert spec.stiffness.mode == "constant"
    cfgs = spec.build().run_configs(80.0)
    assert all(c.stiffness is None for c in cfgs)
    assert DoorRunConfig().stiffness is None
    v = TiagoBackendSpec(stiffness={"mode": "variance", "k_min": 150}).build().run_configs(80.0)[0]
    assert v.stiffness == StiffnessScheduleParams(k_min=150.0)


def test_spec_refuses_an_unstable_or_inverted_schedule():
    with pytest.raises(ValueError, match=r"\(5.40\) with its rise rate"):
        TiagoBackendSpec(stiffness={"mode": "variance", "rate": 100.0})
    with pytest.raises(ValueError, match=r"rotational.*\(5.40\)"):
        TiagoBackendSpec(stiffness={"mode": "variance", "k_max_rot": 80.0})
    with pytest.raises(ValueError, match="follower stiffness"):
        TiagoBackendSpec(stiffness={"mode": "variance", "k_min": 30.0})
    with pytest.raises(ValueError, match="k_max .* must be >= k_min"):
        TiagoBackendSpec(stiffness={"mode": "variance", "k_min": 500.0, "k_max": 400.0})
    TiagoBackendSpec(stiffness={"mode": "constant", "rate": 100.0})  # not used: not checked


def test_validate_names_the_stiffness_setting(tmp_path):
    text = (ROOT / "tasks" / "door-stiffness.yaml").read_text()
    assert "    rate: 40 " in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("    rate: 40 ", "    rate: 90 "))
    line = 1 + text.splitlines().index(next(ln for ln in text.splitlines() if ln.startswith("  stiffness:")))
    out = subprocess.run([sys.executable, "-m", "lfdkit", "validate", str(bad)], capture_output=True, text=True)
    assert out.returncode != 0
    msg = (out.stdout + out.stderr).strip()
    assert len(msg.splitlines()) == 1 and "Traceback" not in msg
    # located at the stiffness block (its key, or its first setting on the next line)
    assert msg.startswith((f"{bad}:{line}:", f"{bad}:{line + 1}:")) and "execute.stiffness" in msg and "(5.40)" in msg


class _BandPolicy(AnalyticDoorPolicy):
    """The analytic door policy with a positional variance that grows along the phase."""

    def predict(self, Xs):
        r = super().predict(Xs)
        s = np.clip(np.asarray(Xs, float).reshape(-1), 0.0, 1.0)
        r.var = np.stack([1e-6 * np.exp(8 * s), 1e-6 * np.exp(8 * s), np.full_like(s, 1e-4)], axis=1)
        return r


@pytest.mark.slow
def test_short_door_run_follows_the_schedule():
    params = StiffnessScheduleParams(k_min=200.0, k_max=600.0, k_min_rot=20.0, k_max_rot=60.0)
    cfg = DoorRunConfig(door=DoorParams(radius=0.55), duration=3.0, settle=0.5, frames=0, stiffness=params)
    res = run_door(_BandPolicy(0.55), cfg)
    assert abs(res.door_angle_deg - 80.0) < 5.0 and res.joint_limit_violations == 0
    sch = res.schedule
    assert sch is not None and sch.k_trans[0] == pytest.approx(600.0) and sch.k_trans[-1] == pytest.approx(200.0)
    # k(t) never exceeds the scheduled leader stiffness, nor the follower's floor
    lead = np.array([np.interp(s, sch.s, sch.k_trans) for s in res.phase])
    assert np.all(res.stiffness_n_m <= lead + 1e-6) and np.all(res.stiffness_n_m >= DOOR_ADMITTANCE.k_min - 1e-9)
    assert res.stiffness_n_m[len(res.phase) // 2] < 600.0 - 1.0  # compliant as the variance grows
    assert res.force_integral_n_s > 0.0
