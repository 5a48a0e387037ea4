"""Recordings as demonstrations and the unit rule (lfdkit_xsens.recording)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.plugin import DataError, Demonstration, read_npz, write_npz
from lfdkit_xsens.motion import HumanModel, pose
from lfdkit_xsens.recording import UNIT_THRESHOLD, Motion, detect_unit, from_demonstration, to_demonstration


def test_detect_unit_from_the_body_extent():
    for height in (0.6, 1.75, 2.3):
        p, _ = pose(HumanModel(height), np.array([3.0, -2.0, 0.53 * height]), 1.0)
        assert detect_unit(p) == "m"
        assert detect_unit(p * 100) == "cm"
    assert detect_unit(np.zeros((23, 3))) is None
    assert detect_unit(np.array([[0, 0, 0]] * 22 + [[UNIT_THRESHOLD, 0, 0]])) == "cm"
    assert detect_unit(np.array([[0, 0, 0]] * 22 + [[UNIT_THRESHOLD * 0.99, 0, 0]])) == "m"


def test_demonstration_round_trip_through_npz(tmp_path):
    rng = np.random.default_rng(0)
    q = rng.normal(size=(5, 23, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    m = Motion(t=np.arange(5) * 0.01, positions=rng.normal(size=(5, 23, 3)), quaternions=q)
    demo = to_demonstration(m, "rec", {"source": "test"})
    assert len(demo.channels) == 23 * 7
    assert demo.units["right_hand_x"] == "m" and demo.units["pelvis_qw"] == "1"
    back = from_demonstration(read_npz(write_npz(demo, tmp_path / "r.npz")))
    assert np.array_equal(back.positions, m.positions) and np.array_equal(back.quaternions, m.quaternions)


def test_a_demonstration_without_xsens_channels_is_refused():
    demo = Demonstration(name="d", t=np.arange(3.0), channels={"x": np.zeros(3)})
    with pytest.raises(DataError, match="no channel 'pelvis_x'"):
        from_demonstration(demo)


def test_motion_checks_shapes():
    with pytest.raises(DataError, match="expected"):
        Motion(t=np.zeros(3), positions=np.zeros((3, 22, 3)), quaternions=np.zeros((3, 23, 4)))
