"""``lfdkit suggest`` (lfdkit.suggest): the ranking equals an independent refit, works on real,
integer and categorical variables, refuses bad input in one line (exit 2) and writes into a run
folder without touching the user's files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as skk

import lfdkit
from lfdkit.cli import main
from lfdkit.inputs import InputSchema, Variable
from lfdkit.suggest import rank

TASK = """\
name: tinyletters
seed: 0
demonstrations: {type: files, paths: ["demos/*.npz"]}
inputs:
  - {name: phase, type: real}
  - {name: size, type: integer}
  - {name: letter, type: categorical, levels: [A, B, C]}
outputs: [x]
resample: 15
policy:
  type: gp
  optimize: false
  noise: 0.01
  kernel:
    type: product
    kernels:
      - {type: se, lengthscale: 0.2, active_dims: [phase]}
      - {type: se, lengthscale: 1.0, active_dims: [size]}
      - {type: compound_symmetry, shared_variance: 0.3, category_variance: 1.0, active_dims: [letter]}
evaluate: {protocol: none}
report: {plots: false}
"""


@pytest.fixture
def letters_task(tmp_path: Path) -> Path:
    """Letters A and B at sizes 2 and 3 (no demonstration of C, none at other sizes)."""
    from lfdkit.data.demonstration import Demonstration
    from lfdkit.data.formats import write_npz

    folder = tmp_path / "demos"
    folder.mkdir()
    rng = np.random.default_rng(1)
    for letter, shift in (("A", 0.0), ("B", 1.0)):
        for size in (2, 3):
            t = np.linspace(0.0, 1.0, 30)
            x = size * np.sin(2 * np.pi * t + shift) + 0.02 * rng.standard_normal(30)
            write_npz(Demonstration(name=f"{letter}{size}", t=t, channels={"x": x},
                                    attrs={"size": size, "letter": letter}), folder / f"{letter}{size}.npz")
    path = tmp_path / "task.yaml"
    path.write_text(TASK)
    return path


def _suggest(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["suggest", *args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


# ---------------------------------------------------------------------------- numerics (rank)
def test_rank_equals_a_scikit_learn_refit_with_the_candidate_added() -> None:
    """The score of each candidate is 1 - (mean variance over the region after a GP with the
    same hyperparameters is refitted on the data plus the candidate's inputs) / (mean variance
    now), computed here with scikit-learn."""
    rng = np.random.default_rng(0)
    X = np.column_stack([np.tile(np.linspace(0, 1, 20), 2), np.repeat([0.45, 0.85], 20)])
    Y = np.sin(3 * X[:, :1]) * X[:, 1:] + 0.01 * rng.standard_normal((40, 1))
    ls, noise = np.array([0.2, 0.3]), 0.01
    policy = lfdkit.build("policy", {"type": "gp", "noise": noise, "optimize": False, "kernel": {
        "type": "product", "kernels": [{"type": "se", "lengthscale": float(ls[0]), "active_dims": [0]},
                                       {"type": "se", "lengthscale": float(ls[1]), "active_dims": [1]}]}})
    policy.fit(X, Y)
    policy.input_schema = InputSchema([Variable("phase"), Variable("radius")])
    candidates, region, samples, grid = [0.35, 0.45, 0.65, 0.95], [0.4, 0.6, 0.8], 9, 11
    rows = rank(policy, "radius", candidates, region, {}, samples=samples, grid=grid)

    def sk(data: np.ndarray) -> GaussianProcessRegressor:
        k = skk.ConstantKernel(1.0, "fixed") * skk.RBF(ls, "fixed")
        return GaussianProcessRegressor(k, alpha=noise, optimizer=None).fit(data, np.zeros(len(data)))

    phase = np.linspace(0, 1, grid)
    XR = np.column_stack([np.tile(phase, len(region)), np.repeat(region, grid)])
    _, s_now = sk(X).predict(XR, return_std=True)
    expected = {}
    for c in candidates:
        XC = np.column_stack([np.linspace(0, 1, samples), np.full(samples, c)])
        _, s_after = sk(np.vstack([X, XC])).predict(XR, return_std=True)
        expected[c] = 1 - np.mean(s_after**2) / np.mean(s_now**2)
    for r in rows:
        assert r["score"] == pytest.approx(expected[r["value"]], rel=1e-6)
    assert [r["value"] for r in rows] == sorted(candidates, key=lambda c: -expected[c])
    assert [r["rank"] for r in rows] == [1, 2, 3, 4]
    assert rows[-1]["value"] == 0.45  # demonstrated already


# ------------------------------------------------------------------- integer and categorical
def test_categorical_variable_ranks_the_undemonstrated_letter_first(
        letters_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s1"
    code, stdout, err = _suggest(capsys, str(letters_task), "--variable", "letter", "--candidates", "A,B,C",
                                 "--at", "size=2", "--out", str(out))
    assert code == 0, err
    data = json.loads((out / "suggest.json").read_text())
    assert [r["value"] for r in data["ranking"]][0] == "C"
    assert data["ranking"][0]["score"] > 2 * data["ranking"][-1]["score"]
    assert data["at"] == {"size": 2}
    assert "| 1 | C |" in stdout
    for name in ("suggest.json", "suggest.csv", "suggest.md", "suggest.png", ".lfdkit-run.json"):
        assert (out / name).is_file()
    csv_lines = (out / "suggest.csv").read_text().splitlines()
    assert csv_lines[0].startswith("rank,letter,score") and csv_lines[1].startswith("1,C,")


def test_integer_variable_ranks_an_undemonstrated_size_first(
        letters_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "s2"
    code, _, err = _suggest(capsys, str(letters_task), "--variable", "size", "--candidates", "2,3,5",
                            "--region", "2,3,4,5", "--at", "letter=A", "--out", str(out))
    assert code == 0, err
    data = json.loads((out / "suggest.json").read_text())
    ranking = data["ranking"]
    assert ranking[0]["value"] == 5 and isinstance(ranking[0]["value"], int)
    assert {r["value"] for r in ranking[1:]} == {2, 3}
    assert data["region"] == [2, 3, 4, 5]


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, message", [
    (["--variable", "colour", "--candidates", "1"], "--variable colour: not a real, integer or categorical input"),
    (["--variable", "phase", "--candidates", "0.5", "--at", "size=2", "--at", "letter=A"], "--variable phase"),
    (["--variable", "letter", "--candidates", "A,Z", "--at", "size=2"], "'Z' is not a level of 'letter'"),
    (["--variable", "letter", "--candidates", "A,B,A", "--at", "size=2"], "a value is given twice"),
    (["--variable", "letter", "--candidates", "A,C"], "--at: give a value of every other task input (size)"),
    (["--variable", "size", "--candidates", "2,2.5", "--at", "letter=A"], "'2.5' is not a whole number"),
    (["--variable", "size", "--candidates", "2,x", "--at", "letter=A"], "'x' is not a number"),
    (["--variable", "size", "--candidates", "2,4", "--at", "letter=A,B"], "one value of 'letter'"),
    (["--variable", "size", "--candidates", "2,4", "--at", "letter"], "expected OTHER=VALUE"),
    (["--variable", "size", "--candidates", "2,4", "--at", "letter=A", "--grid", "1"], "at least 2"),
    (["--variable", "size", "--candidates", "2,4", "--at", "letter=A", "--grid", "100000"], "joint prediction rows"),
])
def test_bad_input_is_one_line_at_exit_2(letters_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         args: list[str], message: str) -> None:
    out = tmp_path / "never"
    code, _, err = _suggest(capsys, str(letters_task), *args, "--out", str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert message in lines[0]
    assert not out.exists()  # refused before any folder is made


# ----------------------------------------------------------------------------- run folder
def test_nothing_of_the_users_is_overwritten(letters_task: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "suggest.md").write_text("my notes\n")
    args = [str(letters_task), "--variable", "letter", "--candidates", "A,C", "--at", "size=2"]
    code, _, err = _suggest(capsys, *args, "--out", str(mine))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert (mine / "suggest.md").read_text() == "my notes\n"
    assert sorted(p.name for p in mine.iterdir()) == ["suggest.md"]

    # beside other files with --allow-existing: they are kept; the same name is still refused
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("keep\n")
    code, _, err = _suggest(capsys, *args, "--out", str(other), "--allow-existing")
    assert code == 0, err
    assert (other / "notes.txt").read_text() == "keep\n" and (other / "suggest.json").is_file()
    code, _, err = _suggest(capsys, *args, "--out", str(mine), "--allow-existing")
    assert code == 2 and "suggest.md" in err and (mine / "suggest.md").read_text() == "my notes\n"


def test_rerun_replaces_its_own_outputs_and_a_failed_run_keeps_them(
        letters_task: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    scratch = tmp_path / "scratch"  # where the policy is fitted (temporary folders)
    scratch.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(scratch))
    out = tmp_path / "run"
    args = [str(letters_task), "--variable", "letter", "--at", "size=2", "--out", str(out)]
    assert _suggest(capsys, *args, "--candidates", "A,C")[0] == 0
    assert _suggest(capsys, *args, "--candidates", "B,C")[0] == 0
    assert [r["value"] for r in json.loads((out / "suggest.json").read_text())["ranking"]] == ["C", "B"]
    # a run that fails while fitting leaves the previous suggestion in place
    letters_task.write_text(TASK.replace("demos/*.npz", "missing/*.npz"))
    code, _, err = _suggest(capsys, *args, "--candidates", "A,C")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert [r["value"] for r in json.loads((out / "suggest.json").read_text())["ranking"]] == ["C", "B"]
    assert list(scratch.iterdir()) == []  # no temporary fit left behind, after success or failure
