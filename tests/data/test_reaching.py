"""The reaching teacher (lfdkit.data.reaching) and the bundled files of tasks/reaching.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfdkit.data.formats import read
from lfdkit.data.reaching import TASK_GOALS, minimum_jerk, reach, reaching_demonstrations, write_task_files
from lfdkit.errors import DataError

REPO = Path(__file__).resolve().parents[2]


def test_minimum_jerk_profile_is_at_rest_at_both_ends() -> None:
    u = np.linspace(0.0, 1.0, 2001)
    s = minimum_jerk(u)
    assert s[0] == 0.0 and s[-1] == 1.0
    v = np.gradient(s, u)
    assert abs(v[0]) < 1e-5 and abs(v[-1]) < 1e-5
    assert s[1000] == pytest.approx(0.5, abs=1e-15)  # symmetric about the middle
    np.testing.assert_allclose(s + s[::-1], 1.0, atol=1e-12)
    # peak speed 15/8 at the middle (closed form of the quintic)
    assert np.argmax(v) == 1000 and v[1000] == pytest.approx(1.875, rel=1e-6)


def test_reach_starts_at_origin_ends_at_goal_and_bends_sideways() -> None:
    d = reach((0.4, 0.1), np.random.default_rng(1), "r", noise=0.0)
    assert d.channels["x"][0] == pytest.approx(0.0, abs=1e-12)
    assert d.channels["x"][-1] == pytest.approx(0.4, abs=1e-12)
    assert d.channels["y"][-1] == pytest.approx(0.1, abs=1e-12)
    # distance from the straight line peaks near the arc height (0.05 m, +-10%)
    p = np.stack([d.channels["x"], d.channels["y"]], axis=1)
    n = np.array([-0.1, 0.4]) / np.hypot(0.4, 0.1)
    assert 0.035 < np.max(np.abs(p @ n)) < 0.065
    assert d.attrs == {"goal_x": 0.4, "goal_y": 0.1}


def test_reach_refuses_a_goal_at_the_start() -> None:
    with pytest.raises(DataError, match="goal"):
        reach((0.0, 0.0), np.random.default_rng(0), "r")


def test_bundled_files_are_what_the_generator_writes(tmp_path: Path) -> None:
    written = write_task_files(tmp_path)
    bundled = sorted((REPO / "tasks" / "data" / "reaching").glob("*.csv"))
    assert [p.name for p in written] == [p.name for p in bundled]
    for new, old in zip(written, bundled):
        a, b = read(new), read(old)
        assert a.name == b.name and a.attrs == b.attrs
        np.testing.assert_array_equal(a.t, b.t)
        for ch in ("x", "y"):
            np.testing.assert_array_equal(a.channels[ch], b.channels[ch])


def test_goals_differ_and_demonstrations_are_seeded() -> None:
    a = reaching_demonstrations(TASK_GOALS, seed=0)
    b = reaching_demonstrations(TASK_GOALS, seed=0)
    assert len({(d.attrs["goal_x"], d.attrs["goal_y"]) for d in a}) == len(TASK_GOALS)
    np.testing.assert_array_equal(a[2].channels["x"], b[2].channels["x"])
