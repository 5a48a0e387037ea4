"""Real-time human-to-TIAGo motion transfer in PyBullet (thesis 5.4, fig. 5.16).

Each 100 Hz control tick: the person's frames at the tick time (the recording, interpolated)
-> correspondence map (:mod:`lfdkit_xsens.correspondence`) -> (a) upper body: wrist target ->
role-adaptive admittance with the wrist F/T reading -> set-point of the end-effector level of
the WBC cascade; elbow target -> its elbow level; torso height -> its torso level; (b) base:
reference footprint -> Algorithm 3 base follower -> wheel speeds. Upper body and base are
decoupled as in the thesis: the upper body runs on a fixed-base TIAGo in its base frame (one
PyBullet client: lfdkit-tiago's controller works in the base frame), the mobile base on a
second, wheeled TIAGo (another client); the targets of the upper body are relative to the
robot (T_rs^re, T_rs^rw), so the two only share the footprint.

The robot runs from the recording, not from a learnt policy. Uses the public modules of
lfdkit-tiago (sim, controller, admittance, base_follower, kinematics, door_task's
WristForceEstimator).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
import pybullet as p

from lfdkit_tiago import so3
from lfdkit_tiago.admittance import AdmittanceParams, RoleAdaptiveAdmittance
from lfdkit_tiago.base_follower import BaseFollowerParams, follow_command, wheel_speeds
from lfdkit_tiago.controller import UpperBodyController
from lfdkit_tiago.door_task import WristForceEstimator
from lfdkit_tiago.kinematics import EE_LINK, ELBOW_LINK, HOME_Q
from lfdkit_tiago.sim import TiagoSim, connect

from lfdkit_xsens.correspondence import Correspondence, Frames, person_frames, transform
from lfdkit_xsens.motion import elbow_angle
from lfdkit_xsens.recording import Motion

#: thesis 5.4.5: zeta = 1.1, k_min = 10, k_max = 500, c1 = 20, c2 = 0.275, c3 = 1.5, c4 = 0.2
THESIS_ADMITTANCE = AdmittanceParams(mass=2.0, inertia=0.2, zeta=1.1, k_min=10.0, k_max=500.0, k_min_rot=2.0,
                                     k_max_rot=50.0, c1=20.0, c2=0.275, c3=1.5, c4=0.2, f_thresh=8.0, tau_thresh=2.0)
SHOULDER_LINK = "torso_lift_link"  # the torso frame rt; rs has its orientation (thesis fig. 5.15)
WRIST_LINK = "arm_7_link"  # wrist centre (arm_6/arm_7 axes), the robot wrist rw


@dataclass
class Push:
    """A scripted external force on the end-effector: ``force`` (3,) N, world axes."""

    start_s: float
    duration_s: float
    force: tuple[float, float, float] = (0.0, 20.0, 0.0)


@dataclass
class TeleopConfig:
    rate_hz: float = 100.0
    realtime: bool = True          # sleep to the tick deadlines (False: as fast as possible)
    push: Push | None = None
    admittance: AdmittanceParams = THESIS_ADMITTANCE
    leash_m: float = 0.15          # the set-point stays within this of the TCP
    calib_tcp: tuple[float, float, float] = (0.60, -0.20, 0.95)   # robot calibration pose: TCP (base frame)
    calib_elbow: tuple[float, float, float] = (0.25, -0.40, 0.80)  # and elbow reference
    side: str = "right"
    frames_every: int = 10         # kinematic snapshot every k ticks (animation)


@dataclass
class TeleopLog:
    """Per-tick logs (T ticks)."""

    t: list[float] = field(default_factory=list)
    tick_ms: list[float] = field(default_factory=list)       # compute time of the whole tick
    control_ms: list[float] = field(default_factory=list)    # map + admittance + WBC + base law (no physics)
    tick_cpu_ms: list[float] = field(default_factory=list)   # CPU time of the whole tick (process)
    late: list[bool] = field(default_factory=list)
    ee_ref: list[np.ndarray] = field(default_factory=list)   # wrist target (base frame)
    ee: list[np.ndarray] = field(default_factory=list)       # TCP
    phi_robot: list[float] = field(default_factory=list)
    phi_human: list[float] = field(default_factory=list)
    base_ref: list[np.ndarray] = field(default_factory=list)  # x, y, yaw
    base: list[np.ndarray] = field(default_factory=list)
    stiffness: list[float] = field(default_factory=list)
    psi: list[float] = field(default_factory=list)
    force: list[float] = field(default_factory=list)          # |F_ext| estimated
    pushing: list[bool] = field(default_factory=list)
    snapshots: list[np.ndarray] = field(default_factory=list)  # (L, 3) link positions, base frame

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


SNAP_LINKS = ("base_link", "torso_lift_link", "arm_1_link", "arm_2_link", "arm_3_link", "arm_4_link",
              "arm_5_link", "arm_6_link", "arm_7_link", "gripper_grasping_frame")


class MotionSampler:
    """The person's MVN segments at any time: positions linearly interpolated, quaternions
    normalised-lerped (sign-aligned) between the two nearest frames."""

    def __init__(self, motion: Motion) -> None:
        self.m = motion
        q = motion.quaternions.copy()
        for k in range(1, q.shape[0]):  # continuous signs
            flip = np.sum(q[k] * q[k - 1], axis=1) < 0
            q[k, flip] *= -1
        self.q = q

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        ts = self.m.t
        t = float(np.clip(t, ts[0], ts[-1]))
        k = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2))
        a = (t - ts[k]) / (ts[k + 1] - ts[k])
        pos = (1 - a) * self.m.positions[k] + a * self.m.positions[k + 1]
        q = (1 - a) * self.q[k] + a * self.q[k + 1]
        return pos, q / np.linalg.norm(q, axis=1, keepdims=True)


def _pose_of(sim: TiagoSim, link: str) -> np.ndarray:
    pos, R = sim.link_pose(link) if link != "base_footprint" else sim.base_pose()
    return transform(R, pos)


def _ik(ctrl: UpperBodyController, tcp: np.ndarray, R: np.ndarray, elbow: np.ndarray,
        iters: int = 300, dt: float = 0.05) -> float:
    """Kinematic IK through the cascade (no physics); returns the final TCP position error, m."""
    sim = ctrl.sim
    ctrl.elbow.p_ref = np.asarray(elbow, float)
    ctrl.set_ee_target(np.asarray(tcp, float), R)
    q = sim.q()
    for _ in range(iters):
        qd, _res, _t = ctrl.tick()
        q = np.clip(q + qd * dt, sim.q_lower, sim.q_upper)
        sim.reset_q(q)
    return float(np.linalg.norm(_pose_of(sim, EE_LINK)[:3, 3] - tcp))


def robot_frames(arm: TiagoSim, shoulder: np.ndarray) -> Frames:
    """Robot frames of the fixed-base arm (base at the world origin): rf (world origin), rt
    (torso lift link), rs (``shoulder`` (4, 4), fixed in the torso), re (arm_4_link, elbow),
    rw (arm_7_link, wrist centre)."""
    return Frames(footprint=np.eye(4), torso=_pose_of(arm, SHOULDER_LINK), shoulder=shoulder,
                  elbow=_pose_of(arm, ELBOW_LINK), wrist=_pose_of(arm, WRIST_LINK))


def calibrate_equivalent_pose(ctrl: UpperBodyController, person: Frames) -> tuple[Correspondence, np.ndarray, np.ndarray]:
    """Put the robot in the pose equivalent to ``person`` and calibrate the map from it.

    The robot's shoulder frame rs is the torso orientation at the arm_3 joint origin (the
    robot's shoulder point), fixed in the torso frame; its segment lengths are arm_3 -> arm_4
    (elbow) and arm_4 -> arm_7 origin (wrist centre), both constant. The equivalent pose has the
    person's upper-arm and forearm directions (rotated by the frame calibration sR_rs^ps)
    with the robot's lengths; the TCP points along the forearm. Returns the map, the shoulder
    frame in the torso frame (4, 4) and the TCP pose in the wrist frame (4, 4).
    """
    arm = ctrl.sim
    T_t = _pose_of(arm, SHOULDER_LINK)
    T_ts = np.eye(4)
    for _ in range(3):  # the shoulder point moves a little with arm_1, arm_2: iterate
        T_ts[:3, 3] = (np.linalg.inv(T_t) @ _pose_of(arm, "arm_3_link"))[:3, 3]
        T_s = T_t @ T_ts
        L_u = float(np.linalg.norm(_pose_of(arm, ELBOW_LINK)[:3, 3] - _pose_of(arm, "arm_3_link")[:3, 3]))
        L_f = float(np.linalg.norm(_pose_of(arm, WRIST_LINK)[:3, 3] - _pose_of(arm, ELBOW_LINK)[:3, 3]))
        T_ro_po = np.eye(4) @ np.linalg.inv(person.footprint)
        sR = T_s[:3, :3].T @ T_ro_po[:3, :3] @ person.shoulder[:3, :3]
        p_se = np.linalg.inv(person.shoulder) @ person.elbow
        p_sw = np.linalg.inv(person.shoulder) @ person.wrist
        u_se = p_se[:3, 3] / np.linalg.norm(p_se[:3, 3])
        d_ew = p_sw[:3, 3] - p_se[:3, 3]
        u_ew = d_ew / np.linalg.norm(d_ew)
        elbow = T_s[:3, :3] @ (L_u * sR @ u_se) + T_s[:3, 3]
        wrist = elbow + T_s[:3, :3] @ (L_f * sR @ u_ew)
        T_wt = np.linalg.inv(_pose_of(arm, WRIST_LINK)) @ _pose_of(arm, EE_LINK)
        x = T_s[:3, :3] @ sR @ u_ew  # TCP approach axis along the forearm
        z = np.cross(x, np.cross(np.array([0.0, 0.0, 1.0]), x))
        z /= np.linalg.norm(z)
        R_tcp = np.column_stack([x, np.cross(z, x), z])
        tcp = wrist + R_tcp @ (T_wt[:3, :3].T @ T_wt[:3, 3])  # wrist + offset expressed via the TCP axes
        _ik(ctrl, tcp, R_tcp, elbow)
    corr = Correspondence.calibrate(person, robot_frames(arm, _pose_of(arm, SHOULDER_LINK) @ T_ts))
    T_wt = np.linalg.inv(_pose_of(arm, WRIST_LINK)) @ _pose_of(arm, EE_LINK)
    return corr, T_ts, T_wt


def run_teleop(motion: Motion, cfg: TeleopConfig | None = None) -> tuple[TeleopLog, Correspondence]:
    """Drive TIAGo from ``motion`` (see the module docstring); returns the logs and the map."""
    cfg = cfg or TeleopConfig()
    dt = 1.0 / cfg.rate_hz
    cid_arm, cid_base = connect(), connect()
    try:
        for cid in (cid_arm, cid_base):
            p.setTimeStep(dt, physicsClientId=cid)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid_base)
        p.createMultiBody(0, plane, physicsClientId=cid_base)
        q0 = HOME_Q.copy()
        q0[0] = 0.35
        arm = TiagoSim(cid_arm, fixed_base=True, q0=q0)
        base = TiagoSim(cid_base, fixed_base=False, q0=HOME_Q)
        ctrl = UpperBodyController(arm, torso_ref=0.35, kinematics="pybullet")
        sample = MotionSampler(motion)
        _ik(ctrl, np.asarray(cfg.calib_tcp, float), np.eye(3), np.asarray(cfg.calib_elbow, float))
        corr, T_ts, T_wt = calibrate_equivalent_pose(ctrl, person_frames(*sample(motion.t[0]), side=cfg.side))
        # torso length: base-to-torso height with the torso fully extended (thesis, after 5.46)
        z_torso = _pose_of(arm, SHOULDER_LINK)[2, 3] - arm.q()[0]
        corr = replace(corr, L_torso=z_torso + 0.35)
        for _ in range(30):  # settle the physics at the calibration pose
            arm.command_velocity(np.zeros(8), dt)
            p.stepSimulation(physicsClientId=cid_arm)
            p.stepSimulation(physicsClientId=cid_base)
        ft = WristForceEstimator(arm, cutoff_hz=15.0, dt=dt)
        ft.calibrate()
        # the thesis parameters (5.4.5) fail the sufficient condition (5.40) but pass the tighter
        # profile test of lfdkit-tiago (docs/admittance-stability.md)
        adm = RoleAdaptiveAdmittance(cfg.admittance, condition="profile")
        bparams = BaseFollowerParams()
        gripper = arm.link_index["gripper_link"]
        log = TeleopLog()
        p_prev = R_prev = None
        n = int(np.floor(motion.t[-1] / dt)) + 1
        start = time.perf_counter()
        for k in range(n):
            t = k * dt
            t0 = time.perf_counter()
            c0 = time.process_time()
            pos, q = sample(t)
            person = person_frames(pos, q, side=cfg.side)
            tg = corr.map(person)
            # --- upper body (base frame)
            T_rs = _pose_of(arm, SHOULDER_LINK) @ T_ts
            T_w = T_rs @ tg.wrist @ T_wt  # TCP target from the wrist target
            p_d, R_d = T_w[:3, 3], T_w[:3, :3]
            tw_d = np.zeros(6) if p_prev is None else np.concatenate(
                [(p_d - p_prev) / dt, so3.rotation_error(R_d, R_prev) / dt])
            p_prev, R_prev = p_d, R_d
            tcp = _pose_of(arm, EE_LINK)[:3, 3]
            wrench = ft.update(tcp)
            adm.step(dt, wrench)
            p0, R0, tw0 = adm.setpoint(p_d, R_d, tw_d)
            gap = p0 - tcp
            if np.linalg.norm(gap) > cfg.leash_m:
                p0 = tcp + gap * (cfg.leash_m / np.linalg.norm(gap))
            ctrl.set_ee_target(p0, R0, tw0)
            ctrl.elbow.p_ref = (T_rs @ tg.elbow)[:3, 3]
            ctrl.torso.q_ref = float(np.clip(tg.torso[2, 3] - z_torso, 0.0, 0.35))
            qd, _res, _tm = ctrl.tick()
            # --- base (Algorithm 3)
            yaw_ref = float(np.arctan2(tg.base[1, 0], tg.base[0, 0]))
            ref = np.array([tg.base[0, 3], tg.base[1, 3], yaw_ref])
            now = base.base_xyyaw()
            v, w, _branch = follow_command(now, ref, bparams)
            base.set_wheels(*wheel_speeds(v, w))
            t1 = time.perf_counter()
            # --- the robot (simulation)
            arm.command_velocity(qd, dt)
            pushing = cfg.push is not None and cfg.push.start_s <= t < cfg.push.start_s + cfg.push.duration_s
            if pushing:
                p.applyExternalForce(arm.body, gripper, list(cfg.push.force), tcp.tolist(), p.WORLD_FRAME,
                                     physicsClientId=cid_arm)
            p.stepSimulation(physicsClientId=cid_arm)
            p.stepSimulation(physicsClientId=cid_base)
            t2 = time.perf_counter()
            c2 = time.process_time()
            deadline = start + (k + 1) * dt
            log.t.append(t)
            log.tick_ms.append((t2 - t0) * 1e3)
            log.control_ms.append((t1 - t0) * 1e3)
            log.tick_cpu_ms.append((c2 - c0) * 1e3)
            log.late.append(t2 > deadline)
            log.ee_ref.append(p_d)
            log.ee.append(tcp)
            elbow = _pose_of(arm, ELBOW_LINK)[:3, 3]
            wrist = _pose_of(arm, WRIST_LINK)[:3, 3]
            log.phi_robot.append(float(elbow_angle(T_rs[:3, 3], elbow, wrist)))
            log.phi_human.append(float(elbow_angle(person.shoulder[:3, 3], person.elbow[:3, 3], person.wrist[:3, 3])))
            log.base_ref.append(ref)
            log.base.append(now)
            log.stiffness.append(float(adm.stiffness()[0]))
            log.psi.append(adm.psi)
            log.force.append(float(np.linalg.norm(wrench[:3])))
            log.pushing.append(bool(pushing))
            if k % cfg.frames_every == 0:
                log.snapshots.append(np.array([_pose_of(arm, name)[:3, 3] for name in SNAP_LINKS]))
            if cfg.realtime:
                delay = deadline - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
        return log, corr
    finally:
        p.disconnect(cid_arm)
        p.disconnect(cid_base)
