"""Door scene: a hinged door in PyBullet, its handle at a configurable radius, hinge damping.

Task frame of the door policy (the convention of :mod:`lfdkit.data.synthetic_door`):
origin at the hand's grasp on the closed door; ``x`` the initial pulling
direction (horizontal, out of the closed door's plane, towards the robot), ``z``
horizontal in the closed door's plane towards the hinge, ``theta`` the rotation
about the vertical axis, positive in the opening direction.  A rigid grasp on a
door of radius r opened by phi gives x = r sin phi, z = r (1 - cos phi), theta = phi.

The scene is laid out in the robot's base frame (base_footprint at the world
origin, facing +x): by default the robot stands beside the door, the closed
panel runs along +x on its right (y = -0.7 m), the hinge in front of the
handle, and the door opens towards the robot (pull = +y).  Then the whole handle
arc for radii 0.30-0.85 m opened to 80 deg lies in the right arm's workspace and
the panel sweeps clear of the robot (see :class:`DoorParams`; found by a
reachability search with the cascade as IK).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from . import so3

@dataclass(frozen=True)
class DoorParams:
    """Door geometry and dynamics, and where the robot stands.

    radius [m]: hinge axis to handle axis; hinge_damping [N m s/rad]; hinge_friction
    [N m]; mass [kg] of the panel; handle_height [m] above the floor;
    target_angle_deg [deg].  Placement (robot base frame = world): the grasp point
    on the closed door at (grasp_x, grasp_y) [m], the closed door turned by
    door_yaw_deg about the vertical (0: the pull direction is -x, straight at the
    robot), hinge_side "left" or "right" of the handle as seen by the robot.
    The defaults (beside the door, door_yaw_deg = -90, hinge in front) put the arc
    of doors of radius 0.30-0.85 m opened to 80 deg inside the right arm's
    workspace, with the panel clear of the robot.
    """

    radius: float = 0.45
    hinge_damping: float = 3.0
    hinge_friction: float = 0.2
    mass: float = 8.0
    handle_height: float = 0.90
    thickness: float = 0.04
    height: float = 1.9
    target_angle_deg: float = 80.0
    grasp_x: float = 0.30
    grasp_y: float = -0.70
    door_yaw_deg: float = -90.0
    hinge_side: str = "left"
    handle_offset: float = 0.07  # handle bar in front of the panel surface, m


@dataclass(frozen=True)
class DoorLayout:
    """World (= robot base) geometry [m]: hinge (3,), grasp point on the closed door (3,),
    unit vectors pull n (3,) and to-hinge h (3,), the closed panel's yaw [rad] (its +x
    from the hinge to the handle) and open_sign (+1: the door opens counter-clockwise)."""

    hinge: np.ndarray
    grasp: np.ndarray
    pull: np.ndarray
    to_hinge: np.ndarray
    closed_yaw: float
    open_sign: float


def door_layout(prm: DoorParams) -> DoorLayout:
    """The door's geometry in the robot's base frame (see :class:`DoorParams`)."""
    R = so3.rot_z(np.radians(prm.door_yaw_deg))
    if prm.hinge_side not in ("left", "right"):
        raise ValueError("hinge_side must be 'left' or 'right'")
    left = prm.hinge_side == "left"
    n = R @ np.array([-1.0, 0.0, 0.0])
    h = R @ np.array([0.0, 1.0 if left else -1.0, 0.0])
    grasp = np.array([prm.grasp_x, prm.grasp_y, prm.handle_height])
    hinge = grasp + prm.radius * h
    u = -h
    return DoorLayout(hinge, grasp, n, h, float(np.arctan2(u[1], u[0])), -1.0 if left else 1.0)


def grasp_rotation(layout: DoorLayout) -> np.ndarray:
    """TCP orientation at the grasp: x (approach) into the door (-pull), z up."""
    x = -layout.pull
    z = np.array([0.0, 0.0, 1.0])
    return np.column_stack([x, np.cross(z, x), z])


def task_to_world(layout: DoorLayout, R_grasp: np.ndarray, xzt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hand pose in the world from a task-frame pose (x, z, theta): position (3,), rotation (3, 3).

    The hand turns with the door about the vertical by theta in the opening direction.
    """
    x, z, th = xzt
    pos = layout.grasp + x * layout.pull + z * layout.to_hinge
    return pos, so3.rot_z(layout.open_sign * th) @ R_grasp


def world_to_task(layout: DoorLayout, R_grasp: np.ndarray, pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`task_to_world` (theta from the yaw of R R_grasp^T): (3,) x, z, theta."""
    d = pos - layout.grasp
    Rrel = R @ R_grasp.T
    return np.array([d @ layout.pull, d @ layout.to_hinge, layout.open_sign * float(np.arctan2(Rrel[1, 0], Rrel[0, 0]))])


class DoorSim:
    """The door multibody: a static hinge post and a panel on a damped revolute joint.

    The panel's joint angle is the door angle phi [rad] (0 closed, positive opening).
    """

    def __init__(self, cid: int, prm: DoorParams) -> None:
        self.cid, self.prm = cid, prm
        self.layout = lay = door_layout(prm)
        r = prm.radius
        width = r + 0.12
        # panel frame: the hinge frame turned by the closed yaw, +x from the hinge towards the
        # handle; the handle bar is at (r, 0, 0) and the panel lies behind it, away from the robot
        sx, sy, sz = width, prm.thickness, prm.height
        c, s_ = np.cos(lay.closed_yaw), np.sin(lay.closed_yaw)
        pull_y_local = -s_ * lay.pull[0] + c * lay.pull[1]  # +-1
        panel_center = [width / 2 - 0.02, -np.sign(pull_y_local) * (prm.handle_offset + prm.thickness / 2), sz / 2 - prm.handle_height]
        wood, grey, brass = [0.6, 0.4, 0.25, 1], [0.3, 0.3, 0.3, 1], [0.85, 0.75, 0.2, 1]
        col_panel = p.createCollisionShape(p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], collisionFramePosition=panel_center, physicsClientId=cid)
        vis_panel = p.createVisualShape(p.GEOM_BOX, halfExtents=[sx / 2, sy / 2, sz / 2], visualFramePosition=panel_center, rgbaColor=wood, physicsClientId=cid)
        col_handle = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.015, height=0.18, physicsClientId=cid)
        vis_handle = p.createVisualShape(p.GEOM_CYLINDER, radius=0.015, length=0.18, rgbaColor=brass, physicsClientId=cid)
        col_post = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.03, height=sz, physicsClientId=cid)
        vis_post = p.createVisualShape(p.GEOM_CYLINDER, radius=0.03, length=sz, rgbaColor=grey, physicsClientId=cid)
        orn = p.getQuaternionFromEuler([0, 0, lay.closed_yaw])
        self.body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=col_post, baseVisualShapeIndex=vis_post,
            basePosition=[lay.hinge[0], lay.hinge[1], sz / 2], baseOrientation=orn,
            linkMasses=[prm.mass, 0.3],
            linkCollisionShapeIndices=[col_panel, col_handle],
            linkVisualShapeIndices=[vis_panel, vis_handle],
            linkPositions=[[0, 0, prm.handle_height - sz / 2], [r, 0.0, 0.0]],
            linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkInertialFramePositions=[panel_center, [0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkParentIndices=[0, 1],
            linkJointTypes=[p.JOINT_REVOLUTE, p.JOINT_FIXED],
            linkJointAxis=[[0, 0, lay.open_sign], [0, 0, 1]],
            physicsClientId=cid,
        )
        self.hinge_joint, self.handle_link = 0, 1
        p.setJointMotorControl2(self.body, self.hinge_joint, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=prm.hinge_friction, physicsClientId=cid)  # Coulomb friction
        p.changeDynamics(self.body, self.hinge_joint, jointDamping=0.0, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)

    def angle(self) -> float:
        """Door angle phi [rad]."""
        return float(p.getJointState(self.body, self.hinge_joint, physicsClientId=self.cid)[0])

    def rate(self) -> float:
        """Door angular velocity [rad/s]."""
        return float(p.getJointState(self.body, self.hinge_joint, physicsClientId=self.cid)[1])

    def apply_damping(self) -> None:
        """Viscous hinge torque -d phi' [N m] (call before every physics step)."""
        tau = -self.prm.hinge_damping * self.rate() * self.layout.open_sign  # about the joint axis (0, 0, open_sign)
        p.applyExternalTorque(self.body, self.hinge_joint, [0, 0, tau], p.WORLD_FRAME, physicsClientId=self.cid)

    def handle_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of the handle bar's frame."""
        st = p.getLinkState(self.body, self.handle_link, computeForwardKinematics=True, physicsClientId=self.cid)
        return np.array(st[4]), np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)


def fit_door_radius(x: np.ndarray, z: np.ndarray, min_angle_rad: float = 0.15) -> float | None:
    """Radius [m] of the door from observed hand positions in the task frame, or None.

    The hinge lies on the task z axis (x is the initial pulling direction, tangent to
    the arc at the grasp), so the arc is x^2 + (z - R)^2 = R^2, i.e. x^2 + z^2 = 2 R z:
    linear least squares in R.  None until the observed opening exceeds min_angle_rad.
    """
    x, z = np.asarray(x, float), np.asarray(z, float)
    if x.size < 3:
        return None
    den = 2.0 * float(np.sum(z * z))
    if den <= 1e-10:
        return None
    R = float(np.sum(z * (x * x + z * z))) / den
    if not np.isfinite(R) or R <= 0.05:
        return None
    if float(np.max(np.abs(x))) < R * np.sin(min_angle_rad):
        return None
    return R


def arc_pose(radius: float, theta: float | np.ndarray) -> np.ndarray:
    """Task-frame pose (x, z, theta) of a rigid grasp on a door of ``radius`` opened by theta."""
    th = np.asarray(theta, float)
    return np.stack([radius * np.sin(th), radius * (1.0 - np.cos(th)), th], axis=-1)
