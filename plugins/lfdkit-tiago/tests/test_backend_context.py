"""The backend's narrow context (lfdkit.context.ExecutionContext): the target angle comes from the
demonstrations' declared attributes, never from another component's settings, and every file
goes through the run's outputs API, registered before it is written."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("lfdkit")

from lfdkit.plugin import ExecutionContext, RunOutputs  # noqa: E402
from lfdkit.inputs import InputSchema, Variable  # noqa: E402
from lfdkit.runfolder import RUN_MARKER, RunFolder  # noqa: E402
from lfdkit_tiago.door_task import AnalyticDoorPolicy  # noqa: E402
from lfdkit_tiago.spec import TiagoBackendSpec  # noqa: E402

SMALL = dict(door_radii=[0.5], duration_s=2.5, settle_s=0.5, frames=1, image_size=(64, 48))


def _context(tmp_path: Path, **attributes: object) -> ExecutionContext:
    return ExecutionContext(inputs=InputSchema([Variable("phase")]), outputs=("x", "z", "theta"),
                            files=RunOutputs(directory=tmp_path), attributes=attributes)


def _targets(monkeypatch) -> list[float]:
    """Stop at the first simulation, recording the door target it was given."""
    import lfdkit_tiago.backend as backend

    seen: list[float] = []

    def stop(policy, cfg, *args, **kwargs):
        seen.append(cfg.door.target_angle_deg)
        raise RuntimeError("stop")

    monkeypatch.setattr(backend, "run_door", stop)
    return seen


def test_the_target_angle_comes_from_the_demonstrations_attributes(tmp_path: Path, monkeypatch) -> None:
    seen = _targets(monkeypatch)
    with pytest.raises(RuntimeError, match="stop"):
        TiagoBackendSpec(door_radii=[0.5]).build().execute(AnalyticDoorPolicy(0.5),
                                                           _context(tmp_path, target_angle=math.radians(60)))
    assert seen == [60.0]  # rounded to 1e-9 deg: radians(60) in degrees is 59.99999999999999


def test_the_backend_never_reads_another_components_settings(tmp_path: Path, monkeypatch) -> None:
    """It used to read ``context.task.demonstrations.target_angle_deg`` (the interface's setting)."""
    seen = _targets(monkeypatch)
    ctx = SimpleNamespace(task=SimpleNamespace(outputs=["x", "z", "theta"],
                                               demonstrations=SimpleNamespace(target_angle_deg=30.0)),
                          outputs=("x", "z", "theta"), attributes={})
    with pytest.raises(RuntimeError, match="stop"):
        TiagoBackendSpec(door_radii=[0.5]).build().execute(AnalyticDoorPolicy(0.5), ctx)
    assert seen == [80.0]  # the documented default, not the interface's 30
    with pytest.raises(RuntimeError, match="stop"):
        TiagoBackendSpec(door_radii=[0.5], target_angle_deg=45.0).build().execute(
            AnalyticDoorPolicy(0.5), _context(tmp_path, target_angle=math.radians(60)))
    assert seen[-1] == 45.0  # the backend's own setting wins


@pytest.mark.slow  # one short door simulation
def test_a_write_failing_half_way_leaves_a_true_file_list(tmp_path: Path, monkeypatch) -> None:
    """The frames and the first plot were written straight into the folder and recorded only after
    the last plot: a failure in between left files the marker did not list (and a rerun refused)."""
    import lfdkit_tiago.admittance_plot as admittance_plot

    def broken(path, params=None, **kw):
        Path(path).write_bytes(b"half a png")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(admittance_plot, "plot_role_adaptation", broken)
    out = tmp_path / "run"
    folder = RunFolder(out, "door")
    folder.begin()
    folder.prepare()
    ctx = ExecutionContext(inputs=InputSchema([Variable("phase")]), outputs=("x", "z", "theta"),
                           files=RunOutputs(folder), attributes={"target_angle": math.radians(60)},
                           rng=np.random.default_rng(0))
    with pytest.raises(Exception, match="No space left"):
        TiagoBackendSpec(**SMALL).build().execute(AnalyticDoorPolicy(0.6, target_deg=60.0), ctx)
    folder.close("failed", "disk full")
    recorded = set(json.loads((out / RUN_MARKER).read_text())["files"])
    on_disk = {p.name for p in out.iterdir() if not p.name.startswith(".lfdkit-run")}
    assert on_disk and on_disk <= recorded, f"written but not recorded: {on_disk - recorded}"
    assert "tiago_door_angle.png" in recorded and any(n.startswith("tiago_door_r0.5_") for n in recorded)
    assert "tiago_admittance.png" not in on_disk  # the half-written plot never got its name
