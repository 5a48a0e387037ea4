"""The runtime backend: execute(policy, context) with a mapping context, files and metrics."""

from __future__ import annotations

import pytest

pytest.importorskip("lfdkit")

from lfdkit_tiago.door_task import AnalyticDoorPolicy  # noqa: E402
from lfdkit_tiago.spec import TiagoBackendSpec  # noqa: E402


class _Progress:
    def __init__(self):
        self.notes = []

    def note(self, text):
        self.notes.append(text)


def test_execute_opens_the_door_and_writes_frames(tmp_path):
    spec = TiagoBackendSpec(door_radii=[0.5], duration_s=2.5, settle_s=0.5, frames=1, image_size=(64, 48),
                            target_angle_deg=60.0)
    artifacts: list[str] = []
    prog = _Progress()
    metrics = spec.build().execute(AnalyticDoorPolicy(0.6, target_deg=60.0),
                                   {"out_dir": tmp_path, "artifacts": artifacts, "progress": prog})
    assert abs(metrics["door_angle_deg"] - 60.0) < 5.0 and metrics["door_target_deg"] == 60.0
    assert metrics["joint_limit_violations"] == 0
    for key in ("ee_tracking_rmse_m", "peak_force_n", "wbc_tick_median_ms", "wbc_tick_p95_ms"):
        assert metrics[key] >= 0.0
    assert "tiago_door_angle.png" in artifacts and "tiago_admittance.png" in artifacts
    assert all((tmp_path / a).exists() for a in artifacts)
    assert prog.notes
