"""The runtime backend: execute(policy, context) with a mapping context, files and metrics."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("lfdkit")

from lfdkit_tiago.door_task import AnalyticDoorPolicy  # noqa: E402
from lfdkit_tiago.spec import TiagoBackendSpec  # noqa: E402


class _Progress:
    def __init__(self):
        self.notes = []

    def note(self, text):
        self.notes.append(text)


def test_execute_opens_the_door_and_writes_frames(tmp_path):
    spec = TiagoBackendSpec(door_radii=[0.5], duration_s=2.5, settle_s=0.5, frames=1, image_size=(64, 48),
                            target_angle_deg=60.0)
    artifacts: list[str] = []
    prog = _Progress()
    metrics = spec.build().execute(AnalyticDoorPolicy(0.6, target_deg=60.0),
                                   {"out_dir": tmp_path, "artifacts": artifacts, "progress": prog})
    assert abs(metrics["door_angle_deg"] - 60.0) < 5.0 and metrics["door_target_deg"] == 60.0
    assert metrics["joint_limit_violations"] == 0
    for key in ("ee_tracking_rmse_m", "peak_force_n", "wbc_tick_median_ms", "wbc_tick_p95_ms"):
        assert metrics[key] >= 0.0
    assert "tiago_door_angle.png" in artifacts and "tiago_admittance.png" in artifacts
    assert all((tmp_path / a).exists() for a in artifacts)
    assert prog.notes


class _Swapped:
    """A policy learnt with outputs [theta, x, z]: the same poses, in another column order."""

    def __init__(self, base):
        self.base = base

    def predict(self, Xs):
        r = self.base.predict(Xs)
        r.mean, r.var = r.mean[:, [2, 0, 1]], r.var[:, [2, 0, 1]]
        return r


class _Plain:
    """A learnt policy: no output_names (the task's outputs name its columns)."""

    def __init__(self, base):
        self.predict = base.predict


@pytest.mark.parametrize("outputs, missing", [(["x", "y"], "z, theta"), (["x", "y", "theta"], "z")])
def test_policy_without_the_needed_outputs_fails_before_simulating(outputs, missing, monkeypatch):
    """[x, y, theta] used to run silently with y as z; [x, y] failed deep inside the run."""
    import lfdkit_tiago.backend as backend

    monkeypatch.setattr(backend, "run_door", lambda *a, **k: pytest.fail("simulation started"))
    spec = TiagoBackendSpec(door_radii=[0.5])
    with pytest.raises(ValueError, match=rf"outputs \[.*\] lack {missing}.*x, z, theta"):
        spec.build().execute(_Plain(AnalyticDoorPolicy(0.5)), {"outputs": outputs})


def test_outputs_in_another_order_are_picked_by_name_also_for_via_points():
    from lfdkit_tiago.backend import TiagoDoorBackend
    from lfdkit_tiago.door_task import PolicyGrid

    base = AnalyticDoorPolicy(0.5)
    swapped = _Swapped(base)
    cols = TiagoDoorBackend.output_columns(swapped, {"outputs": ["theta", "x", "z"]})
    assert cols == [1, 2, 0]
    g0, g1 = PolicyGrid(base, 11), PolicyGrid(swapped, 11, cols)
    assert abs(g0.mean - g1.mean).max() == 0.0
    # via-points observed as (x, z, theta) are handed to the policy in its own output order
    adapt = TiagoDoorBackend.via_point_adapter(swapped, 1e-8, columns=cols)
    s = [0.2, 0.5]
    poses = PolicyGrid(base, 11)
    obs = [poses(v)[0] + [0.01, 0.0, 0.0] for v in s]
    new = adapt(s, obs)
    assert np.allclose(new.via.outputs[:, cols], obs)  # column theta first, then x, z
    with pytest.raises(ValueError, match="exactly x, z, theta"):
        TiagoDoorBackend.via_point_adapter(swapped, 1e-8, columns=[0, 2, 3])
