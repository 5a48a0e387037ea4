"""lfdkit.spec.kernelcheck: kernel input types, nested kernels of sub-specs, sizes tied to the
task's inputs and outputs, and derivative_dim against derivatives.wrt, caught by validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.errors import DataError, SpecError
from lfdkit.spec.kernelcheck import derivative_problems, kernel_problems
from lfdkit.spec.validate import load_task_file, validate_component

TASK = """\
name: check
demonstrations: {type: files, paths: [demos/*.npz]}
inputs:
  - {name: phase}
  - {name: size, type: integer}
  - {name: letter, type: categorical, levels: [C, G]}
outputs: [x, y]
policy:
  type: gp
  kernel: KERNEL
evaluate: {protocol: none}
"""


def problems(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "task.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    for line in info.value.problems:
        assert line.startswith(f"{path}:"), line
    return info.value.problems


def loads(tmp_path: Path, text: str):
    path = tmp_path / "task.yaml"
    path.write_text(text)
    return load_task_file(path)


def parsed(text: str):
    """The task's models without ``TaskSpec.check`` (to call the checks one by one)."""
    import yaml

    from lfdkit.spec.task import TaskSpec

    return TaskSpec.model_validate(yaml.safe_load(text))


@pytest.mark.parametrize("kernel, where, message", [
    ("{type: compound_symmetry, active_dims: [phase]}", "policy.kernel",
     "compound_symmetry kernel is for categorical inputs (category codes), but it sees input 'phase' (real)"),
    ("{type: integer, kernel: {type: se}, active_dims: [phase]}", "policy.kernel",
     "integer kernel is for integer inputs, but it sees input 'phase' (real)"),
    ("{type: se, active_dims: [letter]}", "policy.kernel",
     "se kernel is for real (or integer) inputs, but it sees input 'letter' (categorical)"),
    ("{type: se}", "policy.kernel", "se kernel is for real (or integer) inputs, but it sees input 'letter' "
                                    "(categorical); restrict it with active_dims to the inputs it is for"),
    ("{type: product, kernels: [{type: se, active_dims: [phase]}, {type: sum, active_dims: [size, letter], "
     "kernels: [{type: integer, kernel: {type: se}, active_dims: [letter]}, {type: constant}]}]}",
     "policy.kernel.kernels[1].kernels[0]", "integer kernel is for integer inputs, but it sees input 'letter'"),
    ("{type: compound_symmetry, levels: 3, active_dims: [letter]}", "policy.kernel.levels",
     "compound_symmetry kernel has 3 level(s), but input 'letter' has 2 (C, G)"),
    ("{type: group_compound_symmetry, groups: [0, 1, 1], active_dims: [letter]}", "policy.kernel.groups",
     "group_compound_symmetry kernel has 3 level(s), but input 'letter' has 2 (C, G); give one group per level"),
])
def test_kernel_input_type_must_match_the_inputs(tmp_path: Path, kernel: str, where: str, message: str) -> None:
    (line,) = problems(tmp_path, TASK.replace("KERNEL", kernel))
    assert f": {where}: {message}" in line


@pytest.mark.parametrize("kernel", [
    "{type: se, active_dims: [phase, size]}",  # a real kernel on an integer input is fine
    "{type: anova, kernels: [{type: matern, active_dims: [phase]}, {type: integer, kernel: {type: cosine}, "
    "active_dims: [size]}, {type: compound_symmetry, active_dims: [letter]}]}",
    "{type: sum, kernels: [{type: se, active_dims: [phase]}, {type: white}, {type: constant}]}",
    "{type: group_compound_symmetry, groups: [0, 1], active_dims: [letter]}",
])
def test_matching_kernels_pass(tmp_path: Path, kernel: str) -> None:
    loads(tmp_path, TASK.replace("KERNEL", kernel))


def test_se3_kernel_on_a_pose_and_not_elsewhere(tmp_path: Path) -> None:
    text = TASK.replace("  - {name: size, type: integer}\n", "  - {name: grasp, type: se3}\n")
    loads(tmp_path, text.replace("KERNEL", "{type: product, kernels: [{type: se, active_dims: [phase]}, "
                                           "{type: se3, active_dims: [grasp]}]}"))
    (line,) = problems(tmp_path, text.replace("KERNEL", "{type: se, active_dims: [grasp]}"))
    assert "se kernel is for real (or integer) inputs, but it sees input 'grasp' (se3)" in line


def test_empty_active_dims_is_refused_by_name(tmp_path: Path) -> None:
    (line,) = problems(tmp_path, TASK.replace("KERNEL", "{type: se, active_dims: []}"))
    assert "policy.kernel.active_dims: active_dims is empty: list at least one input column" in line
    with pytest.raises(SpecError, match="active_dims is empty"):
        validate_component("kernel", {"type": "sum", "kernels": [{"type": "se"}], "active_dims": []})
    from lfdkit.gp.kernels.stationary import SE

    with pytest.raises(ValueError, match="active_dims must list at least one input column"):
        SE(active_dims=[])


@pytest.mark.parametrize("policy, message", [
    ({"type": "gp", "kernel": {"type": "se"}, "noise": 0.01, "noise_bounds": [1, 2]},
     "noise: noise 0.01 lies outside noise_bounds [1, 2]"),
    ({"type": "gp", "kernel": {"type": "se"}, "noise_bounds": [1, 2]},
     "noise_bounds: noise 0.01 (the default) lies outside noise_bounds [1, 2]"),
    ({"type": "lmc", "kernels": [{"type": "se"}], "noise": [0.5, 3.0], "noise_bounds": [0.1, 1]},
     "noise: noise [3.0] lies outside noise_bounds [0.1, 1]"),
    ({"type": "lmc", "kernels": [{"type": "se"}], "coregionalization": [{"L": [[1.0], [1.0]], "kappa": [1e-9, 0.1]}]},
     "coregionalization[0].kappa: kappa [1e-09] lies outside kappa_bounds [1e-06, 100000]"),
    ({"type": "gp_derivative", "kernel": {"type": "se"}, "derivative_noise": 5.0, "derivative_noise_bounds": [1, 2]},
     "derivative_noise: derivative_noise 5.0 lies outside derivative_noise_bounds [1, 2]"),
])
def test_noise_outside_its_bounds_is_named(policy: dict, message: str) -> None:
    with pytest.raises(SpecError) as info:
        validate_component("policy", policy)
    (line,) = info.value.problems
    assert line.startswith(message + "; give a ") and "inside them or widen" in line


def test_noise_outside_its_bounds_in_a_task_file(tmp_path: Path) -> None:
    text = TASK.replace("KERNEL", "{type: se, active_dims: [phase]}").replace(
        "evaluate:", "  noise: 0.01\n  noise_bounds: [1, 2]\nevaluate:")
    (line,) = problems(tmp_path, text)
    assert ":11:10: policy.noise: noise 0.01 lies outside noise_bounds [1, 2]" in line


PHASE_TASK = """\
name: check
demonstrations: {type: files, paths: [demos/*.npz]}
outputs: [x, y]
policy: POLICY
evaluate: {protocol: none}
"""


def test_kernels_of_sub_specs_are_checked(tmp_path: Path) -> None:
    policy = ("{type: gp, kernel: {type: se}, uncertainty: {type: heteroscedastic, "
              "kernel: {type: se, active_dims: [4]}}}")
    (line,) = problems(tmp_path, PHASE_TASK.replace("POLICY", policy))
    assert "policy.uncertainty.kernel: this kernel does not fit the task's inputs [phase (real)]" in line
    assert "active_dims [4] out of range for inputs with 1 columns" in line
    policy = ("{type: gp, kernel: {type: se}, uncertainty: {type: heteroscedastic, "
              "correlation: {type: se, lengthscale: [0.1, 0.2]}}}")
    (line,) = problems(tmp_path, PHASE_TASK.replace("POLICY", policy))
    assert "policy.uncertainty.correlation.lengthscale: 2 lengthscales for 1 design column(s)" in line
    (line,) = problems(tmp_path, PHASE_TASK.replace("POLICY", "{type: lmc, kernels: [{type: se}, "
                                                              "{type: integer, kernel: {type: se}}]}"))
    assert "policy.kernels[1]: integer kernel is for integer inputs, but it sees input 'phase'" in line


def test_lmc_sizes_against_the_outputs(tmp_path: Path) -> None:
    text = PHASE_TASK.replace(
        "POLICY", "{type: lmc, kernels: [{type: se}], noise: [0.1, 0.1, 0.1], "
                  "coregionalization: [{L: [[1.0], [1.0], [1.0]], kappa: [0.1, 0.1, 0.1]}]}")
    lines = problems(tmp_path, text)  # lfdkit validate reports all three, located
    assert [line.split(": ", 2)[1] for line in lines] == ["policy.noise", "policy.coregionalization[0].L",
                                                          "policy.coregionalization[0].kappa"]
    task = parsed(text)
    assert kernel_problems(task.policy, task.inputs) == []  # the outputs are not known
    found = kernel_problems(task.policy, task.inputs, outputs=task.outputs)
    assert found == [
        (("policy", "noise"), "3 values given for the 2 output(s) (x, y); give one (for every output) or 2 "
                              "(one per output)"),
        (("policy", "coregionalization", 0, "L"), "3 row(s) given for the 2 output(s) (x, y); give 2 rows "
                                                  "(one per output) of 1 column(s) (rank)"),
        (("policy", "coregionalization", 0, "kappa"), "3 value(s) given for the 2 output(s) (x, y); give 2 "
                                                      "(one per output)"),
    ]


DERIVATIVE_TASK = PHASE_TASK.replace("evaluate:", "derivatives: {channels: {x: dx}}\nevaluate:")


def test_derivative_dim_must_be_the_wrt_column(tmp_path: Path) -> None:
    (line,) = problems(tmp_path, DERIVATIVE_TASK.replace("POLICY", "{type: gp_derivative, kernel: {type: se}, "
                                                                   "derivative_dim: 5}"))
    assert "policy.derivative_dim: column 5 is not an input column: the task's inputs [phase (real)] have 1" in line
    text = DERIVATIVE_TASK.replace("outputs:", "inputs: [{name: size, type: integer}, {name: phase}]\noutputs:")
    task = loads(tmp_path, text.replace("POLICY", "{type: gp_derivative, kernel: {type: se}}"))
    assert derivative_problems(task.policy, task.inputs, "phase") == []
    (line,) = problems(tmp_path, text.replace("POLICY", "{type: gp_derivative, kernel: {type: se}, "
                                                        "derivative_dim: 0}"))
    assert ("policy.derivative_dim: column 0 is not the column of derivatives.wrt 'phase' (column 1), which the "
            "derivative observations refer to; leave derivative_dim out (it follows derivatives.wrt) or give 1") in line
    loads(tmp_path, text.replace("POLICY", "{type: gp_derivative, kernel: {type: se}, derivative_dim: 1}"))


VIA_TASK = PHASE_TASK.replace("POLICY", "{type: gp, kernel: {type: se}, optimize: false}").replace(
    "evaluate:", "adapt: [{type: via_points, points: [{input: INPUT, output: OUTPUT}, {input: INPUT, output: OUTPUT}]}]"
                 "\nevaluate:")


@pytest.mark.parametrize("point, where, message", [
    (("[0.5, 0.2]", "[0.0, 1.0]"), "input",
     "via-point 0: its input has 2 value(s), but the policy has 1 input column(s) (phase) (as every via-point: "
     "they all have the same width); give one value per input column"),
    (("0.5", "[0.0]"), "output",
     "via-point 0: its output has 1 value(s), but the policy has 2 output(s) (x, y) (as every via-point: they all "
     "have the same width); give one value per output (null leaves an output free)"),
    (("0.5", "[0.0, 1.0, 2.0]"), "output", "via-point 0: its output has 3 value(s), but the policy has 2 output(s)"),
])
def test_via_point_widths_against_the_task(tmp_path: Path, point: tuple, where: str, message: str) -> None:
    text = VIA_TASK.replace("INPUT", point[0]).replace("OUTPUT", point[1])
    (line,) = problems(tmp_path, text)
    assert f"adapt[0].points[0].{where}: {message}" in line
    task = parsed(text)
    ((loc, msg),) = kernel_problems(task.policy, task.inputs, outputs=task.outputs, adapt=task.adapt)
    assert loc == ("adapt", 0, "points", 0, where)
    assert msg.startswith(message)
    ok = loads(tmp_path, VIA_TASK.replace("INPUT", "0.5").replace("OUTPUT", "[0.0, null]"))
    assert kernel_problems(ok.policy, ok.inputs, outputs=ok.outputs, adapt=ok.adapt) == []


@pytest.mark.parametrize("inputs, outputs, message", [
    ([[0.5, 0.2]], [[0.0, 1.0]], "via-point 0: its input has 2 value(s), but the policy has 1 input column(s)"),
    ([0.5], [[0.0]], "via-point 0: its output has 1 value(s), but the policy has 2 output(s)"),
    ([0.5], [[0.0, 1.0, 2.0]], "via-point 0: its output has 3 value(s), but the policy has 2 output(s)"),
])
def test_via_point_widths_at_apply(inputs: list, outputs: list, message: str) -> None:
    X = np.linspace(0, 1, 6)[:, None]
    policy = lfdkit.build("policy", {"type": "gp", "kernel": {"type": "se"}, "optimize": False})
    policy.fit(X, np.column_stack([np.sin(X[:, 0]), np.cos(X[:, 0])]))
    via = lfdkit.build("adaptation", {"type": "via_points", "points": [{"input": i, "output": o}
                                                                       for i, o in zip(inputs, outputs)]})
    with pytest.raises(DataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        via.apply(policy)
    good = lfdkit.build("adaptation", {"type": "via_points", "points": [{"input": 0.5, "output": [0.0, None]}]})
    adapted = good.apply(policy)
    assert adapted.input_dim == 1 and adapted.output_dim == 2
    assert adapted.predict(np.array([[0.5]])).mean.shape == (1, 2)


def test_every_failing_kernel_of_a_combination_is_named_at_its_own_line(tmp_path: Path) -> None:
    """A product whose factors fail for different reasons names each factor (the product used to
    be reported once, with the first factor's error only); one that builds but mismatches is found
    beside one that does not build."""
    kernel = ("\n    type: product\n    kernels:\n"
              "      - {type: se, lengthscale: [1.0, 2.0], active_dims: [phase]}\n"
              "      - {type: se3, active_dims: [size]}\n"
              "      - {type: compound_symmetry, levels: 3, active_dims: [letter]}\n"
              "      - {type: matern, nu: 2.5, active_dims: [phase]}")
    found = problems(tmp_path, TASK.replace(" KERNEL", kernel))
    assert len(found) == 3, found
    se, se3, cs = found
    assert ":13:9: policy.kernel.kernels[0]: this kernel does not fit the 1 design column(s) it sees " \
           "[phase (real)]: SE has 2 lengthscales but the inputs have 1 columns" in se
    assert ":14:9: policy.kernel.kernels[1]: " in se3 and "se3 needs 6 columns" in se3
    assert ":15:43: policy.kernel.kernels[2].levels: compound_symmetry kernel has 3 level(s)" in cs


def test_a_kernel_that_fails_to_build_inside_a_wrapper_is_named() -> None:
    """Only the kernel that cannot be built is named, inside the kernels holding it."""
    spec = validate_component("policy", {"type": "gp", "kernel": {"type": "sum", "kernels": [
        {"type": "se"}, {"type": "cosine", "beta": 4.0}]}})
    from lfdkit.spec.task import VariableSpec

    (loc, msg), = kernel_problems(spec, [VariableSpec(name="phase")])
    assert loc == ("policy", "kernel", "kernels", 1) and "'beta': initial value 4.0" in msg
