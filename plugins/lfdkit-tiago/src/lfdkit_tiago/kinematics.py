"""Batched forward kinematics and geometric Jacobians of the TIAGo upper body.

Built on pytorch-kinematics from lfdkit's own URDF (``data/tiago.urdf``).  The
controlled upper body has ``N_DOF = 8`` joints, in the order of
:data:`UPPER_BODY_JOINTS`: the torso lift (prismatic, m) and arm_1..arm_7
(revolute, rad).  All poses are expressed in ``base_footprint`` (the floor
frame of the mobile base); Jacobians are geometric, rows ``[v (3, m/s);
omega (3, rad/s)]`` per unit joint velocity, in ``base_footprint`` axes
(thesis (5.8)-(5.9): xdot = J(q) qdot).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytorch_kinematics as pk
import torch

from .urdf_gen import urdf_path

UPPER_BODY_JOINTS: tuple[str, ...] = (
    "torso_lift_joint",
    "arm_1_joint",
    "arm_2_joint",
    "arm_3_joint",
    "arm_4_joint",
    "arm_5_joint",
    "arm_6_joint",
    "arm_7_joint",
)
N_DOF = len(UPPER_BODY_JOINTS)
ROOT_LINK = "base_footprint"
EE_LINK = "gripper_grasping_frame"  # TCP
FT_LINK = "wrist_ft_link"  # F/T measuring frame
ELBOW_LINK = "arm_4_link"

#: "home" (tucked) posture of PAL's motions file: torso 0.15 m, arm 0.20 -1.34 -0.20 1.94 -1.57 1.37 0.0 rad
HOME_Q = np.array([0.15, 0.20, -1.34, -0.20, 1.94, -1.57, 1.37, 0.0])


@lru_cache(maxsize=8)
def _chain(end_link: str) -> pk.SerialChain:
    chain = pk.build_serial_chain_from_urdf(urdf_path().read_bytes(), end_link, ROOT_LINK)
    return chain.to(dtype=torch.float64)


class Kinematics:
    """FK/Jacobians for any link on the torso-arm chain, batched over configurations.

    Args:
        link: name of the frame (default the TCP ``gripper_grasping_frame``).
    """

    def __init__(self, link: str = EE_LINK) -> None:
        self.link = link
        self.chain = _chain(link)
        names = self.chain.get_joint_parameter_names()
        # columns of the full 8-DoF upper-body vector used by this chain
        self.columns = [UPPER_BODY_JOINTS.index(n) for n in names]

    def _th(self, q: np.ndarray) -> torch.Tensor:
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        if q.shape[-1] != N_DOF:
            raise ValueError(f"q must have {N_DOF} columns (torso + 7 arm joints), got shape {q.shape}")
        return torch.from_numpy(q[:, self.columns])

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Homogeneous transforms base_footprint -> link.

        Args:
            q: (B, 8) or (8,) joint positions [m, rad].
        Returns:
            (B, 4, 4) transforms (translation in m).
        """
        with torch.no_grad():
            return self.chain.forward_kinematics(self._th(q)).get_matrix().numpy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the link origin, thesis (5.9).

        Args:
            q: (B, 8) or (8,) joint positions.
        Returns:
            (B, 6, 8): rows [linear (m/s); angular (rad/s)] in base_footprint axes,
            columns the 8 upper-body joints (zero for joints after this link).
        """
        th = self._th(q)
        with torch.no_grad():
            jc = self.chain.jacobian(th).numpy()
        out = np.zeros((th.shape[0], 6, N_DOF))
        out[:, :, self.columns] = jc
        return out

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Both at once: ((B, 4, 4), (B, 6, 8))."""
        th = self._th(q)
        with torch.no_grad():
            jc, pose = self.chain.jacobian(th, ret_eef_pose=True)
        out = np.zeros((th.shape[0], 6, N_DOF))
        out[:, :, self.columns] = jc.numpy()
        return pose.numpy(), out
