"""Human-to-TIAGo teleoperation in PyBullet (lfdkit_xsens.teleop, teleop_report, teleop_spec)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("lfdkit_tiago")

from lfdkit_tiago.admittance import AdmittanceParams  # noqa: E402

from lfdkit_xsens.motion import spiral, walk  # noqa: E402
from lfdkit_xsens.recording import Motion  # noqa: E402
from lfdkit_xsens.teleop import MotionSampler, Push, TeleopConfig, run_teleop  # noqa: E402
from lfdkit_xsens.teleop_report import animate_run, plot_run, teleop_metrics  # noqa: E402
from lfdkit_xsens.teleop_spec import TeleopSpec  # noqa: E402

#: thesis values but a faster return (c4 = 1 /s) so that a short test sees it
FAST_RETURN = AdmittanceParams(mass=2.0, inertia=0.2, zeta=1.1, k_min=10.0, k_max=500.0, k_min_rot=2.0,
                               k_max_rot=50.0, c1=20.0, c2=0.275, c3=1.5, c4=1.0)


@pytest.fixture(scope="module")
def spiral_run():
    cfg = TeleopConfig(realtime=False, push=Push(1.0, 0.8, (0.0, 20.0, 0.0)), admittance=FAST_RETURN)
    log, corr = run_teleop(spiral(duration=4.0, rate=60.0), cfg)
    return log.arrays(), cfg


@pytest.fixture(scope="module")
def walk_run():
    log, _ = run_teleop(walk(duration=12.0, rate=30.0), TeleopConfig(realtime=False))
    return log.arrays()


def test_spiral_is_tracked_with_the_human_elbow_angle(spiral_run):
    a, cfg = spiral_run
    m = teleop_metrics(a, 0.01, 10.0, 500.0, (1.0, 0.8))
    assert m["ticks"] == 401
    assert m["ee_tracking_median_m"] < 0.03, m
    assert m["phi_rmse_deg"] < 10.0 and m["phi_correlation"] > 0.7, m
    # the first tick is the calibration pose: the map reproduces it
    assert np.linalg.norm(a["ee"][0] - a["ee_ref"][0]) < 0.01


def test_push_switches_the_stiffness_and_it_returns(spiral_run):
    a, _ = spiral_run
    m = teleop_metrics(a, 0.01, 10.0, 500.0, (1.0, 0.8))
    assert m["push_stiffness_before"] > 490
    assert m["push_stiffness_min"] < 60 and m["push_switch_s"] < 0.5, m
    assert m["push_return_s"] < 2.5, m
    assert m["push_ee_displacement_max_m"] > 0.03  # it yielded
    assert m["push_force_max_n"] > 10


def test_walk_is_followed_by_the_base(walk_run):
    m = teleop_metrics(walk_run, 0.01, 10.0, 500.0)
    assert m["base_path_length_m"] > 4.0
    # Algorithm 3 is a proportional law: at 0.8 m/s with sigma = 3 /s the steady lag is 0.27 m
    assert m["base_position_rmse_m"] < 0.8 / 3.0 and m["base_position_final_m"] < 0.15, m
    assert m["base_yaw_rmse_deg"] < 15.0, m


def test_plots_and_animation_are_written(spiral_run, tmp_path):
    a, _ = spiral_run
    made = plot_run(a, tmp_path, "s", (1.0, 0.8))
    gif = animate_run(a, tmp_path / "s.gif")
    assert len(made) == 5 and all(p.stat().st_size > 1000 for p in made)
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def test_metrics_on_a_hand_made_log():
    T = 200
    t = np.arange(T) * 0.01
    k = np.full(T, 500.0)
    k[100:150] = 10.0  # soft from the push start (t = 1.0) to t = 1.5
    push = (t >= 1.0) & (t < 1.3)
    a = {"t": t, "tick_ms": np.r_[np.full(T - 3, 2.0), 12.0, 15.0, 30.0], "control_ms": np.full(T, 1.0),
         "late": np.r_[np.zeros(T - 2, bool), True, True], "tick_cpu_ms": np.full(T, 1.5), "ee": np.zeros((T, 3)), "ee_ref": np.zeros((T, 3)),
         "phi_robot": np.full(T, 1.0), "phi_human": np.full(T, 1.0) + np.linspace(0, 0.1, T),
         "base": np.zeros((T, 3)), "base_ref": np.c_[np.full(T, 0.3), np.zeros((T, 2))],
         "stiffness": k, "psi": np.zeros(T), "force": np.where(push, 20.0, 0.0), "pushing": push}
    a["ee"][:, 0] = 0.01
    m = teleop_metrics(a, 0.01, 10.0, 500.0, (1.0, 0.3))
    assert m["missed_deadlines"] == 2 and m["ticks_over_period"] == 3 and m["tick_max_ms"] == 30.0
    assert m["tick_cpu_p99_ms"] == 1.5
    assert m["ee_tracking_rmse_m"] == pytest.approx(0.01) and m["ee_tracking_rmse_all_ticks_m"] == pytest.approx(0.01)
    assert m["free_tick_fraction"] == pytest.approx(1 - 0.5 / 2.0)  # push and soft ticks left out
    assert m["base_position_rmse_m"] == pytest.approx(0.3)
    assert m["push_switch_s"] == pytest.approx(0.0) and m["push_return_s"] == pytest.approx(0.2)
    assert m["push_stiffness_min"] == 10.0


def test_motion_sampler_interpolates():
    q = np.zeros((2, 23, 4))
    q[:, :, 0] = 1.0
    q[1] *= -1  # the same rotation with the other sign
    m = Motion(t=np.array([0.0, 1.0]), positions=np.stack([np.zeros((23, 3)), np.ones((23, 3))]), quaternions=q)
    pos, qq = MotionSampler(m)(0.25)
    assert np.allclose(pos, 0.25) and np.allclose(np.abs(qq[:, 0]), 1.0)


def test_spec_needs_one_source_and_unique_runs():
    TeleopSpec.model_validate({"type": "teleop", "motions": [{"generate": "spiral"}, {"generate": "walk"}]})
    with pytest.raises(Exception, match="exactly one"):
        TeleopSpec.model_validate({"type": "teleop", "motions": [{"generate": "spiral", "recording": "/a.mvnx"}]})
    with pytest.raises(Exception, match="same name"):
        TeleopSpec.model_validate({"type": "teleop", "motions": [{"generate": "spiral"}, {"generate": "spiral"}]})


def test_generated_interface_passes_the_contract(tmp_path):
    from lfdkit.testing import check_interface

    demos = check_interface({"type": "xsens_generated", "motions": ["spiral"], "heights_m": [1.6, 1.8],
                             "duration_s": 1.0, "rate_hz": 20.0, "segments": ["right_hand"]}, base_dir=tmp_path)
    assert [d.name for d in demos] == ["spiral-160", "spiral-180"]
    assert demos[0].attrs["height_m"] == 1.6 and "right_hand_y" in demos[0].channels
