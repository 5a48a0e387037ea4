"""The via-point spec in task files (issue 10, points 4 and 5): level names in ``input``,
checked against the levels at validate time; warnings where a via-point can only make a spike."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfdkit.cli import main
from lfdkit.errors import SpecError
from lfdkit.spec.validate import load_task_file

TASK = """\
name: vp
inputs:
  - {name: phase}
  - {name: height}
  - {name: side, type: categorical, levels: [left, right]}
outputs: [x]
demonstrations: {type: files, paths: ["d/*.csv"]}
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: se, active_dims: [phase]}
      - {type: se, active_dims: [height]}
      - {type: compound_symmetry, levels: 2, active_dims: [side]}
adapt:
  - type: via_points
    points:
      - {input: INPUT, output: [0.45]}
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(text)
    return path


def test_level_names_in_a_task_file(tmp_path: Path) -> None:
    task = load_task_file(write(tmp_path, TASK.replace("INPUT", "[1.0, 0.25, right]")))
    assert task.adapt[0].points[0].input == [1.0, 0.25, "right"]
    assert task._warning_lines == []
    op = task.adapt[0].build()
    assert op.inputs is None and op.given_inputs == [[1.0, 0.25, "right"]]
    # codes still work
    load_task_file(write(tmp_path, TASK.replace("INPUT", "[1.0, 0.25, 1]")))


@pytest.mark.parametrize("given, message", [
    ("[1.0, 0.25, rigth]", ":19:29: adapt[0].points[0].input[2]: input 'side': 'rigth' is not one of the "
                           "levels ['left', 'right']"),
    ("[1.0, up, left]", ":19:23: adapt[0].points[0].input[1]: 'up' is a name, but input 'height' is real"),
    ("[1.0, 0.25, 2]", "adapt[0].points[0].input[2]: input 'side': 2.0 is not a level or level index of"),
])
def test_bad_via_point_inputs_are_reported_at_validate_time(tmp_path: Path, given: str, message: str) -> None:
    with pytest.raises(SpecError) as info:
        load_task_file(write(tmp_path, TASK.replace("INPUT", given)))
    assert any(message in line for line in info.value.problems), info.value.problems


def test_validate_warns_where_a_via_point_can_only_make_a_spike(tmp_path: Path, capsys) -> None:
    white = TASK.replace("INPUT", "[1.0, 0.25, right]").replace(
        "      - {type: se, active_dims: [phase]}\n", "      - {type: white, active_dims: [phase]}\n")
    path = write(tmp_path, white)
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"{path}: ok"
    assert out[0].startswith(f"{path}:17:5: adapt[0]: warning: the policy's kernel (policy.kernel) is white "
                             f"noise only"), out
    product = TASK.replace("INPUT", "[1.0, 0.25, right]").replace(
        "adapt:\n", "adapt:\n  - {type: product, joint: false}\n")
    task = load_task_file(write(tmp_path, product))
    (line,) = task._warning_lines
    assert "adapt[1]: warning: it adapts the product of adapt[0], which has joint: false" in line
    joint = product.replace("joint: false", "joint: true")
    assert load_task_file(write(tmp_path, joint))._warning_lines == []
