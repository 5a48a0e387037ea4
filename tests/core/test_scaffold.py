"""lfdkit init (lfdkit.scaffold): a commented task file and two example recordings that run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import lfdkit
from lfdkit.data.formats import read
from lfdkit.errors import LfdkitError
from lfdkit.scaffold import init_project


def test_init_writes_a_task_that_validates(tmp_path: Path) -> None:
    root = tmp_path / "proj"
    written = init_project(root)
    assert sorted(p.relative_to(root).as_posix() for p in written) == [
        "demos/reach-1.csv", "demos/reach-2.csv", "task.yaml"]
    task = lfdkit.load_task(root / "task.yaml")
    assert task.demonstrations.type == "files"
    assert [i.name for i in task.inputs] == ["phase", "goal_y"]
    assert "#" in (root / "task.yaml").read_text()  # commented
    demo = read(root / "demos" / "reach-1.csv")
    assert demo.units["x"] == "m" and "goal_y" in demo.attrs


def test_init_refuses_a_folder_that_is_not_empty(tmp_path: Path) -> None:
    root = tmp_path / "proj"
    root.mkdir()
    (root / "mine.txt").write_text("keep me")
    with pytest.raises(LfdkitError, match="not an empty folder"):
        init_project(root)
    assert sorted(p.name for p in root.iterdir()) == ["mine.txt"]
    assert (root / "mine.txt").read_text() == "keep me"


def test_init_into_an_empty_folder_is_fine(tmp_path: Path) -> None:
    assert len(init_project(tmp_path)) == 3


@pytest.mark.slow
def test_cli_init_then_run(tmp_path: Path) -> None:
    root = tmp_path / "proj"
    r = subprocess.run([sys.executable, "-m", "lfdkit", "init", str(root)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "task.yaml" in r.stdout
    report = lfdkit.run(root / "task.yaml", out=tmp_path / "out", progress=False)
    assert set(report["metrics"]) >= {"rmse", "r2", "nlpd", "coverage95"}
    again = subprocess.run([sys.executable, "-m", "lfdkit", "init", str(root)], capture_output=True, text=True)
    assert again.returncode != 0 and "Traceback" not in again.stderr
    assert again.stderr.strip().count("\n") == 0
