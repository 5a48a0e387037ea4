"""PyBullet plumbing for the TIAGo model: loading, joint I/O, F/T sensing, closest points.

Headless only (``p.DIRECT``).  Every function takes the physics client id, so
several simulations can coexist (tests, benchmark).  Angles in rad, lengths in m,
forces in N, torques in N m; "base frame" is ``base_footprint``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from .kinematics import N_DOF, UPPER_BODY_JOINTS
from .urdf_gen import urdf_path


def connect() -> int:
    """Start a headless PyBullet client with gravity; returns its id."""
    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    return cid


@dataclass
class ClosestPoint:
    """One closest-point pair between two robot links (world frame).

    ``normal`` points from link B towards link A; ``distance`` [m] is negative
    when the shapes overlap.
    """

    link_a: int
    link_b: int
    pos_a: np.ndarray
    pos_b: np.ndarray
    normal: np.ndarray
    distance: float


class TiagoSim:
    """The TIAGo multibody in one PyBullet client.

    Args:
        cid: physics client id.
        base_xyyaw: initial planar base pose (x [m], y [m], yaw [rad]).
        fixed_base: weld the base to the world (manipulation scenes) or let
            the wheels drive it (base-following scenes).
        q0: (8,) initial upper-body configuration (torso, arm_1..7).
    """

    def __init__(
        self,
        cid: int,
        base_xyyaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
        fixed_base: bool = True,
        q0: np.ndarray | None = None,
    ) -> None:
        self.cid = cid
        x, y, yaw = base_xyyaw
        orn = p.getQuaternionFromEuler((0, 0, yaw))
        self.body = p.loadURDF(
            str(urdf_path()), (x, y, 0.0), orn, useFixedBase=fixed_base,
            flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid,
        )
        n = p.getNumJoints(self.body, physicsClientId=cid)
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {}
        self.lower: dict[str, float] = {}
        self.upper: dict[str, float] = {}
        self.vmax: dict[str, float] = {}
        self.effort: dict[str, float] = {}
        self.movable: list[int] = []
        for i in range(n):
            info = p.getJointInfo(self.body, i, physicsClientId=cid)
            name, jtype = info[1].decode(), info[2]
            self.joint_index[name] = i
            self.link_index[info[12].decode()] = i
            self.lower[name], self.upper[name] = info[8], info[9]
            self.effort[name], self.vmax[name] = info[10], info[11]
            if jtype != p.JOINT_FIXED:
                self.movable.append(i)
                # ideal motors: the URDF damping describes the real drives, not the sim
                p.changeDynamics(self.body, i, jointDamping=0.0, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        self.link_index["base_footprint"] = -1
        self.ub = [self.joint_index[j] for j in UPPER_BODY_JOINTS]
        self.q_lower = np.array([self.lower[j] for j in UPPER_BODY_JOINTS])
        self.q_upper = np.array([self.upper[j] for j in UPPER_BODY_JOINTS])
        self.qd_max = np.array([self.vmax[j] for j in UPPER_BODY_JOINTS])
        self.tau_max = np.array([self.effort[j] for j in UPPER_BODY_JOINTS])
        self.ft_joint = self.joint_index["wrist_ft_joint"]
        p.enableJointForceTorqueSensor(self.body, self.ft_joint, True, physicsClientId=cid)
        if q0 is not None:
            self.reset_q(q0)
        self.set_gripper(0.04)
        self.set_head(0.0, -0.3)

    # ------------------------------------------------------------------ state
    def reset_q(self, q: np.ndarray) -> None:
        """Teleport the upper body to q (8,) with zero velocity."""
        for j, v in zip(self.ub, np.asarray(q, dtype=float)):
            p.resetJointState(self.body, j, float(v), 0.0, physicsClientId=self.cid)

    def q(self) -> np.ndarray:
        """(8,) measured upper-body positions."""
        return np.array([s[0] for s in p.getJointStates(self.body, self.ub, physicsClientId=self.cid)])

    def qd(self) -> np.ndarray:
        """(8,) measured upper-body velocities."""
        return np.array([s[1] for s in p.getJointStates(self.body, self.ub, physicsClientId=self.cid)])

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of base_footprint."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)
        return np.array(pos), np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)

    def base_xyyaw(self) -> np.ndarray:
        """(3,) planar base pose x [m], y [m], yaw [rad]."""
        pos, rot = self.base_pose()
        return np.array([pos[0], pos[1], np.arctan2(rot[1, 0], rot[0, 0])])

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of a link frame."""
        st = p.getLinkState(self.body, self.link_index[link], computeForwardKinematics=True, physicsClientId=self.cid)
        return np.array(st[4]), np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)

    # --------------------------------------------------------------- commands
    def command_velocity(self, qd: np.ndarray, dt: float) -> None:
        """Drive the upper body with joint velocities qd (8,) for one step of dt [s].

        A stiff position loop tracks q + qd dt with feed-forward qd, limited by
        the joint efforts of the URDF, so external loads make the arm lag.
        """
        q = self.q()
        target = q + np.asarray(qd) * dt
        p.setJointMotorControlArray(
            self.body, self.ub, p.POSITION_CONTROL,
            targetPositions=target.tolist(), targetVelocities=np.asarray(qd).tolist(),
            forces=self.tau_max.tolist(), positionGains=[0.5] * N_DOF, velocityGains=[1.0] * N_DOF,
            physicsClientId=self.cid,
        )

    def hold(self) -> None:
        """Hold the current upper-body configuration."""
        self.command_velocity(np.zeros(N_DOF), 0.0)

    def set_gripper(self, opening_per_finger: float) -> None:
        """Position-control both fingers to an opening in [0, 0.045] m each."""
        for name in ("gripper_left_finger_joint", "gripper_right_finger_joint"):
            p.setJointMotorControl2(
                self.body, self.joint_index[name], p.POSITION_CONTROL, targetPosition=opening_per_finger,
                force=self.effort[name], physicsClientId=self.cid,
            )

    def set_head(self, pan: float, tilt: float) -> None:
        """Position-control the head (rad)."""
        for name, v in (("head_1_joint", pan), ("head_2_joint", tilt)):
            p.setJointMotorControl2(self.body, self.joint_index[name], p.POSITION_CONTROL, targetPosition=v,
                                    force=self.effort[name], physicsClientId=self.cid)

    def set_wheels(self, omega_left: float, omega_right: float) -> None:
        """Velocity-control the drive wheels [rad/s] (+ drives forward on both)."""
        for name, w in (("wheel_left_joint", omega_left), ("wheel_right_joint", omega_right)):
            p.setJointMotorControl2(self.body, self.joint_index[name], p.VELOCITY_CONTROL, targetVelocity=w,
                                    force=self.effort[name] * 5.0, physicsClientId=self.cid)

    # ---------------------------------------------------------------- sensing
    def wrist_wrench(self) -> np.ndarray:
        """(6,) reaction wrench [N, N m] at the wrist F/T joint, world axes.

        PyBullet reports the joint reaction force in the child-link joint frame;
        it is rotated here into world axes.  Gravity of the distal links is *not*
        removed (see :class:`lfdkit_tiago.door_task.WristForceEstimator`).
        """
        fr = np.array(p.getJointState(self.body, self.ft_joint, physicsClientId=self.cid)[2])
        _, rot = self.link_pose("wrist_ft_link")
        return np.concatenate([rot @ fr[:3], rot @ fr[3:]])

    def closest_points(self, pairs: list[tuple[int, int]], max_distance: float) -> list[ClosestPoint | None]:
        """Nearest point pair (or None beyond max_distance [m]) for each (link A, link B)."""
        out: list[ClosestPoint | None] = []
        for la, lb in pairs:
            pts = p.getClosestPoints(self.body, self.body, max_distance, la, lb, physicsClientId=self.cid)
            if not pts:
                out.append(None)
                continue
            c = min(pts, key=lambda c: c[8])
            out.append(ClosestPoint(la, lb, np.array(c[5]), np.array(c[6]), np.array(c[7]), float(c[8])))
        return out

    def frame_jacobian(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """(4, 4) world pose and (6, 8) geometric Jacobian [v; omega] (world axes) of a link frame."""
        li = self.link_index[link]
        st = p.getLinkState(self.body, li, computeForwardKinematics=True, physicsClientId=self.cid)
        T = np.eye(4)
        T[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        T[:3, 3] = st[4]
        qs = [s[0] for s in p.getJointStates(self.body, self.movable, physicsClientId=self.cid)]
        zeros = [0.0] * len(qs)
        jl, ja = p.calculateJacobian(self.body, li, [0.0, 0.0, 0.0], qs, zeros, zeros, physicsClientId=self.cid)
        offset = len(jl[0]) - len(self.movable)
        cols = [offset + self.movable.index(j) for j in self.ub]
        return T, np.vstack([np.array(jl)[:, cols], np.array(ja)[:, cols]])

    def point_jacobian(self, link: int, world_point: np.ndarray) -> np.ndarray:
        """(3, 8) linear Jacobian, world axes, of a world point rigidly attached to a link."""
        if link < 0:
            return np.zeros((3, N_DOF))
        st = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.cid)
        pos, orn = np.array(st[4]), st[5]
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        # calculateJacobian's localPosition is expressed in the URDF link frame
        # (checked numerically against pytorch-kinematics in tests/test_kinematics.py)
        local = rot.T @ (np.asarray(world_point) - pos)
        states = p.getJointStates(self.body, self.movable, physicsClientId=self.cid)
        qs = [s[0] for s in states]
        zeros = [0.0] * len(qs)
        jl, _ = p.calculateJacobian(self.body, link, local.tolist(), qs, zeros, zeros, physicsClientId=self.cid)
        jl = np.array(jl)
        offset = jl.shape[1] - len(self.movable)  # 6 for a floating base
        cols = [offset + self.movable.index(j) for j in self.ub]
        return jl[:, cols]
