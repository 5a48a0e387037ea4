"""The pybullet_tiago backend passes lfdkit's backend contract suite (lfdkit.testing.check_backend)."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("lfdkit")

from lfdkit.testing import check_backend  # noqa: E402
from lfdkit_tiago.door_task import AnalyticDoorPolicy  # noqa: E402

#: one short door run (one radius, low-resolution frames): the contract, not the door's figures
SHORT = {"type": "pybullet_tiago", "door_radii": [0.5], "duration_s": 2.5, "settle_s": 0.5, "frames": 1,
         "image_size": [64, 48], "target_angle_deg": 60.0}


@pytest.mark.slow
def test_tiago_backend_passes_the_backend_contract(tmp_path: Path) -> None:
    metrics = check_backend(SHORT, tmp_path, policy=AnalyticDoorPolicy(0.6, target_deg=60.0))
    assert abs(metrics["door_angle_deg"] - 60.0) < 5.0


def test_tiago_backend_refuses_a_policy_without_its_outputs(tmp_path: Path) -> None:
    """The point-mass policy of the suite has outputs x, y: the backend names what it lacks."""
    with pytest.raises(ValueError, match="lack z, theta"):
        check_backend(SHORT, tmp_path, outputs=["x", "y"])
