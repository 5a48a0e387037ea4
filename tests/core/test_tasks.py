"""The shipped door task end to end (tasks/door.yaml): learning, online adaptation, TIAGo execution."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

import lfdkit

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_door_task_end_to_end(tmp_path: Path) -> None:
    pytest.importorskip("lfdkit_tiago")
    shutil.copy(REPO / "tasks" / "door.yaml", tmp_path / "door.yaml")
    out = tmp_path / "out"
    report = lfdkit.run(tmp_path / "door.yaml", out=out)
    m = report["metrics"]
    # learning part (issue 4): conditioning on the observed motion cuts the final-third MSPE
    assert m["mspe_ratio"] >= 10
    assert m["mspe_final_adaptive"] < m["mspe_final_prior"]
    # execution (issue 5): both unseen doors open to within 5 degrees, no joint limit violated
    assert abs(m["door_angle_deg"] - m["door_target_deg"]) <= 5
    assert m["door_error_deg_max"] <= 5
    assert m["joint_limit_violations"] == 0
    saved = json.loads((out / "report.json").read_text())
    assert saved["n_holdout"] == 2 and saved["timings_s"]["execute"] > 0
    curves = saved["details"]["online_adaptation"]
    assert len(curves) == 2 and len(curves[0]["mspe_adaptive"]) == 200
    assert any(p.name.startswith("tiago_door_r0.55") for p in out.glob("*.png"))


def test_door_task_file_is_valid_without_a_robot(tmp_path: Path) -> None:
    task = yaml.safe_load((REPO / "tasks" / "door.yaml").read_text())
    task.pop("execute")
    (tmp_path / "door.yaml").write_text(yaml.safe_dump(task))
    assert lfdkit.load_task(tmp_path / "door.yaml").execute is None
