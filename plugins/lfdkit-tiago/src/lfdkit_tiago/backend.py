"""Runtime object of the ``pybullet_tiago`` backend: runs the door task for each radius.

Interface (documented on :class:`lfdkit_tiago.spec.TiagoBackendSpec`)::

    TiagoDoorBackend(config: dict).execute(policy, context) -> dict[str, number | list]

``context`` is the run's :class:`lfdkit.context.ExecutionContext` (or, used on its own, a mapping
with ``out_dir``, ``artifacts``, ``progress``, ``outputs``, ``attributes``). Every file goes
into the run folder through ``context.files`` (registered before it is written): frames are
rendered into a scratch folder and copied in, plots are written into ``context.files.file(name)``.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .admittance import AdmittanceParams
from .door import DoorParams
from .door_task import OUTPUTS, DoorRunConfig, DoorRunResult, run_door
from .stiffness_schedule import StiffnessScheduleParams


def _get(context: Any, name: str, default: Any = None) -> Any:
    if context is None:
        return default
    if isinstance(context, Mapping):
        return context.get(name, default)
    return getattr(context, name, default)


def _progress_fn(progress: Any) -> Callable[[float, str], None] | None:
    if progress is None:
        return None
    if callable(progress):
        return progress
    note = getattr(progress, "note", None)
    if callable(note):
        last = {"decile": -1}

        def _note(frac: float, msg: str) -> None:
            d = int(frac * 10)
            if d != last["decile"]:
                last["decile"] = d
                note(f"{100 * frac:3.0f}% {msg}")

        return _note
    return None


def _target_from_attributes(context: Any) -> float | None:
    """The door's target angle (deg) from the demonstrations' common attribute ``target_angle``
    (rad; ``synthetic_door`` records it on every demonstration), None without one. Rounded to
    1e-9 deg, so that 80 deg read back from radians is 80 exactly."""
    value = _get(_get(context, "attributes"), "target_angle")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return round(math.degrees(float(value)), 9)


def _outputs_of(context: Any) -> Any:
    """The run's outputs API (``context.files``), or, for a mapping context with ``out_dir``, one
    over that plain folder that collects the names in ``context["artifacts"]`` (a list); None
    when there is nowhere to write."""
    files = _get(context, "files")
    if files is not None:
        return files
    out_dir = _get(context, "out_dir")
    if out_dir is None:
        return None
    from lfdkit.plugin import RunOutputs

    names = _get(context, "artifacts")
    return RunOutputs(directory=Path(out_dir), names=names if isinstance(names, list) else None)


class TiagoDoorBackend:
    """Opens one door per configured radius; see the spec for the config keys."""

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.config = dict(config)
        self.last_results: list[DoorRunResult] = []

    def run_configs(self, target_deg: float) -> list[DoorRunConfig]:
        c = self.config
        adm = dict(c.get("admittance") or {})
        adm.pop("stability_test", None)
        stiff = dict(c.get("stiffness") or {})
        schedule = (StiffnessScheduleParams(**{k: v for k, v in stiff.items() if k != "mode"})
                    if stiff.get("mode") == "variance" else None)
        configs = []
        for r in c.get("door_radii", [0.55]):
            door = DoorParams(radius=float(r), hinge_damping=c.get("hinge_damping", 3.0),
                              hinge_friction=c.get("hinge_friction", 0.2), mass=c.get("door_mass", 8.0),
                              handle_height=c.get("handle_height", 0.9), target_angle_deg=target_deg)
            configs.append(DoorRunConfig(
                door=door, admittance=AdmittanceParams(**adm) if adm else DoorRunConfig().admittance,
                duration=c.get("duration_s", 6.0), settle=c.get("settle_s", 2.0),
                control_hz=c.get("control_hz", 240.0), adapt_period=c.get("adapt_period_s", 0.25),
                torso_height=c.get("torso_height", 0.2), kinematics=c.get("kinematics", "pytorch_kinematics"),
                policy_samples=c.get("policy_samples", 401), frames=c.get("frames", 4),
                image_size=tuple(c.get("image_size", (320, 240))), arc_retarget=c.get("arc_retarget", True),
                stiffness=schedule,
            ))
        return configs

    @staticmethod
    def output_columns(policy: Any, context: Any = None) -> list[int] | None:
        """Columns of ``policy``'s outputs holding x, z, theta: by the policy's ``output_names``,
        else by the task's ``outputs`` (``context.outputs``); None when neither names them.

        Raises ValueError naming the missing outputs (before any simulation is started)."""
        names = getattr(policy, "output_names", None)
        where = "the policy's outputs"
        if names is None:
            names = _get(context, "outputs")  # ExecutionContext.outputs: the task's outputs
            where = "the task's outputs"
        if names is None:
            return None
        names = [str(n) for n in names]
        missing = [o for o in OUTPUTS if o not in names]
        if missing:
            raise ValueError(
                f"{where} {names} lack {', '.join(missing)}: pybullet_tiago executes a hand policy with the "
                f"outputs x, z (m) and theta (rad) (the convention of synthetic_door); use outputs: [x, z, theta]")
        return [names.index(o) for o in OUTPUTS]

    def execute(self, policy: Any, context: Any = None) -> dict[str, Any]:
        """Run the door task(s); returns the metrics dict (see the spec docstring)."""
        columns = self.output_columns(policy, context)
        files = _outputs_of(context)
        target = self.config.get("target_angle_deg") or _target_from_attributes(context) or 80.0
        adapt = _get(context, "adapt")
        if not callable(adapt) and self.config.get("via_points"):
            adapt = self.via_point_adapter(policy, float(self.config.get("via_variance", 1e-5)), columns=columns)
        progress = _progress_fn(_get(context, "progress"))
        results: list[DoorRunResult] = []
        configs = self.run_configs(float(target))
        with tempfile.TemporaryDirectory(prefix="lfdkit-tiago-") as scratch:
            frames_dir = Path(scratch) if files is not None else None  # rendered here, then copied in
            for i, cfg in enumerate(configs):
                def prog(frac: float, msg: str, i: int = i) -> None:
                    if progress is not None:
                        progress((i + frac) / len(configs), f"r={cfg.door.radius:g} m: {msg}")

                results.append(run_door(policy, cfg, frames_dir, adapt=adapt if callable(adapt) else None,
                                        progress=prog, tag=f"_r{cfg.door.radius:g}", columns=columns))
            self.last_results = results  # per-tick logs of the last execute (benchmarks/stiffness.py)
            metrics = self._metrics(results, configs)
            if files is not None:
                for f in (f for r in results for f in r.frames):
                    files.copy_in(f)  # registered, then written under a temporary name, then moved
                self._plots(results, configs, files)
        return metrics

    @staticmethod
    def via_point_adapter(policy: Any, variance: float, max_obs: int = 40,
                          columns: list[int] | None = None) -> Callable[[np.ndarray, np.ndarray], Any]:
        """adapt(phases (k,), poses (k, 3)) -> the policy conditioned on (at most max_obs) observations.

        ``poses`` are (x, z, theta); ``columns`` are the policy's output columns of x, z, theta (None:
        0, 1, 2): the via-points are given in the policy's own output order."""
        from lfdkit.adaptation.via_points import ViaPointPolicy, ViaPoints

        cols = list(range(len(OUTPUTS))) if columns is None else list(columns)
        if sorted(cols) != list(range(len(OUTPUTS))):
            raise ValueError(f"via_points: true conditions every output of the policy on the observed hand pose, "
                             f"so its outputs must be exactly x, z, theta (in any order); x, z, theta are its "
                             f"output columns {cols}")

        def adapt(phases: np.ndarray, poses: np.ndarray) -> Any:
            idx = np.unique(np.linspace(0, len(phases) - 1, min(len(phases), max_obs)).round().astype(int))
            Y = np.empty((len(idx), len(OUTPUTS)))
            Y[:, cols] = np.asarray(poses)[idx]
            # ViaPointPolicy only reads its base policy, so no deep copy per call is needed
            return ViaPointPolicy(policy, ViaPoints(np.asarray(phases)[idx, None], Y, variance))

        return adapt

    @staticmethod
    def _metrics(results: list[DoorRunResult], configs: list[DoorRunConfig]) -> dict[str, Any]:
        first = results[0].metrics()
        ticks = np.concatenate([r.tick_ms for r in results])
        cascade = np.concatenate([r.cascade_ms for r in results])
        errors = [abs(r.door_angle_deg - r.door_target_deg) for r in results]
        return {
            "door_angle_deg": first["door_angle_deg"],
            "door_target_deg": first["door_target_deg"],
            "door_error_deg_max": float(max(errors)),
            "door_radii_m": [c.door.radius for c in configs],
            "door_angle_deg_per_radius": [r.door_angle_deg for r in results],
            "door_reached_per_radius": [bool(e < 5.0) for e in errors],
            "door_radius_fit_m_per_radius": [r.radius_fit if r.radius_fit is not None else math.nan for r in results],
            "ee_tracking_rmse_m": float(max(r.ee_tracking_rmse_m for r in results)),
            "ee_tracking_rmse_m_per_radius": [r.ee_tracking_rmse_m for r in results],
            "setpoint_tracking_rmse_m": float(max(r.setpoint_tracking_rmse_m for r in results)),
            "peak_force_n": float(max(r.peak_force_n for r in results)),
            "force_integral_n_s": float(max(r.force_integral_n_s for r in results)),
            "force_integral_n_s_per_radius": [r.force_integral_n_s for r in results],
            "joint_limit_violations": int(sum(r.joint_limit_violations for r in results)),
            "wbc_tick_median_ms": float(np.median(ticks)),
            "wbc_tick_p95_ms": float(np.percentile(ticks, 95)),
            "wbc_cascade_median_ms": float(np.median(cascade)),
            "policy_adaptations": int(sum(r.adapted for r in results)),
            "execute_wall_s": float(sum(r.wall_s for r in results)),
        }

    @staticmethod
    def _plots(results: list[DoorRunResult], configs: list[DoorRunConfig], files: Any) -> list[str]:
        """``tiago_door_angle.png`` and ``tiago_admittance.png``, written through ``files``
        (:class:`lfdkit.context.RunOutputs`); their names."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .admittance_plot import plot_role_adaptation

        fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for r, c in zip(results, configs):
            ax[0].plot(r.time_s, r.angle_deg, label=f"r = {c.door.radius:g} m")
            ax[1].plot(r.time_s, r.force_n, label=f"r = {c.door.radius:g} m")
        ax[0].axhline(configs[0].door.target_angle_deg, color="k", ls=":", label="target")
        ax[0].set_ylabel("door angle [deg]")
        ax[0].legend(fontsize=8)
        ax[1].set_ylabel("|F_ext| at the hand [N]")
        ax[1].set_xlabel("t [s]")
        fig.tight_layout()
        try:
            with files.file("tiago_door_angle.png") as path:
                fig.savefig(path, dpi=90, format="png")
        finally:
            plt.close(fig)
        with files.file("tiago_admittance.png") as path:
            plot_role_adaptation(path, configs[0].admittance)
        return ["tiago_door_angle.png", "tiago_admittance.png"]
