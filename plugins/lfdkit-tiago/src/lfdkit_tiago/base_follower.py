"""Differential-drive base motion transfer: thesis Algorithm 3 and kinematics (5.47).

The base follows the pose of a reference footprint (the projection of the
demonstrator's pelvis onto the floor) with velocity commands (v, omega).
Poses are planar (x [m], y [m], theta [rad]) in a fixed world frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WHEEL_RADIUS = 0.0985  # m, PMB-2
WHEEL_SEPARATION = 0.4044  # m


def wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return float(np.arctan2(np.sin(a), np.cos(a)))


def relative_pose(robot: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """(3,) pose of ref in the robot's frame, T_rf^pf = (T_ro^rf)^-1 T_ro^pf (Algorithm 3, line 4)."""
    dx, dy = ref[0] - robot[0], ref[1] - robot[1]
    c, s = np.cos(robot[2]), np.sin(robot[2])
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap(ref[2] - robot[2])])


@dataclass(frozen=True)
class BaseFollowerParams:
    """Design parameters of Algorithm 3 and TIAGo's base limits.

    epsilon [m]: position margin below which only the orientation is aligned;
    delta [rad]: orientation margin allowing backward motion; lam [1/s]: angular
    gain (the thesis' lambda); sigma [1/s]: linear gain.  Limits: v in
    [v_min, v_max] m/s, |omega| <= w_max rad/s (TIAGo mobile_base_controller).
    """

    epsilon: float = 0.05
    delta: float = 0.6
    lam: float = 4.0
    sigma: float = 3.0
    v_min: float = -0.2
    v_max: float = 1.0
    w_max: float = 2.09


def follow_command(robot: np.ndarray, ref: np.ndarray, p: BaseFollowerParams = BaseFollowerParams()) -> tuple[float, float, str]:
    """One step of Algorithm 3: (v [m/s], omega [rad/s], branch name).

    Args:
        robot: (3,) robot footprint pose; ref: (3,) reference footprint pose.
    """
    px, py, yaw = relative_pose(np.asarray(robot, float), np.asarray(ref, float))
    dist = float(np.hypot(px, py))
    if dist < p.epsilon:  # close: align with the goal orientation
        v, w, branch = 0.0, p.lam * yaw, "align"
    elif px < 0.0 and abs(yaw) < p.delta:  # goal behind, same orientation: reverse
        bearing = float(np.arctan2(py, px))
        v, w, branch = -p.sigma * dist, p.lam * (bearing - np.pi * np.sign(bearing)), "backward"
    else:  # head towards the goal
        v, w, branch = p.sigma * dist, p.lam * float(np.arctan2(py, px)), "forward"
    return float(np.clip(v, p.v_min, p.v_max)), float(np.clip(w, -p.w_max, p.w_max)), branch


def integrate_unicycle(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """Exact integration of (5.47) xdot = v cos th, ydot = v sin th, thdot = w over dt [s]."""
    x, y, th = pose
    if abs(w) < 1e-9:
        return np.array([x + v * dt * np.cos(th), y + v * dt * np.sin(th), th])
    th2 = th + w * dt
    return np.array([x + v / w * (np.sin(th2) - np.sin(th)), y - v / w * (np.cos(th2) - np.cos(th)), wrap(th2)])


def wheel_speeds(v: float, w: float, r: float = WHEEL_RADIUS, track: float = WHEEL_SEPARATION) -> tuple[float, float]:
    """(omega_left, omega_right) [rad/s] for (v, omega): v = r (wL + wR)/2, omega = r (wR - wL)/track."""
    return (v - w * track / 2.0) / r, (v + w * track / 2.0) / r


def walking_path(dt: float = 0.02) -> np.ndarray:
    """A demonstrator footprint path like thesis fig. 5.21: (T, 3) poses at dt [s].

    Walks forward, turns left along an arc, walks, steps backward, turns on the spot
    to the right, walks forward and turns again; no side steps (non-holonomic-compatible).
    """
    segments = [  # (duration s, v m/s, omega rad/s)
        (1.0, 0.0, 0.0), (4.0, 0.5, 0.0), (3.0, 0.4, np.pi / 6), (3.0, 0.5, 0.0), (2.5, -0.15, 0.0),
        (2.0, 0.0, -np.pi / 4), (4.0, 0.45, 0.0), (3.0, 0.35, -np.pi / 6), (2.0, -0.15, 0.0), (2.0, 0.0, 0.0),
    ]
    pose = np.zeros(3)
    out = [pose]
    for dur, v, w in segments:
        for _ in range(int(round(dur / dt))):
            pose = integrate_unicycle(pose, v, w, dt)
            out.append(pose)
    return np.array(out)


def follow_path(path: np.ndarray, dt: float = 0.02, p: BaseFollowerParams = BaseFollowerParams(), start: np.ndarray | None = None):
    """Run Algorithm 3 along a reference path with the kinematic model (5.47).

    Returns (robot poses (T, 3), commands (T, 2) [v, omega], branch names (T,)).
    """
    pose = np.array(path[0] if start is None else start, float)
    poses, cmds, branches = [], [], []
    for ref in path:
        v, w, br = follow_command(pose, ref, p)
        poses.append(pose)
        cmds.append((v, w))
        branches.append(br)
        pose = integrate_unicycle(pose, v, w, dt)
    return np.array(poses), np.array(cmds), branches
