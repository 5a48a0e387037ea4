"""``lfdkit validate --data`` (lfdkit.spec.datacheck): a valid task file checked against its data."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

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


def test_test_fraction_that_tests_no_demonstration(tmp_path: Path, attr_demos: Path) -> None:
    """round(0.1 * 4) = 0: validated ok and the run then failed "leaves no test demonstration";
    now found at evaluate.test_fraction, with the run's own rule (evaluation.split_size_problem)."""
    evaluate = "  protocol: train_test\n  test_fraction: 0.1"
    path, (msg,) = check(tmp_path, evaluate=evaluate)
    assert msg == (f"{path}:15:18: evaluate.test_fraction: 0.1 of the 4 demonstrations leaves no test "
                   "demonstration"), msg
    # 0.3 tests round(1.2) = 1 of 4: fine
    assert check(tmp_path, evaluate="  protocol: train_test\n  test_fraction: 0.3")[1] == []


def test_test_fraction_is_judged_on_the_demonstrations_learnt_from(tmp_path: Path, attr_demos: Path) -> None:
    """Held-out demonstrations are not split; stratified by side, 0.9 of each group of 2 tests both
    (round(1.8) = 2), leaving none to train on."""
    evaluate = "  protocol: train_test\n  test_fraction: 0.9\n  stratify: [side]"
    _, (msg,) = check(tmp_path, evaluate=evaluate)
    assert "evaluate.test_fraction: 0.9 of the 4 demonstrations leaves no training demonstration " \
           "(evaluate.stratify ['side']: 2 groups of sizes [2, 2]" in msg, msg
    # with 2 of the 4 held out, 0.2 tests round(0.4) = 0 of the 2 learnt from (of all 4 it would test 1)
    evaluate = "  protocol: train_test\n  test_fraction: 0.2\n  holdout: {side: [left]}"
    _, (msg,) = check(tmp_path, evaluate=evaluate)
    assert "evaluate.test_fraction: 0.2 of the 2 demonstrations leaves no test demonstration" in msg, msg


def test_online_adaptation_step_against_the_held_out_samples(tmp_path: Path, attr_demos: Path) -> None:
    """step 1e12 validated ok and the run then failed "not fewer than the 20 samples"; now found at
    evaluate.options.step. The demonstrations have 20 samples: step 19 runs, 20 does not."""
    base = "  protocol: online_adaptation\n  holdout: {side: [right]}\n  options: {step: STEP}"
    path, (msg,) = check(tmp_path, evaluate=base.replace("STEP", "1000000000000"))
    assert msg.startswith(f"{path}:16:19: evaluate.options.step: 1000000000000 is not fewer than the samples of "
                          "the held-out demonstrations 'd1', 'd3' (2 of 2) (fewest: 20)"), msg
    assert check(tmp_path, evaluate=base.replace("STEP", "20"))[1] != []
    assert check(tmp_path, evaluate=base.replace("STEP", "19"))[1] == []


def test_max_obs_has_an_upper_bound(tmp_path: Path, attr_demos: Path) -> None:
    from lfdkit.errors import SpecError

    path = tmp_path / "task.yaml"
    path.write_text(TASK.replace("LEVELS", "[left, right]").replace("OUTPUTS", "[x, y]").replace(
        "EVALUATE", "  protocol: online_adaptation\n  holdout: {side: [right]}\n  options: {max_obs: 10000000}"))
    with pytest.raises(SpecError) as err:
        load_task_file(path)
    (msg,) = err.value.problems
    assert "evaluate.options.max_obs: Input should be less than or equal to 1000000, got 10000000" in msg, msg


def _with_errors(tmp_path: Path, text: str) -> tuple[Path, Any]:
    from lfdkit.spec.validate import TaskFileError

    path = tmp_path / "task.yaml"
    path.write_text(text)
    with pytest.raises(TaskFileError) as err:
        load_task_file(path)
    return path, err.value


def test_data_checks_run_beside_spec_errors_that_they_do_not_depend_on(tmp_path: Path, attr_demos: Path) -> None:
    """An unknown metric and an invalid evaluate.holdout leave the levels typo checkable against
    the data (it used to wait for a file without errors); the evaluate checks wait, since the
    holdout set aside decides which demonstrations the split counts (round(0.1 * 4) = 0 would be
    reported otherwise)."""
    text = TASK.replace("LEVELS", "[left, rigth]").replace("OUTPUTS", "[x, y]").replace(
        "EVALUATE", "  protocol: train_test\n  metrics: [rsme]\n  test_fraction: 0.1\n  holdout: 3")
    path, exc = _with_errors(tmp_path, text)
    assert [p.split(": ", 2)[1] for p in exc.problems] == ["evaluate.metrics[0]", "evaluate.holdout"], exc.problems
    (msg,) = data_problems(exc.task, load_yaml(path), exc.aside)
    assert msg.startswith(f"{path}:7:") and "inputs[1].levels: attr 'side' is 'right'" in msg, msg
    # without the holdout error, the split is checked too
    path, exc = _with_errors(tmp_path, text.replace("  holdout: 3\n", ""))
    problems = data_problems(exc.task, load_yaml(path), exc.aside)
    assert [p.split(": ", 2)[1] for p in problems] == ["inputs[1].levels", "evaluate.test_fraction"], problems


def test_no_data_check_while_the_demonstrations_or_seed_are_set_aside(tmp_path: Path, attr_demos: Path) -> None:
    """Loading needs the demonstrations section and the seed: with either set aside nothing is
    checked against the data; a value set aside elsewhere holds back only what depends on it."""
    path, _ = check(tmp_path, levels="[left, rigth]")
    task, source = load_task_file(path), load_yaml(path)
    assert len(data_problems(task, source)) == 1
    assert data_problems(task, source, [("demonstrations", "paths")]) == []
    assert data_problems(task, source, [("seed",)]) == []
    assert data_problems(task, source, [("inputs", 2, "type")]) == []  # the levels check waits for inputs
    assert len(data_problems(task, source, [("evaluate", "holdout")])) == 1


def test_validate_data_prints_spec_and_data_problems_sorted(tmp_path: Path, attr_demos: Path) -> None:
    text = TASK.replace("LEVELS", "[left, rigth]").replace("OUTPUTS", "[x, y]").replace(
        "EVALUATE", "  protocol: leave_one_out\n  metrics: [rsme]")
    path = tmp_path / "task.yaml"
    path.write_text(text)
    res = subprocess.run([sys.executable, "-m", "lfdkit", "validate", "--data", str(path)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stderr
    lines = res.stdout.strip().splitlines()
    assert [line.split(": ", 2)[1] for line in lines] == ["inputs[1].levels", "evaluate.metrics[0]"], lines
