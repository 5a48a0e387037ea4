"""Every class of bad task file gives FILE:LINE:COL: path: message lines (lfdkit.spec.validate)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lfdkit.errors import SpecError
from lfdkit.spec.validate import load_task_file, validate_component
from tests.conftest import VALID_TASK


def problems_of(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SpecError) as info:
        load_task_file(path)
    assert info.value.problems
    for line in info.value.problems:
        assert line.startswith(f"{path}:"), line
    return info.value.problems


def test_valid_task_loads(task_file: Path) -> None:
    task = load_task_file(task_file)
    assert task.name == "tiny"
    assert task.policy.kernel.lengthscale == 0.2
    assert task.base_dir == task_file.parent.resolve()


def test_yaml_syntax_error(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, "name: x\npolicy: [1, 2\n")
    assert ":3:1: (yaml):" in msg or ":2:" in msg


def test_duplicate_key(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK + "seed: 3\n")
    assert ":20:1: seed: duplicate key (first given on line 2)" in msg


def test_top_level_not_a_mapping(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, "- a\n- b\n")
    assert ":1:1: (top level): a task file must be a mapping" in msg


def test_unknown_key_points_at_the_key(tmp_path: Path) -> None:
    text = VALID_TASK.replace("    variance: 1.0\n", "    variance: 1.0\n    lenghtscale: 3\n")
    (msg,) = problems_of(tmp_path, text)
    assert msg.endswith(":13:5: policy.kernel.lenghtscale: unknown key"), msg


def test_unknown_type_lists_installed_and_suggests(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("type: se", "type: sqe"))
    assert ":10:5: policy.kernel: unknown kernel type 'sqe'; installed kernel types:" in msg
    assert "matern" in msg and "did you mean 'se'?" in msg


def test_unknown_plugin_kind_type(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("type: files", "type: filez"))
    assert "demonstrations: unknown interface type 'filez'" in msg and "did you mean 'files'?" in msg


def test_missing_type(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("    type: se\n", ""))
    assert "policy.kernel: missing 'type' of this kernel" in msg


def test_missing_required_field(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("outputs: [x, y]\n", ""))
    assert ":1:1: outputs: required field is missing" in msg


@pytest.mark.parametrize("bad", [".nan", ".inf", "-.inf"])
def test_non_finite_number(tmp_path: Path, bad: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("noise: 0.01", f"noise: {bad}"))
    assert ":13:10: policy.noise: must be a finite number" in msg


@pytest.mark.parametrize("bad", ["0", "-0.5"])
def test_non_positive_number(tmp_path: Path, bad: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("lengthscale: 0.2", f"lengthscale: {bad}"))
    assert ":11:18: policy.kernel.lengthscale: Input should be greater than 0" in msg


def test_string_for_number(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("variance: 1.0", "variance: big"))
    assert "policy.kernel.variance: Input should be a valid number, got 'big'" in msg


def test_list_element_error_has_index(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("lengthscale: 0.2", "lengthscale: [0.2, -1]"))
    assert "policy.kernel.lengthscale[1]: Input should be greater than 0" in msg


def test_unknown_metric(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("coverage95]", "coverage99]"))
    assert "evaluate.metrics[3]: unknown metric 'coverage99'" in msg


def test_several_problems_reported_together(tmp_path: Path) -> None:
    text = VALID_TASK.replace("noise: 0.01", "noise: -1").replace("seed: 1", "seed: one")
    lines = problems_of(tmp_path, text)
    assert len(lines) == 2


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="no such task file"):
        load_task_file(tmp_path / "nope.yaml")


def test_build_error_without_file() -> None:
    with pytest.raises(SpecError) as info:
        validate_component("kernel", {"type": "se", "lengthscale": -1})
    assert info.value.problems == ["lengthscale: Input should be greater than 0, got -1"]


def test_build_unknown_kind() -> None:
    with pytest.raises(SpecError, match="unknown component kind 'kernal'"):
        validate_component("kernal", {"type": "se"})


def test_kernel_columns_by_input_name(tmp_path: Path) -> None:
    text = VALID_TASK.replace("    variance: 1.0\n", "    variance: 1.0\n    active_dims: [phase]\n")
    path = tmp_path / "named.yaml"
    path.write_text(text)
    assert load_task_file(path).policy.kernel.active_dims == [0]
    (msg,) = problems_of(tmp_path, text.replace("[phase]", "[phse]"))
    assert ":13:19: policy.kernel.active_dims[0]: 'phse' is neither a column number nor the name of a task input" in msg


def test_exponent_without_dot_is_a_number(tmp_path: Path) -> None:
    path = tmp_path / "exp.yaml"
    path.write_text(VALID_TASK.replace("noise: 0.01", "noise: 1e-3"))
    assert load_task_file(path).policy.noise == 1e-3


MIXED_TASK = """\
name: mixed
demonstrations: {type: files, paths: [demos/*.npz]}
inputs:
  - {name: phase}
  - {name: size, type: integer}
  - {name: letter, type: categorical, levels: [C, G, N]}
outputs: [y]
policy:
  type: gp
  kernel: KERNEL
evaluate: {protocol: none}
"""


@pytest.mark.parametrize("kernel, message", [
    ("{type: se, active_dims: [7]}", "active_dims [7] out of range for inputs with 3 columns"),
    ("{type: se, lengthscale: [1.0, 2.0], active_dims: [phase]}", "SE has 2 lengthscales but the inputs have 1 columns"),
    ("{type: se3, active_dims: [phase]}", "se3 needs 6 columns"),
    ("{type: compound_symmetry, levels: 2, active_dims: [letter]}", "category codes must be integers in 0..1"),
])
def test_kernel_that_does_not_fit_the_inputs(tmp_path: Path, kernel: str, message: str) -> None:
    (msg,) = problems_of(tmp_path, MIXED_TASK.replace("KERNEL", kernel))
    assert ":10:11: policy.kernel: this kernel does not fit the task's inputs [phase (real), size (integer), " \
           "letter (categorical)], 3 design column(s)" in msg
    assert message in msg


def test_kernel_check_covers_variants(tmp_path: Path) -> None:
    text = MIXED_TASK.replace("KERNEL", "{type: se, active_dims: [phase]}").replace(
        "evaluate: {protocol: none}",
        "evaluate:\n  protocol: leave_one_out\n  variants:\n    bad: {policy: {type: gp, kernel: {type: se, active_dims: [3]}}}")
    (msg,) = problems_of(tmp_path, text)
    assert "evaluate.variants.bad.policy.kernel: this kernel does not fit" in msg


def test_nested_names_are_relative_to_the_enclosing_kernel(tmp_path: Path) -> None:
    kernel = ("{type: product, kernels: [{type: se, active_dims: [phase]}, {type: sum, active_dims: [size, letter], "
              "kernels: [{type: integer, kernel: {type: se}, active_dims: [size]}, "
              "{type: compound_symmetry, active_dims: [letter]}]}]}")
    path = tmp_path / "nested.yaml"
    path.write_text(MIXED_TASK.replace("KERNEL", kernel))
    k = load_task_file(path).policy.kernel.build()
    inner = k.kernels[1]
    assert inner.active_dims == [1, 2]
    assert [c.active_dims for c in inner.kernels] == [[0], [1]]
    assert inner.kernels[1].levels == 3  # levels found through the nesting
    import numpy as np

    X = np.array([[0.2, 3.0, 0.0], [0.7, 4.0, 2.0], [0.5, 3.0, 2.0]])
    Xi = X[:, [1, 2]]  # what the inner sum sees
    ref = k.kernels[0](X) * (inner.kernels[0](Xi) + inner.kernels[1](Xi))
    np.testing.assert_allclose(k(X), ref, rtol=1e-12)
    bad = kernel.replace("{type: integer, kernel: {type: se}, active_dims: [size]}",
                         "{type: se, active_dims: [phase]}")
    (msg,) = problems_of(tmp_path, MIXED_TASK.replace("KERNEL", bad))
    assert "'phase' is not among the columns of the enclosing kernel (size, letter)" in msg


def test_numeric_levels_are_read_as_text(tmp_path: Path) -> None:
    path = tmp_path / "levels.yaml"
    path.write_text(MIXED_TASK.replace("levels: [C, G, N]", "levels: [1, 2, 3.0]")
                    .replace("KERNEL", "{type: compound_symmetry, active_dims: [letter]}"))
    task = load_task_file(path)
    assert task.inputs[2].levels == ["1", "2", "3"]
    assert task.policy.kernel.levels == ["1", "2", "3"]
    assert task.policy.kernel.build().levels == 3


def test_kernel_that_does_not_build_is_reported_as_is(tmp_path: Path) -> None:
    kernel = "{type: integer, warp: {type: uniform, low: 1, high: 3}, kernel: {type: cosine, beta: 4.0}, active_dims: [size]}"
    (msg,) = problems_of(tmp_path, MIXED_TASK.replace("KERNEL", kernel))
    assert ":10:75: policy.kernel.kernel: " in msg  # the kernel that fails, inside the integer kernel
    assert "'beta': initial value 4.0 lies outside its bounds" in msg
    assert "does not fit" not in msg


# --- audit D: input that used to crash or pass silently -------------------------------------


@pytest.mark.parametrize("char, code", [("\x00", "#x0000"), ("\x07", "#x0007"), ("\x1b", "#x001b")])
def test_control_character_is_located(tmp_path: Path, char: str, code: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("name: tiny", f"name: ti{char}ny"))
    assert msg.endswith(f":1:9: (yaml): unacceptable character {code}: a task file is text; NUL and control "
                        "characters other than tab and line breaks are not allowed"), msg
    (msg,) = problems_of(tmp_path, "\x00" + VALID_TASK)
    assert ":1:1: (yaml): unacceptable character #x0000" in msg


@pytest.mark.parametrize("old, new, expected", [
    ("seed: 1", "seed: -1", ":2:7: seed: Input should be greater than or equal to 0, got -1"),
    ("report:\n  plots: false", "report:\n  plots: true\n  dpi: 100000",
     ":20:8: report.dpi: Input should be less than or equal to 1200, got 100000"),
    ("report:", "resample: 1\nreport:", ":18:11: resample: Input should be greater than or equal to 2, got 1"),
    ("report:", "resample: 1000000000\nreport:",
     ":18:11: resample: Input should be less than or equal to 100000, got 1000000000"),
    ("outputs: [x, y]", "outputs: [x, y]\ninputs: []",
     ":7:9: inputs: List should have at least 1 item after validation, not 0"),
])
def test_bounds_of_top_level_numbers(tmp_path: Path, old: str, new: str, expected: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace(old, new))
    assert msg.endswith(expected), msg


@pytest.mark.parametrize("name", ["''", "../../x", "a/b", "..", ".hidden", "'a b'", "x" * 101])
def test_task_name_must_be_a_plain_folder_name(tmp_path: Path, name: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("name: tiny", f"name: {name}"))
    assert ":1:7: name: " in msg and "is not a usable task name" in msg and "runs/<name>" in msg


def test_plain_task_names_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(VALID_TASK.replace("name: tiny", "name: door_2-v1.5"))
    assert load_task_file(path).name == "door_2-v1.5"


INPUTS_TASK = VALID_TASK.replace("outputs: [x, y]", "outputs: [x, y]\ninputs:\nINPUTS")


@pytest.mark.parametrize("inputs, expected", [
    ("  - {name: phase}\n  - {name: phase}",
     ":9:12: inputs[1].name: input 'phase' is already given as inputs[0]; input names must be unique"),
    ("  - {name: phase, levels: [a]}",
     ":8:27: inputs[0].levels: levels are for categorical inputs only; this input is real"),
    ("  - {name: phase}\n  - {name: hand, type: categorical, levels: [a, b, a]}",
     ":9:45: inputs[1].levels: level 'a' is listed twice"),
])
def test_input_list_problems(tmp_path: Path, inputs: str, expected: str) -> None:
    (msg,) = problems_of(tmp_path, INPUTS_TASK.replace("INPUTS", inputs))
    assert expected in msg, msg


EVALUATE = "evaluate:\n  protocol: leave_one_out\n  metrics: [rmse, r2, nlpd, coverage95]\n"


def evaluate_task(lines: str, protocol: str = "leave_one_out") -> str:
    return VALID_TASK.replace(EVALUATE, f"evaluate:\n  protocol: {protocol}\n{lines}")


@pytest.mark.parametrize("options, expected", [
    ("{step: 0}", "evaluate.options.step: Input should be greater than 0, got 0"),
    ("{step: abc}", "evaluate.options.step: Input should be a valid integer, got 'abc'"),
    ("{step: [1, 2]}", "evaluate.options.step: Input should be a valid integer"),
    ("{step: 2.7}", "evaluate.options.step: Input should be a valid integer, got 2.7"),
    ("{max_obs: -5}", "evaluate.options.max_obs: Input should be greater than 0, got -5"),
    ("{max_obs: 0}", "evaluate.options.max_obs: Input should be greater than 0, got 0"),
    ("{via_variance: -1}", "evaluate.options.via_variance: Input should be greater than 0, got -1"),
    ("{stpe: 5}", "evaluate.options.stpe: protocol 'online_adaptation' has no option 'stpe' "
                  "(its options: step, via_variance, max_obs)"),
])
def test_online_adaptation_options(tmp_path: Path, options: str, expected: str) -> None:
    text = evaluate_task(f"  holdout: {{size: [3]}}\n  options: {options}\n", "online_adaptation")
    (msg,) = problems_of(tmp_path, text)
    assert ":18:" in msg and msg.endswith(expected), msg


def test_online_adaptation_good_options(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(evaluate_task("  holdout: {size: [3]}\n  options: {step: 3, via_variance: 1, max_obs: 50}\n",
                                  "online_adaptation"))
    assert load_task_file(path).evaluate.options == {"step": 3, "via_variance": 1, "max_obs": 50}


@pytest.mark.parametrize("protocol, lines, expected", [
    ("leave_one_out", "  options: {foo: 1}\n",
     ":17:18: evaluate.options.foo: protocol 'leave_one_out' has no option 'foo' (its options: within)"),
    ("leave_one_out", "  stratify: [size]\n",
     ":17:13: evaluate.stratify: protocol 'leave_one_out' does not use 'stratify'; remove it (it would be "
     "ignored); protocols that use it: train_test"),
    ("leave_one_out", "  test: [d0]\n", ":17:9: evaluate.test: protocol 'leave_one_out' does not use 'test'"),
    ("leave_one_out", "  test_fraction: 0.3\n", "evaluate.test_fraction: protocol 'leave_one_out' does not use"),
    ("online_adaptation", "  holdout: {size: [3]}\n  variants: {b: {policy: {type: gp, kernel: {type: se}}}}\n",
     "evaluate.variants: protocol 'online_adaptation' does not use 'variants'"),
    ("train_test", "  test: [d0]\n  stratify: [size]\n",
     ":18:13: evaluate.stratify: 'stratify' is for a random split; 'test' already names the test demonstrations"),
])
def test_settings_the_protocol_would_ignore(tmp_path: Path, protocol: str, lines: str, expected: str) -> None:
    (msg,) = problems_of(tmp_path, evaluate_task(lines, protocol))
    assert expected in msg, msg


def test_split_whose_test_part_is_learnt_from(tmp_path: Path) -> None:
    text = evaluate_task("  splits:\n    s: {train: {cat: [a, b]}, test: {cat: [a]}}\n")
    (msg,) = problems_of(tmp_path, text)
    assert ":18:37: evaluate.splits.s.test: demonstrations with cat in ['a'] would be in both the train and " \
           "the test part" in msg
    path = tmp_path / "ok.yaml"  # disjoint values, or different attributes (checked when run)
    path.write_text(evaluate_task("  splits:\n    s: {train: {cat: [b]}, test: {cat: [a]}}\n"
                                  "    t: {train: {cat: [a]}, test: {size: [1]}}\n"))
    assert set(load_task_file(path).evaluate.splits) == {"s", "t"}


# ---------------------------------------------------------------- what run would reject (issue 12)
@pytest.mark.parametrize("fraction, expected", [
    ("0.0", ":17:18: evaluate.test_fraction: Input should be greater than 0, got 0.0"),
    ("1.0", ":17:18: evaluate.test_fraction: Input should be less than 1, got 1.0"),
])
def test_test_fraction_that_leaves_nothing(tmp_path: Path, fraction: str, expected: str) -> None:
    (msg,) = problems_of(tmp_path, evaluate_task(f"  test_fraction: {fraction}\n", "train_test"))
    assert msg.endswith(expected), msg


def test_test_fraction_inside_is_fine(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(evaluate_task("  test_fraction: 0.25\n", "train_test"))
    assert load_task_file(path).evaluate.test_fraction == 0.25


@pytest.mark.parametrize("old, new, expected", [
    ("  optimize: false", "  optimize: false\n  restarts: 99999999999999999999999999999",
     ":15:13: policy.restarts: too large (29 digits): counts, indices and seeds are at most 2**63 - 1"),
    ("  optimize: false", "  optimize: false\n  restarts: 5000",
     ":15:13: policy.restarts: Input should be less than or equal to 1000, got 5000"),
    ("outputs: [x, y]", "outputs: [x, y]\nalign: {type: dtw, n_samples: 1000000}",
     ":7:31: align.n_samples: Input should be less than or equal to 100000, got 1000000"),
    ("seed: 1", "seed: 18446744073709551616",
     ":2:7: seed: too large (20 digits): counts, indices and seeds are at most 2**63 - 1"),
])
def test_absurd_counts(tmp_path: Path, old: str, new: str, expected: str) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace(old, new))
    assert msg.endswith(expected), msg


def test_sane_counts_and_large_seeds_pass(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text(VALID_TASK.replace("seed: 1", f"seed: {2**63 - 1}")
                    .replace("  optimize: false", "  optimize: false\n  restarts: 1000"))
    task = load_task_file(path)
    assert (task.seed, task.policy.restarts) == (2**63 - 1, 1000)


def test_long_values_are_shortened_in_messages(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace("  noise: 0.01", "  noise: " + "x" * 5000))
    assert msg.endswith("(5002 characters)") and len(msg) < 400, msg


def test_relative_pattern_leaving_the_task_folder(tmp_path: Path) -> None:
    (msg,) = problems_of(tmp_path, VALID_TASK.replace('"demos/*.npz"', '"../elsewhere/*.npz"'))
    assert msg.endswith(":5:10: demonstrations.paths: '../elsewhere/*.npz': a relative pattern "
                        "stays inside the task file's folder, so '..' is not allowed; write an absolute path "
                        "(or ~/...) for files elsewhere"), msg


# --- one pass: every problem that is knowable, sorted by position --------------------------------

MANY_PROBLEMS = """\
name: many
colour: blue
demonstrations: {type: files, paths: [demos/*.npz]}
inputs:
  - {name: phase}
  - {name: goal}
  - {name: side, type: categorical, levels: [left, right]}
outputs: [x, y]
policy:
  type: gp
  kernel:
    type: product
    kernels:
      - {type: matern, nu: 2.5, lengthscale: -0.2, active_dims: [phase]}
      - {type: se, lengthscale: [0.3, 0.3, 0.3], active_dims: [goal]}
      - {type: compound_symmetry, levels: 3, active_dims: [side]}
adapt:
  - type: via_points
    points:
      - {input: [1.0, 0.2], output: [0.4, 0.1]}
evaluate:
  protocol: leave_one_out
  metrics: [rmse, rsme]
  options: {bogus: 1}
"""


def test_every_problem_in_one_pass_sorted_by_position(tmp_path: Path) -> None:
    """An unknown key, a bad kernel setting, a kernel/input mismatch (two kernels), a via-point of
    the wrong width, a bad metric name and a protocol option: all in one run (they used to take
    three rounds: schema errors hid the task-level checks, and the first failing kernel of a
    product hid the others)."""
    problems = problems_of(tmp_path, MANY_PROBLEMS)
    expected = [
        ":2:1: colour: unknown key",
        ":14:46: policy.kernel.kernels[0].lengthscale: Input should be greater than 0, got -0.2",
        ":15:9: policy.kernel.kernels[1]: this kernel does not fit the 1 design column(s) it sees [goal (real)]",
        ":16:43: policy.kernel.kernels[2].levels: compound_symmetry kernel has 3 level(s), but input 'side' has 2",
        ":20:17: adapt[0].points[0].input: via-point 0: its input has 2 value(s), but the policy has 3 input",
        ":23:19: evaluate.metrics[1]: unknown metric 'rsme'",
        ":24:20: evaluate.options.bogus: protocol 'leave_one_out' has no option 'bogus'",
    ]
    assert len(problems) == len(expected), problems
    for line, fragment in zip(problems, expected):
        assert fragment in line, (fragment, line)


def test_checks_that_depend_on_an_invalid_input_are_skipped(tmp_path: Path) -> None:
    """With an input's type invalid, the kernels cannot be judged against the inputs (the kernel
    would be checked against a default type the file does not give): only checks independent of
    the inputs run, e.g. the metric names."""
    text = (MANY_PROBLEMS.replace("{name: goal}", "{name: goal, type: reall}")
            .replace("lengthscale: -0.2", "lengthscale: 0.2"))
    problems = problems_of(tmp_path, text)
    assert [p.split(": ", 1)[0].rsplit(":", 2)[1:] for p in problems] == [["2", "1"], ["6", "24"], ["23", "19"],
                                                                         ["24", "20"]], problems
    assert "inputs[1].type: Input should be 'real', 'integer', 'categorical' or 'se3'" in problems[1]


def test_a_missing_required_section_leaves_only_schema_errors(tmp_path: Path) -> None:
    """Without a policy there is no task to check against: only the schema errors are reported
    (documented in docs/getting-started.md)."""
    text = MANY_PROBLEMS.split("policy:")[0] + "evaluate: {metrics: [rsme], colour: 1}\n"
    problems = problems_of(tmp_path, text)
    assert [p.split(": ", 1)[1] for p in problems] == [
        "policy: required field is missing", "colour: unknown key", "evaluate.colour: unknown key"], problems


def test_a_value_set_aside_does_not_invent_problems(tmp_path: Path) -> None:
    """An invalid active_dims is set aside; the kernel would then see every column (the default)
    and mismatch the categorical input: that is not reported, only the real error."""
    text = MANY_PROBLEMS.replace("active_dims: [goal]}", "active_dims: []}").replace(
        "      - {type: compound_symmetry, levels: 3, active_dims: [side]}\n", "")
    text = text.replace("lengthscale: [0.3, 0.3, 0.3]", "lengthscale: 0.3").replace("colour: blue\n", "")
    text = text.replace("lengthscale: -0.2", "lengthscale: 0.2")
    text = text.replace("input: [1.0, 0.2]", "input: [1.0, 0.2, left]").replace("[rmse, rsme]", "[rmse]")
    text = text.replace("  options: {bogus: 1}\n", "")
    (msg,) = problems_of(tmp_path, text)
    assert "policy.kernel.kernels[1].active_dims: active_dims is empty" in msg, msg


def test_locate_message_points_at_a_setting_the_file_writes(tmp_path) -> None:
    from lfdkit.spec.validate import locate_message

    f = tmp_path / "t.yaml"
    f.write_text("name: t\nevaluate:\n  protocol: train_test\n  test_fraction: 0.01\n")
    msg = "evaluate.test_fraction: 0.01 of 3 demonstrations leaves no test demonstration"
    assert locate_message(f, msg) == f"{f}:4:18: {msg}"
    # a setting the file does not write, or a message that names no setting, stays as it is
    assert locate_message(f, "evaluate.stratify: x") == "evaluate.stratify: x"
    assert locate_message(f, "no demonstration files match") == "no demonstration files match"


def test_keys_that_are_not_plain_names_are_not_echoed(tmp_path) -> None:
    f = tmp_path / "t.yaml"
    f.write_text('name: t\nouterkey: 1\n"c\\nd": 2\n"$6$secret:hash": 3\n')
    with pytest.raises(SpecError) as err:
        load_task_file(f)
    text = "\n".join(err.value.problems)
    assert "outerkey: unknown key" in text
    assert "secret" not in text and "c\nd" not in text
    assert text.count("<key>: unknown key") == 2


def test_a_file_with_no_task_field_is_not_a_task_file(tmp_path) -> None:
    f = tmp_path / "t.yaml"
    f.write_text("root:x:0:0:::\ndaemon:*:1:::\n")
    with pytest.raises(SpecError) as err:
        load_task_file(f)
    assert err.value.problems == [f"{f}:1:1: (top level): not an lfdkit task file: none of its 2 top-level key(s) "
                                  "is a task-file field (name, demonstrations, inputs, outputs, policy, ...)"]


def test_an_unknown_kernel_type_does_not_hide_the_other_sections(tmp_path: Path) -> None:
    """An unknown kernel type used to set aside the required policy.kernel, and with it the whole
    policy: only that line was reported. Now a placeholder stands in for it, so the via-point
    width (judged against the inputs) and the metric name are reported in the same pass, sorted
    by position; nothing is said about the kernel's own content or the policy."""
    text = (MANY_PROBLEMS.replace("type: product", "type: sse").replace("colour: blue\n", "")
            .replace("  options: {bogus: 1}\n", ""))
    problems = problems_of(tmp_path, text)
    expected = [
        ":11:5: policy.kernel: unknown kernel type 'sse'; installed kernel types:",
        ":19:17: adapt[0].points[0].input: via-point 0: its input has 2 value(s), but the policy has 3 input",
        ":22:19: evaluate.metrics[1]: unknown metric 'rsme'",
    ]
    assert len(problems) == len(expected), problems
    for line, fragment in zip(problems, expected):
        assert fragment in line, (fragment, line)


def test_an_unknown_kernel_type_in_a_list_is_replaced_in_place(tmp_path: Path) -> None:
    """A product's unknown factor is replaced, not its whole list removed: the other factors'
    schema errors and kernel/input checks are still reported (kernels[2]'s levels against the
    input 'side'), and nothing is said about the product as a whole, which holds the placeholder."""
    text = (MANY_PROBLEMS.replace("{type: se, lengthscale: [0.3, 0.3, 0.3]", "{type: sse, lengthscale: [0.3, 0.3, 0.3]")
            .replace("colour: blue\n", "").replace("  options: {bogus: 1}\n", ""))
    problems = problems_of(tmp_path, text)
    assert [p.split(": ", 2)[1] for p in problems] == [
        "policy.kernel.kernels[0].lengthscale", "policy.kernel.kernels[1]", "policy.kernel.kernels[2].levels",
        "adapt[0].points[0].input", "evaluate.metrics[1]"], problems
    assert "unknown kernel type 'sse'" in problems[1], problems
