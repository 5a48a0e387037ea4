"""lfdkit.context: the one output API (names registered before they are written) and the
backend's narrow ExecutionContext."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lfdkit.context import ExecutionContext, RunOutputs, common_attributes
from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.errors import LfdkitError
from lfdkit.inputs import InputSchema, Variable
from lfdkit.runfolder import RUN_MARKER, RunFolder


def _prepared(tmp_path: Path) -> RunFolder:
    folder = RunFolder(tmp_path / "run", "t")
    folder.begin()
    folder.prepare()
    return folder


def test_a_file_is_in_the_marker_before_it_is_written(tmp_path: Path) -> None:
    folder = _prepared(tmp_path)
    outputs = RunOutputs(folder)
    with outputs.file("plot.png") as path:
        marker = json.loads((folder.path / RUN_MARKER).read_text())
        assert "plot.png" in marker["artifacts"] and not (folder.path / "plot.png").exists()
        path.write_bytes(b"png")
    assert (folder.path / "plot.png").read_bytes() == b"png"
    assert outputs.names == folder.artifacts == ["plot.png"]
    folder.close("succeeded")


def test_a_failed_write_leaves_neither_the_file_nor_its_name(tmp_path: Path) -> None:
    folder = _prepared(tmp_path)
    outputs = RunOutputs(folder)
    with pytest.raises(RuntimeError), outputs.file("half.png") as path:
        path.write_bytes(b"ha")
        raise RuntimeError("disk full")
    folder.close("failed", "disk full")
    assert not (folder.path / "half.png").exists()
    marker = json.loads((folder.path / RUN_MARKER).read_text())
    assert "half.png" not in marker["artifacts"] and "half.png" not in marker["files"]
    assert [p.name for p in folder.path.iterdir() if not p.name.startswith(".lfdkit-run")] == []


def test_a_claimed_name_is_recorded_when_the_run_ends(tmp_path: Path) -> None:
    folder = _prepared(tmp_path)
    target = RunOutputs(folder).claim("frames/")
    target.mkdir()
    (target / "f0.png").write_bytes(b"f")
    folder.close("failed", "stopped half-way")  # the writer never finished: still recorded
    marker = json.loads((folder.path / RUN_MARKER).read_text())
    assert "frames/f0.png" in marker["files"]


def test_outside_a_run_names_are_collected_and_files_written_atomically(tmp_path: Path) -> None:
    names: list[str] = []
    outputs = RunOutputs(directory=tmp_path, names=names)
    with outputs.file("a.csv") as path:
        path.write_text("1\n")
    src = tmp_path / "elsewhere.bin"
    src.write_bytes(b"x")
    assert outputs.copy_in(src, "b.bin") == "b.bin"
    with outputs.folder("sub") as d:
        (d / "c.txt").write_text("c")
    assert names == ["a.csv", "b.bin", "sub/"]
    assert (tmp_path / "a.csv").read_text() == "1\n" and (tmp_path / "sub" / "c.txt").read_text() == "c"
    for bad in ("../x", "/abs"):
        with pytest.raises(LfdkitError, match="not a name an output may have"):
            outputs.claim(bad)


def test_the_execution_context_is_frozen_and_its_attributes_are_the_common_ones(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 3)
    data = Dataset([Demonstration(name=f"d{k}", t=t, channels={"x": t},
                                  attrs={"target_angle": 1.4, "radius": 0.4 + 0.1 * k}) for k in range(2)])
    attrs = common_attributes(data)
    assert dict(attrs) == {"target_angle": 1.4}
    ctx = ExecutionContext(inputs=InputSchema([Variable("phase")]), outputs=("x",),
                           files=RunOutputs(directory=tmp_path), attributes=attrs)
    assert ctx.out_dir == tmp_path
    with pytest.raises(AttributeError):
        ctx.outputs = ("y",)  # type: ignore[misc]
    with pytest.raises(TypeError):
        ctx.attributes["radius"] = 1.0  # type: ignore[index]
