"""``lfdkit run A.yaml B.yaml --jobs 2``: whole task files as jobs, each into OUT/<task name>,
the same reports as one run each; problems of every file reported before anything runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lfdkit import cli


def _second(task_file: Path) -> Path:
    other = task_file.with_name("task2.yaml")
    other.write_text(task_file.read_text().replace("name: tiny", "name: tiny2").replace("seed: 1", "seed: 2"))
    return other


@pytest.mark.slow
def test_several_tasks_as_jobs_match_single_runs(task_file, tmp_path, capsys):
    other = _second(task_file)
    assert cli.main(["run", str(task_file), str(other), "--out", str(tmp_path / "many"), "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    assert out.count(": ok -> ") == 2
    assert cli.main(["run", str(other), "--out", str(tmp_path / "single"), "--quiet"]) == 0
    many = json.loads((tmp_path / "many" / "tiny2" / "report.json").read_text())
    single = json.loads((tmp_path / "single" / "report.json").read_text())
    assert many["metrics"] == single["metrics"]
    assert (tmp_path / "many" / "tiny" / "report.json").is_file()


def test_every_file_is_validated_before_anything_runs(task_file, tmp_path, capsys):
    other = _second(task_file)
    other.write_text(other.read_text().replace("type: se", "type: sqe"))
    bad = task_file.with_name("bad.yaml")
    bad.write_text(task_file.read_text().replace("name: tiny", "name: tiny3").replace("outputs: [x, y]", "outputs: []"))
    status = cli.main(["run", str(task_file), str(other), str(bad), "--out", str(tmp_path / "many")])
    err = capsys.readouterr().err
    assert status == cli.EXIT_USER_ERROR
    assert "task2.yaml" in err and "sqe" in err and "bad.yaml" in err
    assert not (tmp_path / "many").exists()


def test_two_files_with_one_name_are_refused(task_file, tmp_path, capsys):
    copy = task_file.with_name("copy.yaml")
    copy.write_text(task_file.read_text())
    assert cli.main(["run", str(task_file), str(copy), "--out", str(tmp_path / "many")]) == cli.EXIT_USER_ERROR
    assert "several task files have the name tiny" in capsys.readouterr().err
