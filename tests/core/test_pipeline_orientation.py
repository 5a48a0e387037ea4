"""Orientation outputs through the task file and the pipeline (orientation_outputs; docs/orientation.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import lfdkit
from lfdkit.data.demonstration import Dataset
from lfdkit.data.formats import write_many
from lfdkit.data.orientation import predict_rotations, read_frame
from lfdkit.data.pouring import pouring_demonstrations
from lfdkit.errors import SpecError
from lfdkit.lie import so3
from lfdkit.pipeline import RunContext
from lfdkit.report.progress import StageProgress
from lfdkit.spec.validate import load_task_file

TILTS = [1.0, 1.5, 2.0]


def _task(tmp_path: Path, **changes: object) -> Path:
    write_many(pouring_demonstrations(TILTS, seed=3), tmp_path / "data", "csv", overwrite=True)
    task = {
        "name": "orient-small",
        "demonstrations": {"type": "files", "paths": ["data/*.csv"]},
        "inputs": [{"name": "phase"}, {"name": "tilt"}],
        "orientation_outputs": [{"name": "pour", "quaternion": ["qx", "qy", "qz", "qw"]}],
        "outputs": ["x", "pour_tx", "pour_ty", "pour_tz"],
        "resample": 12,
        "policy": {"type": "gp", "kernel": {"type": "se", "lengthscale": [0.3, 1.0]}, "noise": 0.001,
                   "restarts": 0},
        "evaluate": {"protocol": "leave_one_out", "metrics": ["rmse"]},
        "report": {"plots": False},
    }
    task.update(changes)
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(task, sort_keys=False))
    return path


def _problems(path: Path) -> list[str]:
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    return info.value.problems


def test_validation_names_every_orientation_problem_at_its_field(tmp_path: Path) -> None:
    problems = _problems(_task(tmp_path, outputs=["x", "qw", "pour_tx"],
                               orientation_outputs=[{"name": "pour", "quaternion": ["qx", "qy", "qz", "qw"]}]))
    text = "\n".join(problems)
    assert "orientation_outputs[0].name: list its tangent channels pour_tx, pour_ty, pour_tz in outputs " \
           "(missing pour_ty, pour_tz)" in text
    assert "orientation_outputs[0].quaternion: qw would be learnt independently as well" in text
    assert len(problems) == 2  # one pass


def test_validation_refuses_bad_declarations(tmp_path: Path) -> None:
    text = "\n".join(_problems(_task(tmp_path, orientation_outputs=[{"name": "pour", "quaternion": ["qx", "qy", "qz"]}])))
    assert "orientation_outputs[0].quaternion" in text
    text = "\n".join(_problems(_task(tmp_path, align={"type": "dtw"})))
    assert "orientation outputs cannot be aligned yet" in text


def test_missing_quaternion_channel_is_one_line(tmp_path: Path) -> None:
    path = _task(tmp_path, orientation_outputs=[{"name": "pour", "quaternion": ["qx", "qy", "qz", "qq"]}])
    with pytest.raises(lfdkit.errors.DataError, match=r"lacks .*output 'qq'"):
        lfdkit.run(path, out=tmp_path / "out", progress=False)


def test_each_fold_uses_the_reference_of_its_training_demonstrations(tmp_path: Path) -> None:
    task = load_task_file(_task(tmp_path))
    ctx = RunContext(task=task, out_dir=tmp_path / "o", rng=np.random.default_rng(0),
                     progress=StageProgress(False), seed=0)
    data = Dataset(task.demonstrations.build().load(base_dir=task.base_dir))
    test, train = next(data.leave_one_out())
    policy = ctx.fit_policy(train)
    samples = np.concatenate([so3.quat_to_axis_angle(np.stack([d.channels[c] for c in ("qx", "qy", "qz", "qw")], 1))
                              for d in train])
    assert so3.geodesic_distance(policy.orientation_frame.references[0], so3.karcher_mean(samples)) < 1e-12
    X, Y = ctx.test_design(Dataset([test]), None, policy)
    # the test's tangent targets are at the fold's reference, every recorded sample
    expected = policy.orientation_frame.apply(Dataset([test]))[0]
    np.testing.assert_array_equal(Y[:, 1], expected.channels["pour_tx"])
    assert len(Y) == len(test)


def test_run_saves_the_frame_and_a_reloaded_policy_predicts_unit_quaternions(tmp_path: Path) -> None:
    out = tmp_path / "out"
    report = lfdkit.run(_task(tmp_path), out=out, progress=False)
    assert report["outputs"] == ["x", "pour_tx", "pour_ty", "pour_tz"]
    assert json.loads((out / "report.json").read_text())["details"]["metric_units"]["rmse[pour_tx]"] == "rad"
    frame = read_frame(out / "policy")
    assert frame is not None and frame.columns == ((1, 2, 3),)
    policy = lfdkit.load_policy(out / "policy")
    rot = predict_rotations(policy, {"phase": np.linspace(0, 1, 20), "tilt": 1.2}, frame)["pour"]
    assert rot.quaternion.shape == (20, 4) and rot.cov.shape == (20, 3, 3)
    assert np.max(np.abs(np.linalg.norm(rot.quaternion, axis=1) - 1.0)) < 1e-12
    assert np.all(np.linalg.eigvalsh(rot.cov) > 0)
