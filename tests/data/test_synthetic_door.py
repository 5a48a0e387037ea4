"""Tests of lfdkit.data.synthetic_door."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lfdkit.data import Dataset
from lfdkit.data.synthetic_door import DoorTeacher, door_pose, minimum_jerk, random_time_warp
from lfdkit.errors import DataError

QUIET = dict(tremor=0.0, tremor_angle=0.0, noise=0.0, noise_angle=0.0, radius_jitter=0.0,
             angle_jitter=0.0)


def test_door_pose_closed_form():
    x, z, th = door_pose(0.5, np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(x, [0, 0.5], atol=1e-15)
    np.testing.assert_allclose(z, [0, 0.5], atol=1e-15)
    np.testing.assert_allclose(th, [0, np.pi / 2])


def test_minimum_jerk_and_warp_are_monotone_maps_of_the_unit_interval():
    u = np.linspace(0, 1, 101)
    m = minimum_jerk(u)
    assert m[0] == 0 and m[-1] == 1 and np.all(np.diff(m) >= 0)
    rng = np.random.default_rng(0)
    uu, w = random_time_warp(rng, 0.6, pause=(0.4, 0.5))
    assert w[0] == 0 and w[-1] == pytest.approx(1) and np.all(np.diff(w) >= 0)
    inside = (uu >= 0.4) & (uu <= 0.5)
    assert np.ptp(w[inside]) == 0.0  # the pause: no progress


def test_noise_free_demo_lies_on_the_door_circle():
    teacher = DoorTeacher(radii=(0.6,), demos_per_radius=3, seed=4, **QUIET)
    for d in teacher.load():
        r = d.attrs["radius"]
        np.testing.assert_allclose(d["x"] ** 2 + (r - d["z"]) ** 2, r**2, rtol=1e-12)
        np.testing.assert_allclose(d["theta"], d["door_angle"])
        assert d["door_angle"][0] == 0 and d["door_angle"][-1] == pytest.approx(teacher.target_angle)
        assert np.all(np.diff(d["door_angle"]) >= 0)


def test_defaults_channels_attrs_and_pauses():
    demos = Dataset(DoorTeacher(seed=0, pause_probability=1.0, demos_per_radius=2).load())
    assert len(demos) == 6 and demos.names[0] == "door-r0.35-0"
    assert demos.channel_names() == ["x", "z", "theta", "door_angle"]
    assert demos.attr_levels("radius") == [0.35, 0.55, 0.75]
    for d in demos:
        assert d.units["x"] == "m" and d.units["theta"] == "rad"
        still = np.diff(d["door_angle"]) == 0
        dt = d.t[1] - d.t[0]
        # the pause (0.5 s) shows as a run of samples where the door stands still
        mid = still[len(still) // 5: -len(still) // 5]
        assert mid.sum() * dt > 0.3
        # tremor + sensor noise: a few mm
        resid = d["x"] - d.attrs["radius"] * np.sin(d["door_angle"])
        assert 0.0005 < np.std(resid - np.mean(resid)) < 0.01


def test_seeds():
    a = DoorTeacher(seed=3).load()
    b = DoorTeacher(seed=3).load()
    c = DoorTeacher(seed=4).load()
    np.testing.assert_array_equal(a[2]["x"], b[2]["x"])
    assert not np.array_equal(a[2]["x"], c[2]["x"])
    # without a seed the task's generator decides
    d = DoorTeacher().load(np.random.default_rng(7))
    e = DoorTeacher().load(np.random.default_rng(7))
    np.testing.assert_array_equal(d[0]["theta"], e[0]["theta"])
    # appending a radius leaves the earlier demonstrations unchanged
    f = DoorTeacher(radii=(0.35, 0.55, 0.75, 0.9), seed=3).load()
    np.testing.assert_array_equal(a[5]["z"], f[5]["z"])


def test_variable_speed_between_demos():
    demos = DoorTeacher(radii=(0.5,), demos_per_radius=5, seed=2, **QUIET).load()
    durations = [d.duration for d in demos]
    assert np.std(durations) > 0.05
    halfway = [np.interp(0.5, d["door_angle"] / d["door_angle"][-1], d.phase) for d in demos]
    assert np.ptp(halfway) > 0.05  # the door is half open at different phases


@pytest.mark.parametrize("kw", [dict(radii=()), dict(radii=(-1.0,)), dict(samples=1),
                                dict(target_angle=4.0), dict(pause_probability=2.0)])
def test_bad_parameters(kw):
    with pytest.raises(DataError):
        DoorTeacher(**kw)


def test_target_angle_default_is_80_degrees():
    assert DoorTeacher().target_angle == pytest.approx(math.radians(80))
