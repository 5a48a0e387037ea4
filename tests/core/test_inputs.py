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


def test_numeric_levels_accept_numbers_and_strings_alike() -> None:
    """Levels written as numbers: 0 and "0" both name the level "0" (as in the training data);
    numbers are then never read as level indices."""
    flags = InputSchema([Variable("flag", "categorical", ("1", "0"))])
    for value in (0, "0", 0.0, np.int64(0)):
        assert flags.encode({"flag": value})[0, 0] == 1
    np.testing.assert_array_equal(flags.encode({"flag": [1, 0, "1"]})[:, 0], [0, 1, 0])
    sizes = InputSchema([Variable("size", "categorical", ("2", "4"))])
    assert sizes.encode({"size": 4})[0, 0] == 1
    with pytest.raises(DataError, match=r"1 is not one of the levels \['2', '4'\]"):
        sizes.encode({"size": 1})  # not index 1 of the levels
    with pytest.raises(DataError, match="is not one of the levels"):
        flags.encode({"flag": True})
    # levels that are not numbers still take their indices
    assert SCHEMA.encode({"phase": 0.1, "size": 3, "letter": 1, "pose": np.zeros(6)})[0, 2] == 1
    with pytest.raises(DataError, match="not a level or level index"):
        SCHEMA.encode({"phase": 0.1, "size": 3, "letter": 2, "pose": np.zeros(6)})


def test_schema_equality() -> None:
    assert InputSchema.from_json(SCHEMA.to_json()) == SCHEMA
    assert InputSchema([Variable("phase")]) != SCHEMA
    assert InputSchema([Variable("letter", "categorical", ("G", "C"))]) != \
        InputSchema([Variable("letter", "categorical", ("C", "G"))])


def test_schema_design_maps_levels_and_checks_integers() -> None:
    from lfdkit.data.demonstration import Dataset

    t = np.linspace(0, 1, 3)
    data = Dataset([Demonstration(name=f"d{i}", t=t, channels={"y": t}, attrs={"size": s, "flag": f})
                    for i, (s, f) in enumerate([(2, 0), (3.0, 1)])])
    schema = InputSchema([Variable("phase"), Variable("size", "integer"), Variable("flag", "categorical", ("1", "0"))])
    X, Y = schema.design(data, ["y"])
    np.testing.assert_array_equal(X[:, 1:], [[2, 1]] * 3 + [[3, 0]] * 3)
    bad = Dataset([*data, Demonstration(name="odd", t=t, channels={"y": t}, attrs={"size": 2.5, "flag": 0})])
    with pytest.raises(DataError, match="demonstration 'odd': integer input 'size'"):
        schema.design(bad, ["y"])


NUMERIC_TASK = """\
name: flags
demonstrations: {{type: files, paths: ["demos/*.npz"]}}
inputs: [{{name: phase}}, {{name: {name}, type: {type}{levels}}}]
outputs: [y]
policy:
  type: gp
  optimize: false
  noise: 0.0001
  kernel:
    type: product
    kernels:
      - {{type: se, lengthscale: 0.3, active_dims: [phase]}}
      - {kernel}
evaluate: {{protocol: none}}
report: {{plots: false}}
"""


def _numeric_attr_task(tmp_path: Path, values: tuple, name: str = "flag", type_: str = "categorical",
                       levels: list[str] | None = None) -> Path:
    """Demonstrations y = +-sin(3 t): sign + for the first attr value, - for the second."""
    folder = tmp_path / "demos"
    folder.mkdir()
    for k, (value, sign) in enumerate(zip(values, (1.0, -1.0))):
        t = np.linspace(0, 1, 30)
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": sign * np.sin(3 * t)}, attrs={name: value}),
                  folder / f"d{k}.npz")
    kernel = ("{type: compound_symmetry, active_dims: [%s]}" % name if type_ == "categorical"
              else "{type: se, lengthscale: 1.0, active_dims: [%s]}" % name)
    (tmp_path / "task.yaml").write_text(NUMERIC_TASK.format(
        name=name, type=type_, kernel=kernel, levels=", levels: [%s]" % ", ".join(f'"{v}"' for v in levels)
        if levels else ""))
    return tmp_path / "task.yaml"


@pytest.mark.parametrize("values, levels", [((0, 1), ["1", "0"]), ((2, 4), ["2", "4"]), ((4.0, 2), ["2", "4"])])
def test_numeric_categorical_attr_uses_the_levels(tmp_path: Path, values: tuple, levels: list[str]) -> None:
    """A categorical input whose attr is numeric is coded through its levels when learning, and
    predicts from the number or its string alike."""
    lfdkit.run(_numeric_attr_task(tmp_path, values, levels=levels), out=tmp_path / "out")
    policy = lfdkit.load_policy(tmp_path / "out" / "policy")
    s = np.array([0.5])
    up, down = np.sin(1.5), -np.sin(1.5)
    for value, expected in zip(values, (up, down)):
        as_string = str(int(value))
        for v in (value, as_string):
            assert policy.predict({"phase": s, "flag": v}).mean[0, 0] == pytest.approx(expected, abs=0.02)


def test_numeric_attr_outside_the_levels_is_a_data_error(tmp_path: Path) -> None:
    task = _numeric_attr_task(tmp_path, (2, 3), levels=["2", "4"])
    with pytest.raises(DataError, match=r"demonstration 'd1': categorical input 'flag': attr value 3 is not one "
                                        r"of the levels \['2', '4'\]"):
        lfdkit.run(task, out=tmp_path / "out")


def test_non_integer_attr_on_an_integer_input_fails_the_run(tmp_path: Path) -> None:
    task = _numeric_attr_task(tmp_path, (2, 2.5), name="size", type_="integer")
    with pytest.raises(DataError, match="demonstration 'd1': integer input 'size'"):
        lfdkit.run(task, out=tmp_path / "out")


def _fitted_policy_with_schema():
    from lfdkit.gp.kernels.stationary import SE
    from lfdkit.policies.gp import GPPolicy

    X = np.column_stack([np.linspace(0, 1, 8), np.arange(8) % 2, 1 + np.arange(8) % 3])
    policy = GPPolicy(SE(1.0), optimize=False).fit(X, np.sin(X[:, :1]))
    policy.input_schema = InputSchema([Variable("phase"), Variable("letter", "categorical", ("C", "G")),
                                       Variable("size", "integer")])
    return policy


@pytest.mark.parametrize("Xs, message", [
    (np.array([[0.1, 7.0, 1.0]]), "input 'letter' (design column 1) is categorical with levels ['C', 'G']: "
                                  "an array holds their codes 0..1, got [7] at row(s) [0]"),
    (np.array([[0.1, 0.5, 1.0]]), "input 'letter' (design column 1) is categorical with levels ['C', 'G']: "
                                  "an array holds their codes 0..1, got [0.5]"),
    (np.array([[0.1, 1.0, 1.5]]), "input 'size' (design column 2) is an integer variable, got [1.5] at row(s) [0]"),
    (np.array([[0.1, 1.0, 1.0], [np.nan, 1.0, 1.0]]), "input 'phase' (design column 0) has non-finite values [nan] "
                                                      "at row(s) [1]"),
    (None, "no inputs given (None): pass an (n, d) array or a mapping input name -> values (phase, letter, size)"),
    ({"phase": [[0.1], [0.2]], "letter": "C", "size": 1}, "input 'phase': expected one value or a 1-D sequence "
                                                          "of n values, got shape (2, 1)"),
    ({"phase": np.nan, "letter": "C", "size": 1}, "input 'phase' (design column 0) has non-finite values"),
    (np.zeros((2, 2)), "inputs must have shape (n, 3) for ['phase', 'letter', 'size'], got (2, 2)"),
])
def test_predict_checks_arrays_like_mappings(Xs, message: str) -> None:
    policy = _fitted_policy_with_schema()
    with pytest.raises(DataError) as info:
        policy.predict(Xs)
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)  # as the shape errors of the policies always were
    assert policy.predict(np.array([[0.1, 1.0, 3.0]])).mean.shape == (1, 1)


def test_predict_without_schema_names_the_column() -> None:
    policy = _fitted_policy_with_schema()
    policy.input_schema = None
    with pytest.raises(DataError, match=r"inputs have non-finite values in column\(s\) \[2\] at row\(s\) \[0\]"):
        policy.predict(np.array([[0.1, 1.0, np.inf]]))
    with pytest.raises(DataError, match=r"no inputs given \(None\): pass an \(n, d\) array$"):
        policy.predict(None)
    with pytest.raises(DataError, match=r"query inputs have shape \(4, 1\), but the policy takes 3 input columns"):
        policy.predict(np.zeros(4))


def test_missing_columns_names_every_se3_channel_in_one_message() -> None:
    from lfdkit.data.demonstration import Demonstration

    schema = InputSchema([Variable("phase"), Variable("pose", "se3"), Variable("h")])
    t = np.linspace(0.0, 1.0, 5)
    d = Demonstration("d", t, {"pose_rx": t, "pose_x": t, "x": t})
    problems = schema.missing_columns(d, ["x", "y"])
    assert len(problems) == 3
    assert "pose_rx, pose_ry, pose_rz, pose_x, pose_y, pose_z" in problems[0]
    assert "missing pose_ry, pose_rz, pose_y, pose_z" in problems[0]
    assert problems[1:] == ["a channel or attribute for input 'h'", "a channel for output 'y'"]
    full = Demonstration("f", t, {c: t for c in ["pose_rx", "pose_ry", "pose_rz", "pose_x", "pose_y", "pose_z", "x"]},
                         attrs={"h": 1.0})
    assert schema.missing_columns(full, ["x"]) == []
