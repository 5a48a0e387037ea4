"""TIAGo opens a door in PyBullet following a learnt hand policy through admittance + WBC.

Sequence: the arm is placed (kinematic IK through the cascade) at a pre-grasp in
front of the handle, approaches it physically, the gripper closes and a point
constraint holds the TCP on the handle bar (the hand may turn about the bar).
Then, for t in [0, duration], the policy's mean hand pose at phase s = t / duration
(task frame of :mod:`lfdkit_tiago.door`), slew-rate limited, is the reference x_d;
the role-adaptive admittance turns x_d and the measured wrist wrench into the
set-point x0; the cascade (limits > self-collision > position + tilt > yaw > torso >
elbow) tracks x0.  Every ``adapt_period`` seconds the hand position (forward
kinematics) is observed: the door radius is fitted and, with ``arc_retarget``, the
reference is moved onto the observed arc at the policy's angle; the observations are
also handed to an optional ``adapt`` callable that may return a new policy
(via-points, thesis 6.6.1).  The run ends when the door reaches the target angle
(or after ``settle`` s more).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pybullet as p

from . import so3
from .admittance import AdmittanceParams, RoleAdaptiveAdmittance
from .controller import UpperBodyController
from .door import DoorParams, DoorSim, arc_pose, fit_door_radius, grasp_rotation, task_to_world, world_to_task
from .kinematics import HOME_Q
from .sim import TiagoSim, connect
from .stiffness_schedule import StiffnessSchedule, StiffnessScheduleParams

OUTPUTS = ("x", "z", "theta")

#: admittance tuned for the door: a heavier virtual mass keeps the coupled robot-door loop
#: stable; satisfies (5.40) (see tests/test_spec.py)
DOOR_ADMITTANCE = AdmittanceParams(mass=5.0, inertia=0.5, zeta=1.2, k_min=60.0, k_max=600.0, k_min_rot=6.0,
                                   k_max_rot=60.0, c1=10.0, c2=0.5, c3=10.0, c4=0.15, f_thresh=25.0, tau_thresh=6.0)


@dataclass
class DoorRunConfig:
    """Run parameters (times in s, rates in Hz)."""

    door: DoorParams = field(default_factory=DoorParams)
    admittance: AdmittanceParams = DOOR_ADMITTANCE
    duration: float = 6.0  # policy phase 0 -> 1
    settle: float = 2.0
    control_hz: float = 240.0
    adapt_period: float = 0.25
    ft_cutoff_hz: float = 15.0
    torso_height: float = 0.2
    frames: int = 4
    image_size: tuple[int, int] = (320, 240)
    stop_at_target: bool = True
    arc_retarget: bool = True  # re-target the policy's (x, z) onto the observed door arc at its theta
    policy_samples: int = 401  # phases in [0, 1] at which the policy is evaluated; the reference interpolates
    kinematics: str = "pytorch_kinematics"  # or "pybullet": TCP pose/Jacobian source in the control tick
    max_hand_speed: float = 0.4  # m/s, slew limit of the reference (x, z): a jumping policy mean is smoothed
    max_hand_rate: float = 1.0  # rad/s, slew limit of the reference theta
    leash: float = 0.05  # m, the set-point x0 is kept within this distance of the measured TCP
    stiffness: StiffnessScheduleParams | None = None  # None: constant leader stiffness (the admittance's k_max)


@dataclass
class DoorRunResult:
    """Metrics (see :meth:`metrics`) and per-tick logs."""

    door_angle_deg: float
    door_target_deg: float
    ee_tracking_rmse_m: float
    setpoint_tracking_rmse_m: float
    peak_force_n: float
    joint_limit_violations: int
    ticks: int
    tick_ms: np.ndarray
    cascade_ms: np.ndarray
    frames: list[str]
    observed_phase: np.ndarray
    observed_pose: np.ndarray
    adapted: int
    reached: bool
    radius_fit: float | None
    wall_s: float
    limit_excursion: np.ndarray = field(default_factory=lambda: np.zeros(8))  # (8,) max beyond hard limits
    time_s: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) per tick
    angle_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) door angle
    force_n: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) |F_ext|
    phase: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) policy phase s
    stiffness_n_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) translational k(t), N/m
    stiffness_rot: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (T,) rotational k(t), N m/rad
    schedule: StiffnessSchedule | None = None  # the variance schedule (grid, variances, K*), if any

    @property
    def force_integral_n_s(self) -> float:
        """Integral of |F_ext| over the run (trapezoid over the ticks), N s."""
        f = np.asarray(self.force_n, float)
        if f.size < 2:
            return 0.0
        dt = float(self.time_s[1] - self.time_s[0])
        return float(dt * (f.sum() - 0.5 * (f[0] + f[-1])))

    def metrics(self) -> dict[str, Any]:
        """Flat dict of numbers (and lists) for the lfdkit report."""
        return {
            "door_angle_deg": self.door_angle_deg,
            "door_target_deg": self.door_target_deg,
            "door_error_deg": abs(self.door_angle_deg - self.door_target_deg),
            "door_reached": bool(self.reached),
            "ee_tracking_rmse_m": self.ee_tracking_rmse_m,
            "setpoint_tracking_rmse_m": self.setpoint_tracking_rmse_m,
            "peak_force_n": self.peak_force_n,
            "joint_limit_violations": self.joint_limit_violations,
            "control_ticks": self.ticks,
            "wbc_tick_median_ms": float(np.median(self.tick_ms)) if self.tick_ms.size else 0.0,
            "wbc_tick_p95_ms": float(np.percentile(self.tick_ms, 95)) if self.tick_ms.size else 0.0,
            "policy_adaptations": self.adapted,
            "door_radius_fit_m": float(self.radius_fit) if self.radius_fit is not None else float("nan"),
        }


class PolicyGrid:
    """The policy mean on a phase grid, interpolated: pose (3,) and d pose / d phase (3,)."""

    def __init__(self, policy: Any, n: int = 401, columns: list[int] | None = None) -> None:
        self.s = np.linspace(0.0, 1.0, n)
        res = policy.predict(self.s[:, None])
        mean = np.asarray(res.mean, float).reshape(n, -1)
        names = getattr(policy, "output_names", None)
        if names is not None:
            missing = [o for o in OUTPUTS if o not in list(names)]
            if missing:
                raise ValueError(f"door policy outputs {list(names)} lack {', '.join(missing)} (needs x, z, theta)")
            columns = [list(names).index(o) for o in OUTPUTS]
        if columns is not None:
            if max(columns) >= mean.shape[1]:
                raise ValueError(f"door policy predicts {mean.shape[1]} outputs, but x, z, theta are its "
                                 f"outputs {columns} (0-based)")
            mean = mean[:, columns]
        if mean.shape[1] != 3:
            raise ValueError(f"door policy must predict 3 outputs (x, z, theta), got {mean.shape[1]}")
        if not np.all(np.isfinite(mean)):
            raise ValueError("door policy predicts non-finite hand poses (NaN/inf)")
        self.mean = mean
        self.dmean = np.gradient(mean, self.s, axis=0)

    def __call__(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        s = float(np.clip(s, 0.0, 1.0))
        return (np.array([np.interp(s, self.s, self.mean[:, k]) for k in range(3)]),
                np.array([np.interp(s, self.s, self.dmean[:, k]) for k in range(3)]))


def _render(cid: int, path: Path, size: tuple[int, int], target: np.ndarray) -> str:
    """Headless TinyRenderer frame of the scene, seen from the front-left, saved as PNG."""
    w, h = size
    look = (0.5 * np.asarray(target)).tolist()
    look[2] = 0.75
    view = p.computeViewMatrixFromYawPitchRoll(look, 2.5, 15.0, -28.0, 0.0, 2, physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(55.0, w / h, 0.05, 10.0, physicsClientId=cid)
    img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[:, :, :3]
    from PIL import Image

    Image.fromarray(rgb).save(path)
    return str(path)


def _ik(ctrl: UpperBodyController, pos: np.ndarray, R: np.ndarray, iters: int = 300, dt: float = 0.05) -> float:
    """Kinematic IK through the cascade (no physics): returns the final position error [m]."""
    sim = ctrl.sim
    ctrl.set_ee_target(pos, R)
    q = sim.q()
    err = np.inf
    for _ in range(iters):
        qd, _res, _t = ctrl.tick()
        q = np.clip(q + qd * dt, sim.q_lower, sim.q_upper)
        sim.reset_q(q)
        e = ctrl.pose.error(ctrl.state())
        err = float(np.linalg.norm(e[:3]))
        if err < 1e-4 and np.linalg.norm(e[3:]) < 1e-3:
            break
    return err


class WristForceEstimator:
    """External wrench on the TCP from the wrist F/T joint: bias removal, frame change, low-pass.

    F_ext = -(f - f_bias) in world axes (PyBullet reports the reaction on the sensor);
    the gravity torque bias turns with the hand about the vertical axis; torques are
    moved from the sensor to the TCP.
    """

    def __init__(self, sim: TiagoSim, cutoff_hz: float, dt: float) -> None:
        self.sim = sim
        self.a = 1.0 - math.exp(-2 * math.pi * cutoff_hz * dt)
        self.bias = np.zeros(6)
        self.yaw0 = 0.0
        self.value = np.zeros(6)

    def calibrate(self) -> None:
        self.bias = self.sim.wrist_wrench()
        R = self.sim.link_pose("wrist_ft_link")[1]
        self.yaw0 = math.atan2(R[1, 0], R[0, 0])
        self.value = np.zeros(6)

    def update(self, tcp_pos: np.ndarray) -> np.ndarray:
        raw = self.sim.wrist_wrench()
        ps, R = self.sim.link_pose("wrist_ft_link")
        yaw = math.atan2(R[1, 0], R[0, 0])
        tb = so3.rot_z(yaw - self.yaw0) @ self.bias[3:]
        f = -(raw[:3] - self.bias[:3])
        tau_s = -(raw[3:] - tb)
        tau = tau_s - np.cross(tcp_pos - ps, f)
        self.value = self.value + self.a * (np.concatenate([f, tau]) - self.value)
        return self.value.copy()


def run_door(policy: Any, cfg: DoorRunConfig, out_dir: Path | None = None,
             adapt: Callable[[np.ndarray, np.ndarray], Any] | None = None,
             progress: Callable[[float, str], None] | None = None, tag: str = "",
             debug: Callable[[dict], None] | None = None,
             on_tick: Callable[[UpperBodyController], None] | None = None,
             columns: list[int] | None = None) -> DoorRunResult:
    """Open the door of ``cfg.door`` with ``policy``; see the module docstring.

    Args:
        policy: ``predict(Xs (n, 1) phases) -> .mean (n, 3) [x m, z m, theta rad]``.
        columns: the columns of ``.mean`` holding x, z, theta (None: the first three, or by
            the policy's ``output_names``); also used for the policies ``adapt`` returns.
        out_dir: where the rendered frames go (None: no frames).
        adapt: ``adapt(phases (k,), poses (k, 3)) -> new policy``; None: plain policy.
        progress: ``progress(fraction, message)``.
        debug: called every 48 ticks with a dict of internals; on_tick: called after
            every control tick with the controller (its ``last_state`` is this tick's
            WBC state; used by ``benchmarks/wbc.py`` to time other solvers on it).
    """
    wall0 = time.perf_counter()
    grid = PolicyGrid(policy, cfg.policy_samples, columns)  # a policy of the wrong shape fails before PyBullet starts
    schedule = None
    if cfg.stiffness is not None:  # the learnt policy's own variance (not an adapted one's)
        var = np.asarray(policy.predict(grid.s[:, None]).var, float).reshape(len(grid.s), -1)
        cols = ([list(policy.output_names).index(o) for o in OUTPUTS] if getattr(policy, "output_names", None)
                is not None else columns if columns is not None else [0, 1, 2])
        schedule = StiffnessSchedule(grid.s, var[:, cols], cfg.stiffness)
    cid = connect()
    try:
        return _run(cid, grid, cfg, out_dir, adapt, progress, tag, wall0, debug, on_tick, columns, schedule)
    finally:
        p.disconnect(cid)


def _run(cid, grid, cfg, out_dir, adapt, progress, tag, wall0, debug=None, on_tick=None, columns=None,
         schedule=None) -> DoorRunResult:
    dt = 1.0 / cfg.control_hz
    p.setTimeStep(dt, physicsClientId=cid)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    p.createMultiBody(0, plane, physicsClientId=cid)
    q0 = HOME_Q.copy()
    q0[0] = cfg.torso_height
    sim = TiagoSim(cid, fixed_base=True, q0=q0)
    door = DoorSim(cid, cfg.door)
    lay = door.layout
    for link in range(-1, p.getNumJoints(sim.body, physicsClientId=cid)):  # the grasp is a constraint
        for dl in (-1, 0, 1):
            p.setCollisionFilterPair(sim.body, door.body, link, dl, 0, physicsClientId=cid)
    ctrl = UpperBodyController(sim, torso_ref=cfg.torso_height, split_yaw=True, kinematics=cfg.kinematics)
    R_grasp = grasp_rotation(lay)  # TCP x into the door, z up: a side grasp of the vertical bar
    pre = lay.grasp + 0.10 * lay.pull
    # elbow reference: out to the right and level with the shoulder (posture of level 5)
    ctrl.elbow.p_ref = np.array([0.0, -0.35, 0.55 + cfg.torso_height])
    err = _ik(ctrl, pre, R_grasp)
    if err > 0.01:
        raise RuntimeError(f"pre-grasp pose out of reach (IK error {err:.3f} m) for door radius {cfg.door.radius} m")
    ctrl.elbow.p_ref = ctrl.state().elbow_pos.copy()
    sim.set_gripper(0.045)
    adm = RoleAdaptiveAdmittance(cfg.admittance)
    ft = WristForceEstimator(sim, cfg.ft_cutoff_hz, dt)
    # settle, calibrate the F/T bias, approach the handle physically
    for _ in range(int(0.3 / dt)):
        sim.command_velocity(np.zeros(8), dt)
        p.stepSimulation(physicsClientId=cid)
    ft.calibrate()
    n_app = int(0.8 / dt)
    for i in range(n_app):
        a = min(1.0, (i + 1) / (0.8 * n_app))
        ctrl.set_ee_target((1 - a) * pre + a * lay.grasp, R_grasp)
        qd, _r, _t = ctrl.tick()
        sim.command_velocity(qd, dt)
        p.stepSimulation(physicsClientId=cid)
    sim.set_gripper(0.0)
    for _ in range(int(0.2 / dt)):
        qd, _r, _t = ctrl.tick()
        sim.command_velocity(qd, dt)
        p.stepSimulation(physicsClientId=cid)
    tcp = sim.link_index["gripper_grasping_frame"]
    hp, hR = door.handle_pose()
    tp, tR = sim.link_pose("gripper_grasping_frame")
    # the closed fingers hold the round bar: a point constraint at the TCP (the hand may
    # turn about the bar), at the current relative position
    rel_pos = hR.T @ (tp - hp)
    cons = p.createConstraint(door.body, door.handle_link, sim.body, tcp, p.JOINT_POINT2POINT, [0, 0, 0],
                              rel_pos.tolist(), [0, 0, 0], physicsClientId=cid)
    p.changeConstraint(cons, maxForce=2000.0, physicsClientId=cid)
    grasp_pos, grasp_rot = tp.copy(), tR.copy()

    target = cfg.door.target_angle_deg
    n_ticks = int((cfg.duration + cfg.settle) / dt)
    frame_ticks = set(np.linspace(0, int(cfg.duration / dt), max(cfg.frames, 0)).astype(int).tolist()) if out_dir else set()
    frames: list[str] = []
    tick_ms, cascade_ms, ee_err, sp_err, forces, angles = [], [], [], [], [], []
    phases, k_log = [], []
    obs_s, obs_x = [], []
    violations, adapted, reached = 0, 0, False
    radius_fit: float | None = None
    t_fit = 0.0
    ref_prev: np.ndarray | None = None
    worst = np.zeros(8)  # largest excursion beyond the hard limits per joint
    next_adapt = cfg.adapt_period
    lo, hi = sim.q_lower - 1e-3, sim.q_upper + 1e-3
    k = 0
    for k in range(n_ticks):
        t = k * dt
        s = min(t / cfg.duration, 1.0)
        xzt, dxzt = grid(s)
        if radius_fit is not None:  # observed arc at the policy's angle, blended in over 0.5 s
            beta = min(1.0, (t - t_fit) / 0.5)
            arc = arc_pose(radius_fit, xzt[2])
            darc = np.array([radius_fit * np.cos(xzt[2]), radius_fit * np.sin(xzt[2]), 1.0]) * dxzt[2]
            xzt, dxzt = (1 - beta) * xzt + beta * arc, (1 - beta) * dxzt + beta * darc
        rate = dxzt / cfg.duration if t < cfg.duration else np.zeros(3)
        # slew-rate limit of the reference (safety against a discontinuous policy mean)
        lim = np.array([cfg.max_hand_speed, cfg.max_hand_speed, cfg.max_hand_rate]) * dt
        step = np.clip(xzt - ref_prev, -lim, lim) if ref_prev is not None else np.zeros(3)
        xzt = xzt if ref_prev is None else ref_prev + step
        rate = np.clip(rate, -lim / dt, lim / dt)
        ref_prev = xzt.copy()
        p_d, R_d = task_to_world(lay, grasp_rot, xzt)
        p_d = p_d + (grasp_pos - lay.grasp)
        tw_d = np.concatenate([rate[0] * lay.pull + rate[1] * lay.to_hinge, [0.0, 0.0, lay.open_sign * rate[2]]])
        T_now = ctrl.ee_kin.fk(sim.q())[0]
        wrench = ft.update(T_now[:3, 3])
        if schedule is not None:  # leader stiffness K(t) from the variance, thesis 4.4.3 (5.35)
            adm.kmax = schedule.step(s, dt)
        adm.step(dt, wrench)
        p0, R0, tw0 = adm.setpoint(p_d, R_d, tw_d)
        gap = p0 - T_now[:3, 3]
        if np.linalg.norm(gap) > cfg.leash:  # bounded pull: an unreachable reference cannot make the arm fight the door
            p0 = T_now[:3, 3] + gap * (cfg.leash / np.linalg.norm(gap))
        ctrl.set_ee_target(p0, R0, tw0)
        qd, _res, timing = ctrl.tick()
        if on_tick is not None:
            on_tick(ctrl)
        sim.command_velocity(qd, dt)
        door.apply_damping()
        p.stepSimulation(physicsClientId=cid)
        tick_ms.append(timing.total * 1e3)
        cascade_ms.append(timing.cascade * 1e3)
        q = sim.q()
        violations += int(np.sum((q < lo) | (q > hi)))
        worst = np.maximum(worst, np.maximum(sim.q_lower - q, q - sim.q_upper))
        ee_err.append(np.linalg.norm(T_now[:3, 3] - p_d))
        sp_err.append(np.linalg.norm(T_now[:3, 3] - p0))
        forces.append(float(np.linalg.norm(wrench[:3])))
        angles.append(math.degrees(door.angle()))
        phases.append(s)
        k_log.append(adm.stiffness())
        if k in frame_ticks and out_dir is not None:
            frames.append(_render(cid, Path(out_dir) / f"tiago_door{tag}_{len(frames)}.png", cfg.image_size, lay.grasp))
        if t >= next_adapt and t <= cfg.duration:
            next_adapt += cfg.adapt_period
            obs = world_to_task(lay, grasp_rot, T_now[:3, 3] - (grasp_pos - lay.grasp), T_now[:3, :3])
            obs_s.append(s)
            obs_x.append(obs)
            xs = np.array(obs_x)
            fit = fit_door_radius(xs[:, 0], xs[:, 1])
            if fit is not None:
                # the hand is on the arc: its angle there is the door angle seen through the FK
                for o in obs_x:
                    o[2] = math.atan2(o[0], fit - o[1])
                if cfg.arc_retarget:
                    if radius_fit is None:
                        t_fit = t
                    radius_fit = fit
            if adapt is not None:
                try:
                    new_policy = adapt(np.array(obs_s), np.array(obs_x))
                    if new_policy is not None:
                        grid = PolicyGrid(new_policy, cfg.policy_samples, columns)
                        adapted += 1
                except Exception as exc:  # noqa: BLE001 - never drop the requested adaptation silently
                    raise RuntimeError(f"online adaptation failed at t = {t:.2f} s (door radius {cfg.door.radius:g} m, "
                                       f"{len(obs_s)} observations): {type(exc).__name__}: {exc}") from exc
            if progress is not None:
                progress(min(t / cfg.duration, 1.0), f"door {math.degrees(door.angle()):.1f}/{target:.0f} deg")
        if debug is not None and k % 48 == 0:
            debug(dict(t=t, s=s, phi=math.degrees(door.angle()), p_d=p_d, p0=p0, tcp=T_now[:3, 3], handle=door.handle_pose()[0],
                       wrench=wrench, psi=adm.psi, e=adm.e.copy(), qd=qd, levels=[(l.names, round(l.eq_residual, 4), round(l.slack, 4)) for l in _res.levels]))
        if cfg.stop_at_target and math.degrees(door.angle()) >= target - 0.25 and s >= 0.9:
            reached = True
            break
    if out_dir is not None and cfg.frames > 0:
        frames.append(_render(cid, Path(out_dir) / f"tiago_door{tag}_{len(frames)}.png", cfg.image_size, lay.grasp))
    angle = math.degrees(door.angle())
    reached = reached or abs(angle - target) < 5.0
    return DoorRunResult(
        door_angle_deg=angle, door_target_deg=target,
        ee_tracking_rmse_m=float(np.sqrt(np.mean(np.square(ee_err)))),
        setpoint_tracking_rmse_m=float(np.sqrt(np.mean(np.square(sp_err)))),
        peak_force_n=float(np.max(forces)) if forces else 0.0,
        joint_limit_violations=violations, ticks=k + 1,
        tick_ms=np.array(tick_ms), cascade_ms=np.array(cascade_ms), frames=frames,
        observed_phase=np.array(obs_s), observed_pose=np.array(obs_x).reshape(-1, 3),
        adapted=adapted, reached=reached, radius_fit=radius_fit, wall_s=time.perf_counter() - wall0,
        limit_excursion=worst, time_s=np.arange(len(angles)) * dt, angle_deg=np.array(angles), force_n=np.array(forces),
        phase=np.array(phases), stiffness_n_m=np.array([kk[0] for kk in k_log]),
        stiffness_rot=np.array([kk[3] for kk in k_log]), schedule=schedule,
    )


class AnalyticDoorPolicy:
    """Ground-truth door policy for tests and demos: a rigid grasp on a door of ``radius``.

    Mean at phase s: door_pose(radius, phi_end * mj(s)) with the minimum-jerk profile;
    variance ``var`` everywhere.
    """

    output_names = OUTPUTS

    def __init__(self, radius: float, target_deg: float = 80.0, var: float = 0.0) -> None:
        self.radius, self.phi_end, self.v = radius, math.radians(target_deg), var

    def predict(self, Xs: np.ndarray):
        s = np.clip(np.asarray(Xs, float).reshape(-1), 0.0, 1.0)
        phi = self.phi_end * s**3 * (10 - 15 * s + 6 * s**2)
        mean = np.stack([self.radius * np.sin(phi), self.radius * (1 - np.cos(phi)), phi], axis=1)

        class _R:
            pass

        r = _R()
        r.mean, r.var = mean, np.full_like(mean, self.v)
        return r
