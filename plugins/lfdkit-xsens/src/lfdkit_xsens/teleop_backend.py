"""Runtime object of the ``teleop`` backend (plumbing: runs, files, metrics)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from lfdkit.plugin import DataError, Demonstration, write_npz

from lfdkit_xsens.teleop_spec import TeleopMotionSpec, TeleopSpec


def _motion(m: TeleopMotionSpec, base_dir: Path | None = None):
    from lfdkit_xsens import motion as gen
    from lfdkit_xsens.commands import load_motion

    if m.recording is not None:
        path = Path(m.recording)
        if not path.is_absolute():
            if base_dir is None:
                raise DataError(f"teleop: recording {m.recording!r} is relative and there is no task file "
                                "folder to resolve it against; give an absolute path")
            path = Path(base_dir) / path
        if not path.is_file():
            raise DataError(f"teleop: recording {path}: no such file")
        return load_motion(path)
    model = gen.HumanModel(m.height_m)
    if m.generate == "spiral":
        return gen.spiral(model, duration=m.duration_s or 10.0)
    return gen.walk(model, duration=m.duration_s or 20.0)


def robot_demonstration(a: dict[str, np.ndarray], name: str) -> Demonstration:
    """The robot's side of a run as a demonstration: TCP position (base frame, m) and base
    pose (world, m and rad) per tick."""
    ch = {f"tcp_{c}": a["ee"][:, j] for j, c in enumerate("xyz")}
    ch.update({"base_x": a["base"][:, 0], "base_y": a["base"][:, 1], "base_yaw": np.unwrap(a["base"][:, 2])})
    units = {k: "m" for k in ch}
    units.update({"base_yaw": "rad", "t": "s"})
    return Demonstration(name=name, t=a["t"], channels=ch, attrs={"source": "teleop"}, units=units)


class TeleopBackend:
    def __init__(self, spec: TeleopSpec) -> None:
        self.spec = spec

    def execute(self, policy: Any, context: Any) -> dict[str, Any]:
        """Run every motion; ``policy`` is not used (the robot runs from the recording)."""
        from lfdkit_xsens.mvnx import write_mvnx
        from lfdkit_xsens.teleop import Push, TeleopConfig, run_teleop
        from lfdkit_xsens.teleop_report import animate_run, plot_run, teleop_metrics

        files = getattr(context, "files", None)
        metrics: dict[str, Any] = {"load_average_1min_start": os.getloadavg()[0]}
        worst_p99, missed, ticks = 0.0, 0.0, 0.0
        for m in self.spec.motions:
            motion = _motion(m, context.base_dir)
            push = None if m.push is None else Push(m.push.start_s, m.push.duration_s, tuple(m.push.force_n))
            cfg = TeleopConfig(realtime=self.spec.realtime, push=push, side=self.spec.side)
            log, _corr = run_teleop(motion, cfg)
            a = log.arrays()
            pw = None if push is None else (push.start_s, push.duration_s)
            res = teleop_metrics(a, 1.0 / cfg.rate_hz, cfg.admittance.k_min, cfg.admittance.k_max, pw)
            metrics.update({f"{m.name}_{k}": v for k, v in res.items()})
            worst_p99 = max(worst_p99, res["tick_p99_ms"])
            missed += res["missed_deadlines"]
            ticks += res["ticks"]
            if files is not None:
                with tempfile.TemporaryDirectory() as tmp:
                    made = plot_run(a, tmp, m.name, pw, 1.0 / cfg.rate_hz)
                    if self.spec.animation:
                        made.append(animate_run(a, Path(tmp) / f"teleop_{m.name}.gif"))
                    made.append(write_mvnx(motion, Path(tmp) / f"teleop_{m.name}_human.mvnx", label=m.name))
                    made.append(write_npz(robot_demonstration(a, f"teleop_{m.name}_robot"),
                                          Path(tmp) / f"teleop_{m.name}_robot.npz"))
                    made.append(Path(tmp) / f"teleop_{m.name}_metrics.json")
                    made[-1].write_text(json.dumps(res, indent=1) + "\n")
                    for f in made:
                        with files.file(f.name) as path:
                            Path(path).write_bytes(Path(f).read_bytes())
        metrics.update({"tick_p99_ms_worst": worst_p99, "missed_deadlines": missed, "control_ticks": ticks,
                        "load_average_1min_end": os.getloadavg()[0]})
        return metrics
