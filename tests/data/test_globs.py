"""Bounded glob expansion that stays in the task's folder (lfdkit.data.globs, formats.expand)."""

from __future__ import annotations

import glob
import os
import time
from pathlib import Path

import pytest

from lfdkit.data import globs
from lfdkit.data.formats import expand
from lfdkit.data.globs import glob_files, pattern_problem
from lfdkit.errors import DataError


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    for rel in ["a.csv", "b.npz", ".hidden.csv", "sub/c.csv", "sub/deeper/d.csv", "sub/.h/e.csv",
                "other/x1.csv", "other/x2.txt", "[odd]/f.csv"]:
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("t,x\n0,1\n1,2\n")
    (tmp_path / "linked").symlink_to(tmp_path / "other", target_is_directory=True)
    return tmp_path


@pytest.mark.parametrize("pattern", ["*.csv", "**/*.csv", "**", "sub/**/*.csv", "*/x?.csv", "sub/*/d.csv",
                                     ".*.csv", "sub/.h/*", "[ab].*", "*/*", "a.csv", "nothing/*.csv",
                                     "linked/*", "**/d.csv"])
def test_matches_like_glob(tree: Path, pattern: str) -> None:
    want = sorted(Path(m) for m in glob.glob(str(tree / pattern), recursive=True) if Path(m).is_file())
    assert glob_files(pattern, tree) == want
    absolute = str(tree / pattern)
    assert glob_files(absolute, Path("/nonexistent")) == want


@pytest.mark.parametrize("pattern", ["../x/*.csv", "sub/../../*.csv", "..", "a/../b.csv"])
def test_relative_patterns_stay_in_the_folder(tree: Path, pattern: str) -> None:
    assert pattern_problem(pattern) is not None
    with pytest.raises(DataError, match=r"a relative pattern stays inside the task file's folder"):
        expand([pattern], tree)


def test_absolute_and_home_patterns_may_point_anywhere(tree: Path) -> None:
    assert pattern_problem(str(tree.parent / "x" / ".." / "*.csv")) is None
    assert pattern_problem("~/data/*.csv") is None


def test_recursive_absolute_pattern_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    # the whole file system has far more than 2000 entries; the old code walked all of it
    monkeypatch.setattr(globs, "MAX_GLOB_ENTRIES", 2000)
    start = time.perf_counter()
    with pytest.raises(DataError, match=r"^paths pattern '/\*\*/x\*\.csv' looks at more than 2000 files and "
                                        r"folders \(stopped in /.*\); name the folder to search"):
        expand(["/**/x*.csv"], Path.cwd())
    assert time.perf_counter() - start < 10


def test_default_bound_is_documented() -> None:
    assert globs.MAX_GLOB_ENTRIES == 100_000
    doc = (Path(__file__).parents[2] / "docs" / "data-format.md").read_text()
    assert "100000 files and folders" in doc


def test_wide_relative_pattern_is_bounded_too(tree: Path) -> None:
    with pytest.raises(DataError, match=r"looks at more than 5 files and folders"):
        glob_files("**/*.csv", tree, limit=5)
    assert glob_files("sub/deeper/*.csv", tree, limit=5) == [tree / "sub/deeper/d.csv"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_or_broken_link_matched_by_a_pattern_is_an_error(tmp_path) -> None:
    import os

    from lfdkit.data.globs import glob_files
    from lfdkit.errors import DataError

    (tmp_path / "a.csv").write_text("t\n0\n")
    (tmp_path / "sub.csv").mkdir()  # a folder is simply not a file: left out
    assert [p.name for p in glob_files("*.csv", tmp_path)] == ["a.csv"]
    os.mkfifo(tmp_path / "b.csv")
    with pytest.raises(DataError, match="b.csv is not a regular file"):
        glob_files("*.csv", tmp_path)
    os.unlink(tmp_path / "b.csv")
    os.symlink(tmp_path / "gone", tmp_path / "c.csv")
    with pytest.raises(DataError, match="c.csv is a broken link"):
        glob_files("*.csv", tmp_path)
