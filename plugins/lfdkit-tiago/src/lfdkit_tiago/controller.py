"""The upper-body control tick: sensing -> admittance -> 5-level WBC cascade (thesis fig. 5.16).

Task hierarchy of thesis 5.4.4: (1) joint limits, (2) self-collision,
(3) end-effector pose from the admittance set-point, (4) torso height, (5) elbow position.
The kinematics come from pytorch-kinematics, the closest points from PyBullet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .kinematics import EE_LINK, ELBOW_LINK, N_DOF, Kinematics
from .sim import TiagoSim
from .wbc.cascade import CascadeResult, HierarchicalQP
from .wbc.tasks import (
    CollisionPair,
    JointLimitTask,
    JointPositionTask,
    PoseTask,
    PositionTask,
    SelfCollisionTask,
    WbcState,
)

ARM_LINKS = ("arm_3_link", "arm_4_link", "arm_5_link", "gripper_link")
BODY_LINKS = ("torso_lift_link", "torso_fixed_column_link", "base_link")

#: margins inside the hard limits: torso 0, arm_1-4 0.07 rad (fact sheet section 6), arm_5-7 0.05 rad
#: (the fact sheet says 0.02; wider here because the weak wrist drives, 3-6.6 N m, are back-driven
#: by large interaction forces), all plus 0.01
SOFT_MARGIN = np.array([0.0, 0.07, 0.07, 0.07, 0.07, 0.05, 0.05, 0.05]) + 0.01


@dataclass
class TickTiming:
    """Seconds spent in one tick: kinematics + sensing, cascade solve, total."""

    sensing: float
    cascade: float
    total: float


class UpperBodyController:
    """Builds the WBC state from the simulation and solves the cascade each tick.

    Args:
        sim: the robot.
        kinematics: "pytorch_kinematics" (default) or "pybullet" for the TCP pose and Jacobian
            (identical to 1e-6, tests/test_kinematics.py; PyBullet's is ~0.7 ms cheaper per tick).
        torso_ref [m], elbow_ref (3,) [m, base frame]: references of levels 4 and 5.
        collision_horizon [m]: pairs farther apart are inactive rows.
    """

    def __init__(self, sim: TiagoSim, torso_ref: float = 0.15, elbow_ref: np.ndarray | None = None,
                 collision_horizon: float = 0.12, ee_gain: float = 8.0, split_yaw: bool = False,
                 kinematics: str = "pytorch_kinematics") -> None:
        self.sim = sim
        if kinematics not in ("pytorch_kinematics", "pybullet"):
            raise ValueError("kinematics must be 'pytorch_kinematics' or 'pybullet'")
        self.kinematics = kinematics
        self.ee_kin = Kinematics(EE_LINK)
        self.pairs = [(sim.link_index[a], sim.link_index[b]) for a in ARM_LINKS for b in BODY_LINKS]
        self.horizon = collision_horizon
        self.limits = JointLimitTask(sim.q_lower, sim.q_upper, 0.9 * sim.qd_max, margin=SOFT_MARGIN, gain=5.0)
        self.collision = SelfCollisionTask(N_DOF, len(self.pairs), d_safe=0.02, gain=4.0)
        self.torso = JointPositionTask(N_DOF, 0, torso_ref, gain=1.0)
        self.elbow = PositionTask(N_DOF, elbow_ref, gain=1.0)
        if split_yaw:  # level 3 = position + tilt, level 3b = yaw about the vertical (grasp on a round bar)
            self.pose = PoseTask(N_DOF, kp=ee_gain, kr=ee_gain, rows=(0, 1, 2, 3, 4), name="ee_position_tilt")
            self.yaw = PoseTask(N_DOF, kp=ee_gain, kr=ee_gain, rows=(5,), name="ee_yaw")
            levels = [[self.limits], [self.collision], [self.pose], [self.yaw], [self.torso], [self.elbow]]
        else:
            self.pose = PoseTask(N_DOF, kp=ee_gain, kr=ee_gain)
            self.yaw = None
            levels = [[self.limits], [self.collision], [self.pose], [self.torso], [self.elbow]]
        self.cascade = HierarchicalQP(N_DOF, levels)
        self.last_state: WbcState | None = None

    def set_ee_target(self, p_ref: np.ndarray, R_ref: np.ndarray, twist_ff: np.ndarray | None = None) -> None:
        """Target of the end-effector level(s)."""
        self.pose.set_target(p_ref, R_ref, twist_ff)
        if self.yaw is not None:
            self.yaw.set_target(p_ref, R_ref, twist_ff)

    def state(self) -> WbcState:
        """WbcState at the current simulation state (base frame = world for a base at the origin)."""
        q = self.sim.q()
        if self.kinematics == "pybullet":
            T0, J0 = self.sim.frame_jacobian(EE_LINK)
            T, J = T0[None], J0[None]
        else:
            T, J = self.ee_kin.fk_and_jacobian(q)  # pytorch-kinematics (TCP)
        # elbow: PyBullet's own point Jacobian is ~20x cheaper than a second pytorch-kinematics
        # chain; both agree to 1e-6 (tests/test_kinematics.py)
        elbow_pos = self.sim.link_pose(ELBOW_LINK)[0]
        elbow_jac = self.sim.point_jacobian(self.sim.link_index[ELBOW_LINK], elbow_pos)
        base_pos, base_rot = self.sim.base_pose()
        cols: list[CollisionPair | None] = []
        for cp in self.sim.closest_points(self.pairs, self.horizon):
            if cp is None:
                cols.append(None)
                continue
            ja = self.sim.point_jacobian(cp.link_a, cp.pos_a)
            jb = self.sim.point_jacobian(cp.link_b, cp.pos_b)
            cols.append(CollisionPair(cp.distance, cp.normal @ (ja - jb)))
        if np.linalg.norm(base_pos[:2]) > 1e-9 or abs(base_rot[0, 1]) > 1e-9:
            raise RuntimeError("UpperBodyController expects the base at the world origin (base frame = world)")
        st = WbcState(q=q, ee_pose=T[0], ee_jac=J[0], elbow_pos=elbow_pos, elbow_jac=elbow_jac, collisions=cols)
        self.last_state = st
        return st

    def tick(self) -> tuple[np.ndarray, CascadeResult, TickTiming]:
        """One control tick: qdot (8,), the cascade result and timings."""
        t0 = time.perf_counter()
        st = self.state()
        t1 = time.perf_counter()
        res = self.cascade.solve(st)
        t2 = time.perf_counter()
        return res.qdot, res, TickTiming(t1 - t0, t2 - t1, t2 - t0)
