"""The command line (lfdkit.cli): exit codes, one-line errors, no tracebacks, nothing written on error."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from lfdkit import __version__
from tests.core.test_plugins import lfdkit_cli

REPO = Path(__file__).resolve().parents[2]


def assert_user_error(res, *fragments: str) -> None:
    assert res.returncode != 0
    text = res.stdout + res.stderr
    assert "Traceback" not in text
    for f in fragments:
        assert f in text, text


def test_version() -> None:
    res = lfdkit_cli("--version")
    assert res.returncode == 0 and res.stdout.strip() == f"lfdkit {__version__}"


def test_schema_is_json() -> None:
    res = lfdkit_cli("schema")
    schema = json.loads(res.stdout)
    assert "policy" in schema["properties"] and "outputs" in schema["required"]


def test_validate_ok_and_bad(task_file: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(task_file.read_text().replace("noise: 0.01", "noise: -1"))
    res = lfdkit_cli("validate", str(task_file), str(bad))
    assert res.returncode == 1
    assert f"{task_file}: ok" in res.stdout
    assert f"{bad}:13:10: policy.noise: Input should be greater than 0, got -1" in res.stdout


def test_run_bad_task_writes_nothing(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("type: se", "type: nope"))
    out = tmp_path / "out"
    res = lfdkit_cli("run", str(task_file), "--out", str(out))
    assert_user_error(res, "policy.kernel: unknown kernel type 'nope'")
    assert not out.exists()


def test_run_nan_in_demonstrations(task_file: Path, demo_dir: Path, tmp_path: Path) -> None:
    bad = dict(np.load(demo_dir / "d2.npz"))
    bad["y"][17] = np.nan
    before = {p.name: p.read_bytes() for p in demo_dir.iterdir()}
    np.savez(demo_dir / "d2.npz", **bad)
    out = tmp_path / "out"
    res = lfdkit_cli("run", str(task_file), "--out", str(out))
    assert_user_error(res, "d2", "y")
    assert not out.exists()
    assert {p.name for p in demo_dir.iterdir()} == set(before)


def test_run_missing_output_channel(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("outputs: [x, y]", "outputs: [x, z]"))
    res = lfdkit_cli("run", str(task_file), "--out", str(tmp_path / "out"))
    assert_user_error(res, "lacks what the task needs: a channel for output 'z'")
    assert not (tmp_path / "out").exists()


def test_debug_shows_traceback(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("type: se", "type: nope"))
    res = lfdkit_cli("--debug", "run", str(task_file), "--out", str(tmp_path / "o"))
    assert res.returncode != 0 and "Traceback" in res.stderr


def test_out_is_a_file(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "file.txt"
    out.write_text("mine")
    res = lfdkit_cli("run", str(task_file), "--out", str(out))
    assert_user_error(res, "not a folder")
    assert out.read_text() == "mine"


def test_run_small_task_outputs(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("plots: false", "plots: true"))
    out = tmp_path / "out"
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--seed", "3")
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["task"] == "tiny" and report["seed"] == 3 and report["lfdkit_version"] == __version__
    assert set(report["timings_s"]) >= {"acquire", "learn", "evaluate", "report"}
    assert len(report["metrics"]["r2_per_fold"]) == 4
    for png in ("demonstrations.png", "policy.png", "path_xy.png", "heldout.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_handwriting_task_end_to_end(tmp_path: Path) -> None:
    """The README's main example: LASA GShape, leave-one-demonstration-out over all 7."""
    shutil.copy(REPO / "tasks" / "handwriting.yaml", tmp_path / "handwriting.yaml")
    out = tmp_path / "out"
    res = lfdkit_cli("run", "handwriting.yaml", "--out", str(out), "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "report.json").read_text())["metrics"]
    assert len(m["r2_per_fold"]) == 7
    assert m["r2"] >= 0.94
    assert 0.85 <= m["coverage95"] <= 1.0
    import lfdkit

    policy = lfdkit.load_policy(out / "policy")
    p = policy.predict(np.linspace(0, 1, 5)[:, None])
    assert p.mean.shape == (5, 2) and np.all(p.var > 0)


def test_out_folder_with_user_files_is_refused(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    res = lfdkit_cli("run", str(task_file), "--out", str(out))
    assert_user_error(res, "not an lfdkit run")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_previous_run_folder_is_reused(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet").returncode == 0
    assert lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet").returncode == 0


def test_negative_seed_on_the_command_line(task_file: Path, tmp_path: Path) -> None:
    res = lfdkit_cli("run", str(task_file), "--out", str(tmp_path / "out"), "--seed", "-1")
    assert_user_error(res, "argument --seed: expected a whole number >= 0, got '-1'")
    assert not (tmp_path / "out").exists()
    import lfdkit
    from lfdkit.errors import LfdkitError

    with pytest.raises(LfdkitError, match="seed: expected a whole number >= 0, got -1"):
        lfdkit.run(task_file, out=tmp_path / "out", seed=-1)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["abc", "-2", "1.5"])
def test_bad_threads_variable(task_file: Path, tmp_path: Path, value: str) -> None:
    res = lfdkit_cli("run", str(task_file), "--out", str(tmp_path / "out"), env={"LFDKIT_THREADS": value})
    assert_user_error(res, "LFDKIT_THREADS: expected a whole number of threads >= 0 (0: torch's default), "
                           f"got '{value}'")
    assert res.returncode == 2 and not (tmp_path / "out").exists()


def test_out_below_a_file(task_file: Path, tmp_path: Path) -> None:
    res = lfdkit_cli("run", str(task_file), "--out", str(task_file / "sub" / "deeper"))
    assert_user_error(res, f"{task_file} is a file, not a folder, so it cannot hold the output folder")
    assert task_file.is_file()


FAILING_EVALUATION = ("evaluate:\n  protocol: leave_one_out\n",
                      "evaluate:\n  protocol: train_test\n  test: [d0, d1, d2, d3]\n")


@pytest.mark.slow
def test_failed_run_into_a_previous_run_folder(task_file: Path, tmp_path: Path) -> None:
    """The previous run's outputs are removed first: a failed run leaves no stale report.json beside its
    new policy/, the folder stays an lfdkit run folder (reused next time), and the user's files stay."""
    good = task_file.read_text().replace("plots: false", "plots: true")
    task_file.write_text(good)
    out = tmp_path / "out"
    assert lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet").returncode == 0
    assert (out / "policy.png").exists() and (out / "report.json").exists()
    (out / "notes.txt").write_text("mine")
    task_file.write_text(good.replace(*FAILING_EVALUATION))
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet")
    assert_user_error(res, "the training set is empty")
    assert not (out / "report.json").exists() and not (out / "policy.png").exists()
    assert not (out / "report.html").exists()  # the previous run's page goes with its report
    assert (out / "policy").is_dir() and (out / "notes.txt").read_text() == "mine"
    marker = json.loads((out / ".lfdkit-run.json").read_text())
    assert marker["artifacts"] == ["policy/"]
    task_file.write_text(good.replace("plots: true", "plots: false"))
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["artifacts"] == ["policy/", "report.html"]
    assert sorted(p.name for p in out.iterdir()) == [".lfdkit-run.json", "notes.txt", "policy", "report.html",
                                                    "report.json"]


@pytest.mark.slow
def test_default_run_folder_is_reused_after_a_failed_run(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace(*FAILING_EVALUATION))
    res = lfdkit_cli("run", "task.yaml", "--quiet", cwd=tmp_path)
    assert_user_error(res, "the training set is empty")
    assert (tmp_path / "runs" / "tiny" / ".lfdkit-run.json").is_file()
    task_file.write_text(task_file.read_text().replace(FAILING_EVALUATION[1], FAILING_EVALUATION[0]))
    res = lfdkit_cli("run", "task.yaml", "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "runs" / "tiny" / "report.json").is_file()


def test_previous_outputs_outside_the_folder_are_never_removed(task_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "precious.txt").write_text("keep")
    (out / ".lfdkit-run.json").write_text(json.dumps({"artifacts": ["../precious.txt", "/etc/hostname", "."]}))
    res = lfdkit_cli("run", str(task_file), "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "precious.txt").read_text() == "keep" and (out / "report.json").is_file()


def test_task_name_is_not_a_path(task_file: Path, tmp_path: Path) -> None:
    task_file.write_text(task_file.read_text().replace("name: tiny", "name: ../../escaped"))
    res = lfdkit_cli("run", "task.yaml", "--quiet", cwd=tmp_path)
    assert_user_error(res, "task.yaml:1:7: name: ", "is not a usable task name")
    assert not (tmp_path / "runs").exists() and not (tmp_path.parent / "escaped").exists()


def test_validate_data_finds_what_the_file_alone_cannot(task_file: Path, tmp_path: Path) -> None:
    """``validate --data`` loads the demonstrations: an output no demonstration records passes
    plain validation and fails with --data (exit 1, one line at the setting, no traceback); the
    matching file is still 'ok'."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(task_file.read_text().replace("outputs: [x, y]", "outputs: [x, z]"))
    plain = lfdkit_cli("validate", str(bad))
    assert plain.returncode == 0 and f"{bad}: ok" in plain.stdout
    res = lfdkit_cli("validate", "--data", str(task_file), str(bad))
    assert res.returncode == 1 and "Traceback" not in res.stdout + res.stderr
    assert f"{task_file}: ok" in res.stdout and f"{bad}: ok" not in res.stdout
    assert (f"{bad}:6:14: outputs[1]: demonstrations 'd0', 'd1', 'd2', 'd3' (4 of 4) have no channel 'z' "
            "(channels found: x, y)") in res.stdout


def test_validate_caps_the_problems_of_one_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from lfdkit.cli import MAX_PROBLEM_LINES, main

    f = tmp_path / "many.yaml"
    f.write_text("name: t\n" + "".join(f"unknown_{i}: 1\n" for i in range(500)))
    assert main(["validate", str(f)]) == 1
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == MAX_PROBLEM_LINES + 1
    assert lines[-1].startswith(f"{f}: ") and "more problem(s) not shown" in lines[-1]
