"""Typed inputs (lfdkit.inputs): mappings to design matrices, categorical codes, SE(3) poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.data.demonstration import Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema, Variable

SCHEMA = InputSchema([Variable("phase"), Variable("size", "integer"), Variable("letter", "categorical", ("C", "G")),
                      Variable("pose", "se3")])


def test_layout() -> None:
    assert SCHEMA.width == 9
    assert SCHEMA.slices()["pose"] == slice(3, 9)
    assert SCHEMA.column_names()[:4] == ["phase", "size", "letter", "pose_rx"]


def test_encode_mapping_broadcasts_scalars_and_codes_levels() -> None:
    s = np.linspace(0, 1, 4)
    X = SCHEMA.encode({"phase": s, "size": 3, "letter": "G", "pose": np.arange(6.0)})
    assert X.shape == (4, 9)
    np.testing.assert_array_equal(X[:, 0], s)
    assert np.all(X[:, 1] == 3) and np.all(X[:, 2] == 1)
    np.testing.assert_array_equal(X[2, 3:], np.arange(6.0))


@pytest.mark.parametrize("mapping, message", [
    ({"phase": 0.1, "size": 3, "letter": "Q", "pose": np.zeros(6)}, "not one of the levels"),
    ({"phase": 0.1, "size": 2.5, "letter": "C", "pose": np.zeros(6)}, "integer variable"),
    ({"phase": 0.1, "size": 3, "letter": "C", "pose": np.zeros(5)}, "needs 6 values"),
    ({"phase": 0.1, "size": 3, "letter": "C"}, "missing ['pose']"),
    ({"phase": [0.1, 0.2], "size": [1, 2, 3], "letter": "C", "pose": np.zeros(6)}, "2 rows, others have 3"),
])
def test_encode_errors(mapping: dict, message: str) -> None:
    with pytest.raises(DataError, match=message.replace("[", r"\[").replace("]", r"\]")):
        SCHEMA.encode(mapping)


def test_array_shape_checked() -> None:
    assert SCHEMA.encode(np.zeros((2, 9))).shape == (2, 9)
    with pytest.raises(DataError, match=r"shape \(n, 9\)"):
        SCHEMA.encode(np.zeros((2, 3)))


def test_json_round_trip() -> None:
    again = InputSchema.from_json(SCHEMA.to_json())
    assert again.to_json() == SCHEMA.to_json() and again.width == 9


def test_policy_predicts_from_a_mapping_after_reload(tmp_path: Path) -> None:
    """A task with a categorical input: the saved policy accepts {name: values} mappings."""
    folder = tmp_path / "demos"
    folder.mkdir()
    for k, (letter, sign) in enumerate([("C", 1.0), ("G", -1.0)] * 2):
        t = np.linspace(0, 1, 30)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": sign * np.sin(3 * t)}, attrs={"letter": letter}),
                  folder / f"d{k}.npz")
    (tmp_path / "task.yaml").write_text("""\
name: cat
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs: [{name: phase}, {name: letter, type: categorical, levels: [C, G]}]
outputs: [y]
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: se, lengthscale: 0.3, active_dims: [phase]}
      - {type: compound_symmetry, active_dims: [letter]}
evaluate: {protocol: none}
report: {plots: false}
""")
    lfdkit.run(tmp_path / "task.yaml", out=tmp_path / "out")
    policy = lfdkit.load_policy(tmp_path / "out" / "policy")
    s = np.array([0.5])
    up = policy.predict({"phase": s, "letter": "C"}).mean[0, 0]
    down = policy.predict({"phase": s, "letter": "G"}).mean[0, 0]
    assert up == pytest.approx(np.sin(1.5), abs=0.05) and down == pytest.approx(-np.sin(1.5), abs=0.05)


def test_se3_input_from_a_task_file(tmp_path: Path) -> None:
    """An SE(3) pose input (6 channels <name>_rx.._z) with the se3 kernel, end to end."""
    from lfdkit.lie import random_rotations

    rng = np.random.default_rng(0)
    folder = tmp_path / "demos"
    folder.mkdir()
    for k in range(3):
        rv = random_rotations(20, rng) * 0.3  # axis-angle, small rotations
        tr = rng.uniform(-0.2, 0.2, (20, 3))
        y = np.cos(np.linalg.norm(rv, axis=1)) + tr[:, 0]
        chans = {f"pose{suffix}": col for suffix, col in zip(("_rx", "_ry", "_rz", "_x", "_y", "_z"),
                                                              np.column_stack([rv, tr]).T)}
        write_npz(Demonstration(name=f"d{k}", t=np.arange(20.0), channels={**chans, "y": y}), folder / f"d{k}.npz")
    (tmp_path / "task.yaml").write_text("""\
name: poses
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs: [{name: pose, type: se3}]
outputs: [y]
policy: {type: gp, kernel: {type: se3, lengthscale: 0.2, active_dims: [pose]}, restarts: 0}
evaluate: {protocol: leave_one_out, metrics: [r2]}
report: {plots: false}
""")
    task = lfdkit.load_task(tmp_path / "task.yaml")
    assert task.policy.kernel.active_dims == [0, 1, 2, 3, 4, 5]
    report = lfdkit.run(task, out=tmp_path / "out")
    assert report["metrics"]["r2"] > 0.5
    policy = lfdkit.load_policy(tmp_path / "out" / "policy")
    assert policy.predict({"pose": np.zeros(6)}).mean.shape == (1, 1)
