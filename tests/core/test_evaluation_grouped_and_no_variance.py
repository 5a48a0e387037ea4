"""leave_one_out's ``within`` option (leave one out inside each group) and metrics that need a
variance being left out, with a note, for a policy that predicts none (lfdkit.evaluation)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import lfdkit
import lfdkit.evaluation as evaluation
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import DataError, SpecError

TASK = """\
name: groups
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs:
  - {name: phase}
outputs: [y]
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.2, variance: 1.0}
  noise: 0.001
  optimize: false
evaluate:
  protocol: leave_one_out
  options: {within: shape}
  metrics: [rmse, nlpd, coverage95]
report: {plots: false}
"""


@pytest.fixture
def grouped_task(tmp_path: Path) -> Path:
    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for shape, f in (("sin", np.sin), ("cos", np.cos)):
        for k in range(3):
            t = np.linspace(0, 1, 30)
            y = f(2 * np.pi * t) + 0.01 * rng.standard_normal(30)
            write_npz(Demonstration(name=f"{shape}{k}", t=t, channels={"y": y}, attrs={"shape": shape}),
                      folder / f"{shape}{k}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def _record_trains(monkeypatch) -> dict[str, list[str]]:
    seen: dict[str, list[str]] = {}
    real = evaluation.fit_and_score

    def spy(job):
        seen[job.test.names[0]] = sorted(job.train.names)
        return real(job)

    monkeypatch.setattr(evaluation, "fit_and_score", spy)
    return seen


def test_within_trains_each_fold_on_its_own_group_only(grouped_task: Path, tmp_path: Path, monkeypatch) -> None:
    seen = _record_trains(monkeypatch)
    report = lfdkit.run(grouped_task, out=tmp_path / "out")
    assert seen == {f"{s}{k}": sorted(f"{s}{j}" for j in range(3) if j != k) for s in ("sin", "cos") for k in range(3)}
    assert len(report["metrics"]["rmse_per_fold"]) == 6
    # each group is learnt alone: the fit is good (all demonstrations of both shapes would mix them)
    assert report["metrics"]["rmse"] < 0.05


def test_without_within_every_other_demonstration_is_learnt(grouped_task: Path, tmp_path: Path,
                                                            monkeypatch) -> None:
    grouped_task.write_text(TASK.replace("  options: {within: shape}\n", ""))
    seen = _record_trains(monkeypatch)
    lfdkit.run(grouped_task, out=tmp_path / "out")
    assert all(len(train) == 5 for train in seen.values())


def test_within_a_missing_attribute_or_a_lone_demonstration_is_one_line(grouped_task: Path, tmp_path: Path) -> None:
    grouped_task.write_text(TASK.replace("within: shape", "within: colour"))
    with pytest.raises(DataError, match="evaluate.stratify|attribute 'colour'"):
        lfdkit.run(grouped_task, out=tmp_path / "a")
    (tmp_path / "demos" / "cos1.npz").unlink()
    (tmp_path / "demos" / "cos2.npz").unlink()
    grouped_task.write_text(TASK)
    with pytest.raises(DataError, match=r"fewer than 2 demonstrations.*'cos' \(1\)"):
        lfdkit.run(grouped_task, out=tmp_path / "b")


def test_within_is_validated_as_an_option(grouped_task: Path) -> None:
    grouped_task.write_text(TASK.replace("within: shape", "within_group: shape"))
    with pytest.raises(SpecError, match="no option 'within_group'"):
        lfdkit.run(grouped_task, out=grouped_task.parent / "c")


def test_metrics_needing_a_variance_are_null_for_a_policy_without_one(grouped_task: Path, tmp_path: Path,
                                                                     monkeypatch) -> None:
    from lfdkit.policies.base import GPPolicyBase

    monkeypatch.setattr(GPPolicyBase, "predicts_variance", False)
    report = lfdkit.run(grouped_task, out=tmp_path / "out")
    m = report["metrics"]
    assert m["nlpd"] is None and m["coverage95"] is None
    assert "nlpd_per_fold" not in m and "nlpd[y]" not in m
    assert isinstance(m["rmse"], float) and len(m["rmse_per_fold"]) == 6
    notes = report["details"]["metric_notes"]
    assert set(notes) == {"nlpd", "coverage95"} and "predicts no variance" in notes["nlpd"]
    fold = report["details"]["folds"]["main"][0]
    assert fold["nlpd"] is None and "nlpd" not in fold["per_output"]
    saved = json.loads((tmp_path / "out" / "report.json").read_text())
    assert saved["metrics"]["nlpd"] is None


def test_a_policy_with_a_variance_gets_every_metric(grouped_task: Path, tmp_path: Path) -> None:
    m = lfdkit.run(grouped_task, out=tmp_path / "out")["metrics"]
    assert all(isinstance(m[k], float) for k in ("rmse", "nlpd", "coverage95"))
