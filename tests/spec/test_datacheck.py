"""``lfdkit validate --data`` (lfdkit.spec.datacheck): a valid task file checked against its data."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lfdkit.spec.datacheck import data_problems
from lfdkit.spec.validate import load_task_file
from lfdkit.spec.yamlsource import load_yaml

SIDES = ["left", "right", "left", "right"]


@pytest.fixture
def attr_demos(tmp_path: Path) -> Path:
    """Four demonstrations (channels x, y) with attrs side (left/right) and height (m)."""
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    folder = tmp_path / "demos"
    folder.mkdir()
    t = np.linspace(0.0, 1.0, 20)
    for i, side in enumerate(SIDES):
        write_npz(Demonstration(name=f"d{i}", t=t, channels={"x": np.sin(t + i), "y": np.cos(t)},
                                attrs={"side": side, "height": 0.1 * (i + 1), "label": "a"}),
                  folder / f"d{i}.npz")
    return folder


TASK = """\
name: sides
demonstrations:
  type: files
  paths: ["demos/*.npz"]
inputs:
  - {name: phase}
  - {name: side, type: categorical, levels: LEVELS}
  - {name: height}
outputs: OUTPUTS
policy:
  type: gp
  kernel: {type: se, lengthscale: 0.3, active_dims: [phase]}
evaluate:
EVALUATE
"""


def check(tmp_path: Path, levels: str = "[left, right]", outputs: str = "[x, y]",
          evaluate: str = "  protocol: leave_one_out", inputs: str | None = None) -> tuple[Path, list[str]]:
    text = TASK.replace("LEVELS", levels).replace("OUTPUTS", outputs).replace("EVALUATE", evaluate)
    if inputs is not None:
        text = text.replace("  - {name: height}\n", inputs)
    path = tmp_path / "task.yaml"
    path.write_text(text)
    task = load_task_file(path)  # the file itself is valid
    return path, data_problems(task, load_yaml(path))


def test_matching_data_has_no_problems(tmp_path: Path, attr_demos: Path) -> None:
    assert check(tmp_path)[1] == []


def test_level_typo_is_found_at_the_levels(tmp_path: Path, attr_demos: Path) -> None:
    path, (msg,) = check(tmp_path, levels="[left, rigth]")
    assert msg.startswith(f"{path}:7:"), msg
    assert "inputs[1].levels: attr 'side' is 'right' in demonstrations 'd1', 'd3' (2 of 4)" in msg
    assert "not one of the levels [left, rigth]" in msg and "levels no demonstration has: 'rigth'" in msg


def test_every_missing_column_in_one_pass(tmp_path: Path, attr_demos: Path) -> None:
    inputs = "  - {name: hight}\n  - {name: pose, type: se3}\n"
    path, problems = check(tmp_path, outputs="[x, z]", inputs=inputs)
    assert len(problems) == 3, problems
    hight, pose, z = problems
    assert ":8:" in hight and "inputs[2].name: demonstrations 'd0', 'd1', 'd2', 'd3' (4 of 4) have no channel " \
                              "or attr 'hight' (channels and attrs found: height, label, side, x, y)" in hight
    assert "inputs[3].name:" in pose and "pose_rx, pose_ry, pose_rz, pose_x, pose_y, pose_z" in pose
    assert ":10:14: outputs[1]: " in z and "have no channel 'z'" in z


def test_text_attr_for_a_real_input(tmp_path: Path, attr_demos: Path) -> None:
    _, (msg,) = check(tmp_path, inputs="  - {name: label}\n")
    assert "inputs[2].type: attr 'label' is text ('a')" in msg and "categorical" in msg


def test_holdout_value_no_demonstration_has(tmp_path: Path, attr_demos: Path) -> None:
    evaluate = "  protocol: leave_one_out\n  holdout: {side: [middle]}"
    path, (msg,) = check(tmp_path, evaluate=evaluate)
    assert msg.startswith(f"{path}:15:20: evaluate.holdout.side[0]: no demonstration has side = 'middle'"), msg
    assert "'left', 'right'" in msg


def test_holdout_of_everything(tmp_path: Path, attr_demos: Path) -> None:
    evaluate = "  protocol: leave_one_out\n  holdout: {side: [left, right]}"
    _, (msg,) = check(tmp_path, evaluate=evaluate)
    assert "evaluate.holdout: every demonstration matches" in msg


def test_splits_and_test_names_against_the_demonstrations(tmp_path: Path, attr_demos: Path) -> None:
    evaluate = ("  protocol: train_test\n  test: [d1, d9]\n  splits:\n"
                "    s: {train: {sid: [left]}, test: {side: [right]}}")
    path, problems = check(tmp_path, evaluate=evaluate)
    assert len(problems) == 2, problems
    test, split = problems
    assert "evaluate.test[1]: no demonstration to learn from is named 'd9'" in test
    assert ":17:22:" in split and "evaluate.splits.s.train.sid: no demonstration has an attr 'sid'" in split


def test_split_overlap_found_in_the_data(tmp_path: Path, attr_demos: Path) -> None:
    evaluate = "  protocol: leave_one_out\n  splits:\n    s: {train: {label: [a]}, test: {side: [right]}}"
    _, (msg,) = check(tmp_path, evaluate=evaluate)
    assert "evaluate.splits.s: demonstrations 'd1', 'd3' (2 of 4) match both the train part" in msg


def test_a_loading_error_is_one_line(tmp_path: Path, attr_demos: Path) -> None:
    path = tmp_path / "task.yaml"
    path.write_text(TASK.replace("LEVELS", "[left, right]").replace("OUTPUTS", "[x, y]")
                    .replace("EVALUATE", "  protocol: leave_one_out").replace("demos/*.npz", "nothing/*.npz"))
    (msg,) = data_problems(load_task_file(path), load_yaml(path))
    assert msg.startswith(f"{path}:3:") and "demonstrations:" in msg, msg


def test_data_check_imports_no_model_code(tmp_path: Path, attr_demos: Path) -> None:
    """Only what loading needs: no pipeline, policies, plotting (checked in a fresh interpreter)."""
    path, _ = check(tmp_path)
    code = (
        "import sys\n"
        "from lfdkit.spec.validate import load_task_file\n"
        "from lfdkit.spec.yamlsource import load_yaml\n"
        f"task = load_task_file({str(path)!r})\n"
        "before = set(sys.modules)\n"
        "from lfdkit.spec.datacheck import data_problems\n"
        f"assert data_problems(task, load_yaml({str(path)!r})) == []\n"
        "new = set(sys.modules) - before\n"
        "heavy = [m for m in new if m.split('.')[0] in ('torch', 'matplotlib')\n"
        "         or m.startswith(('lfdkit.pipeline', 'lfdkit.policies', 'lfdkit.gp', 'lfdkit.report'))]\n"
        "print(sorted(heavy))\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_integer_input_that_is_not_whole(tmp_path: Path, attr_demos: Path) -> None:
    _, (msg,) = check(tmp_path, inputs="  - {name: height, type: integer}\n")
    assert "inputs[2].type: demonstrations 'd0', 'd1', 'd2', 'd3' (4 of 4) give 'height' values that are " \
           "not whole numbers" in msg


def test_categorical_channel_and_derivative_channel(tmp_path: Path, attr_demos: Path) -> None:
    """A categorical input read from a channel must hold codes 0..n-1 (x does not); a derivative
    channel no demonstration records is named at its setting."""
    text = (TASK.replace("LEVELS", "[left, right]").replace("OUTPUTS", "[x, y]")
            .replace("EVALUATE", "  protocol: leave_one_out")
            .replace("  - {name: height}\n", "  - {name: height}\n  - {name: y, type: categorical, levels: [a, b]}\n")
            .replace("outputs: [x, y]", "outputs: [x]\nderivatives: {channels: {x: dx}}"))
    path = tmp_path / "task.yaml"
    path.write_text(text)
    problems = data_problems(load_task_file(path), load_yaml(path))
    assert len(problems) == 2, problems
    assert "inputs[3].levels: channel 'y' of demonstrations 'd0'" in problems[0]
    assert "category codes 0..1" in problems[0]
    assert "derivatives.channels.x: demonstrations 'd0', 'd1', 'd2', 'd3' (4 of 4) have no channel 'dx'" in problems[1]
