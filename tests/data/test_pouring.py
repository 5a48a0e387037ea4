"""The pouring teacher (lfdkit.data.pouring) and the bundled files of tasks/orientation.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lfdkit.data.formats import read
from lfdkit.data.pouring import GRASP, TASK_TILTS, TILT_AXIS, pour, write_task_files
from lfdkit.errors import DataError
from lfdkit.lie import so3

REPO = Path(__file__).resolve().parents[2]


def _quats(d) -> np.ndarray:  # noqa: ANN001
    return np.stack([d.channels[c] for c in ("qx", "qy", "qz", "qw")], axis=1)


def test_pour_starts_at_the_grasp_and_ends_tilted_by_the_tilt_angle() -> None:
    d = pour(1.5, np.random.default_rng(0), "p", noise=0.0, rot_noise=0.0)
    q = _quats(d)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    r = so3.quat_to_axis_angle(q)
    assert so3.geodesic_distance(r[0], GRASP) < 1e-12  # twist sin(0) = 0
    # at the end the twist is back to 0 and the tilt is complete: R0 exp(1.5 a)
    end = so3.log_map(so3.exp_map(GRASP) @ so3.exp_map(1.5 * TILT_AXIS))
    assert so3.geodesic_distance(r[-1], end) < 1e-9
    assert d.attrs == {"tilt": 1.5} and d.units["qw"] == "1"
    assert d.channels["x"][-1] == pytest.approx(0.15, abs=1e-12)


def test_quaternion_sign_is_continuous() -> None:
    d = pour(2.6, np.random.default_rng(1), "p")
    q = _quats(d)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)


def test_pour_refuses_a_bad_tilt() -> None:
    with pytest.raises(DataError, match="tilt"):
        pour(3.0, np.random.default_rng(0), "p")


def test_bundled_files_are_what_the_generator_writes(tmp_path: Path) -> None:
    written = write_task_files(tmp_path)
    bundled = sorted((REPO / "tasks" / "data" / "orientation").glob("*.csv"))
    assert len(bundled) == len(TASK_TILTS) == 7
    assert [p.name for p in written] == [p.name for p in bundled]
    for new, old in zip(written, bundled):
        a, b = read(new), read(old)
        assert a.name == b.name and a.attrs == b.attrs
        np.testing.assert_array_equal(a.t, b.t)
        for c in b.channels:
            np.testing.assert_array_equal(a.channels[c], b.channels[c])
