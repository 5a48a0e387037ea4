"""One input encoder (lfdkit.inputs.InputSchema): the pipeline, Dataset.design, the kernel check
and the plots make design matrices the same way, and a numeric input never gets codes invented
from the dataset at hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lfdkit
from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.data.formats import write_npz
from lfdkit.errors import DataError
from lfdkit.inputs import InputSchema, Variable
from lfdkit.spec.kernelcheck import dry_design


def _demo(name: str, **attrs: object) -> Demonstration:
    t = np.linspace(0.0, 1.0, 5)
    return Demonstration(name=name, t=t, channels={"y": np.sin(t), "code": np.array([0, 1, 1, 0, 2.0])},
                         attrs=attrs)


def test_a_real_input_from_a_text_attr_is_refused_not_coded_per_dataset() -> None:
    """It was coded by the sorted distinct values of whatever dataset was encoded: a held-out 'C'
    alone became 0, the code 'A' had in training."""
    schema = InputSchema([Variable("phase"), Variable("letter")])
    with pytest.raises(DataError, match=r"demonstration 'c'.*real input 'letter' is a number.*text 'C'.*categorical"):
        schema.design(Dataset([_demo("c", letter="C")]), ["y"])


def test_a_run_with_a_text_attr_for_a_real_input_fails_with_one_line(tmp_path: Path) -> None:
    """The run used to succeed with leave-one-out R² of -15 on half the folds."""
    (tmp_path / "demos").mkdir()
    for k in range(4):
        t = np.linspace(0, 1, 15)
        sign = 1.0 if k % 2 == 0 else -1.0
        write_npz(Demonstration(name=f"d{k}", t=t, channels={"y": sign * np.sin(np.pi * t)},
                                attrs={"letter": "AB"[k % 2]}), tmp_path / "demos" / f"d{k}.npz")
    (tmp_path / "task.yaml").write_text(
        'name: s\ndemonstrations: {type: files, paths: ["demos/*.npz"]}\n'
        "inputs: [{name: phase}, {name: letter}]\noutputs: [y]\n"
        "policy: {type: gp, kernel: {type: se, lengthscale: [0.2, 1.0]}, noise: 0.001, optimize: false}\n"
        "evaluate: {protocol: leave_one_out, metrics: [r2]}\nreport: {plots: false}\n")
    with pytest.raises(DataError, match="declare the input categorical"):
        lfdkit.run(tmp_path / "task.yaml", out=tmp_path / "out")


def test_dataset_design_goes_through_the_schema() -> None:
    data = Dataset([_demo("a", size=2, letter="G"), _demo("b", size=3, letter="C")])
    X, Y = data.design(["phase", "size", "letter"], ["y"], levels={"letter": ["C", "G"]}, integers=["size"])
    schema = InputSchema([Variable("phase"), Variable("size", "integer"), Variable("letter", "categorical", ("C", "G"))])
    X2, Y2 = schema.design(data, ["y"])
    np.testing.assert_array_equal(X, X2)
    np.testing.assert_array_equal(Y, Y2)
    assert X[:5, 2].tolist() == [1.0] * 5 and X[5:, 2].tolist() == [0.0] * 5
    # what a mapping encodes to, row for row
    np.testing.assert_array_equal(schema.encode({"phase": data[0].phase, "size": 2, "letter": "G"}), X[:5])
    with pytest.raises(DataError, match="demonstration 'a': integer input 'size' has the non-integer"):
        Dataset([_demo("a", size=2.5)]).design(["size"], ["y"], integers=["size"])


def test_a_categorical_channel_must_hold_level_codes() -> None:
    schema = InputSchema([Variable("code", "categorical", ("u", "v", "w"))])
    assert schema.design(Dataset([_demo("a")]), ["y"])[0][:, 0].tolist() == [0, 1, 1, 0, 2]
    two = InputSchema([Variable("code", "categorical", ("u", "v"))])
    with pytest.raises(DataError, match=r"demonstration 'a': categorical input 'code'.*codes 0\.\.1.*2\.0 at sample 4"):
        two.design(Dataset([_demo("a")]), ["y"])


def test_the_kernel_checks_dry_design_is_the_encoders_example() -> None:
    class Spec:  # a task file's VariableSpec
        def __init__(self, name: str, type: str = "real", levels: list[str] | None = None):
            self.name, self.type, self.levels = name, type, levels

    specs = [Spec("phase"), Spec("size", "integer"), Spec("letter", "categorical", ["C", "G", "N", "S"]),
             Spec("pose", "se3")]
    schema = InputSchema.from_specs(specs)
    X = dry_design(specs)
    np.testing.assert_array_equal(X, schema.example())
    assert X.shape == (4, 9)
    schema.check_design(X)  # valid values of every variable
    assert sorted(set(X[:, 2].tolist())) == [0, 1, 2, 3]


def test_describe_reads_an_encoded_row_back() -> None:
    schema = InputSchema([Variable("phase"), Variable("size", "integer"), Variable("letter", "categorical", ("C", "G")),
                          Variable("pose", "se3")])
    row = schema.encode({"phase": 0.25, "size": 3, "letter": "G", "pose": [0.1, 0, 0, 1.0, 2.0, 0.5]})[0]
    assert schema.describe(row, skip=["phase"]) == "size=3, letter=G, pose=(0.1, 0, 0, 1, 2, 0.5)"
