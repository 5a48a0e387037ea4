"""A kinematic human model of the 23 MVN segments and generated motions (numerics only).

Frames follow MVN: global x forward (at the start), y left, z up, metres; in the neutral pose
(standing, arms hanging) every segment orientation is the identity, and a segment's position
is its origin, the joint with its parent (Right Forearm = right elbow, Right Hand = right
wrist, Right Lower Leg = right knee, Right Foot = right ankle).

Segment lengths are fractions of the body height ``H`` after Winter, *Biomechanics and Motor
Control of Human Movement* (4th ed., 2009, fig. 4.1): heights above the floor of the hip joint
0.530 H, knee 0.285 H, ankle 0.039 H, shoulder joint 0.818 H, chin 0.870 H; shoulder width
0.259 H, hip width 0.191 H, foot length 0.152 H; hence upper arm 0.818 - 0.630 = 0.188 H,
forearm 0.630 - 0.485 = 0.145 H, thigh 0.245 H, shank 0.246 H (:data:`RATIOS`). The spine
points L5, L3, T12, T8 are placed between hip and shoulder height at the fractions of
:data:`SPINE`; the clavicle origins (Right/Left Shoulder) 0.02 H beside the midline,
0.018 H below the shoulder joints; the toe origin (ball of the foot) 0.068 H ahead of and
0.030 H below the ankle.

Two-link limbs (arm: shoulder-elbow-wrist, leg: hip-knee-ankle) are solved in closed form from
the end point: the middle joint lies on the circle of the law of cosines, on the side of a
hint direction (elbow down-and-back, knee forward). The hinge axis of the two segments is
their common y axis (:func:`limb`).

Motions: :func:`spiral` (the right hand draws a widening spiral in the frontal plane in front
of the shoulder, torso still, as in thesis fig. 5.17) and :func:`walk` (the pelvis follows a
path with two turns and a backward step, feet alternate stance and swing, thesis fig. 5.21).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfdkit_xsens.recording import Motion
from lfdkit_xsens.rotations import matrix_to_quat, rot_y, rot_z
from lfdkit_xsens.segments import N_SEGMENTS, segment_index

#: Winter (2009) fig. 4.1 ratios of the body height H
RATIOS: dict[str, float] = {
    "hip_height": 0.530, "knee_height": 0.285, "ankle_height": 0.039, "shoulder_height": 0.818,
    "chin_height": 0.870, "shoulder_width": 0.259, "hip_width": 0.191, "foot_length": 0.152,
    "upper_arm": 0.188, "forearm": 0.145, "thigh": 0.245, "shank": 0.246,
}
#: heights of the spine points above the pelvis origin, as fractions of H
SPINE: dict[str, float] = {"L5": 0.030, "L3": 0.080, "T12": 0.130, "T8": 0.190,
                           "Neck": 0.818 - 0.530, "Head": 0.870 - 0.530}


@dataclass(frozen=True)
class HumanModel:
    """Segment lengths (m) of a person of ``height`` m (:data:`RATIOS`)."""

    height: float = 1.75

    def __getattr__(self, name: str) -> float:
        if name in RATIOS:
            return RATIOS[name] * self.height
        raise AttributeError(name)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def limb(root: np.ndarray, end: np.ndarray, l1: float, l2: float, hint: np.ndarray,
         flip: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form two-link limb: middle joint ``(3,)`` and the ``(3, 3)`` orientations of
    the proximal and distal segments, z axis along the segment towards its parent.

    ``end`` is pulled onto the reachable shell when farther than ``0.999 (l1 + l2)``. The
    middle joint lies on the side of ``hint`` (a direction, not parallel to root->end).
    The hinge (common y axis) is ``-(u1 x u2)`` for an elbow, ``+(u1 x u2)`` for a knee
    (``flip``), so that the neutral, straight limb has identity orientations.
    """
    d_vec = end - root
    d = float(np.linalg.norm(d_vec))
    n = d_vec / d
    d = min(d, 0.999 * (l1 + l2))
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)  # distance root -> circle centre along n
    r = np.sqrt(max(l1 * l1 - a * a, 0.0))
    u = _unit(hint - np.dot(hint, n) * n)
    mid = root + a * n + r * u
    end = root + d * n
    u1, u2 = _unit(mid - root), _unit(end - mid)
    y = np.cross(u1, u2)
    y = (y if flip else -y) / np.linalg.norm(y)
    R1 = np.column_stack([np.cross(y, -u1), y, -u1])
    R2 = np.column_stack([np.cross(y, -u2), y, -u2])
    return mid, R1, R2


def elbow_angle(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Angle phi (rad) between elbow->wrist and elbow->shoulder (thesis fig. 5.17); arrays
    ``(..., 3)`` -> ``(...)``; pi for a straight arm."""
    a = np.asarray(shoulder) - elbow
    b = np.asarray(wrist) - elbow
    c = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(c, -1.0, 1.0))


class _Pose:
    """Positions ``(23, 3)`` and orientation matrices ``(23, 3, 3)`` being filled."""

    def __init__(self) -> None:
        self.p = np.zeros((N_SEGMENTS, 3))
        self.R = np.tile(np.eye(3), (N_SEGMENTS, 1, 1))

    def set(self, name: str, p: np.ndarray, R: np.ndarray) -> None:
        i = segment_index(name)
        self.p[i], self.R[i] = p, R


def pose(model: HumanModel, pelvis: np.ndarray, heading: float, right_wrist: np.ndarray | None = None,
         left_wrist: np.ndarray | None = None, right_ankle: np.ndarray | None = None,
         left_ankle: np.ndarray | None = None, right_foot_heading: float | None = None,
         left_foot_heading: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(23, 3)`` m and orientations ``(23, 3, 3)`` of a pose: pelvis origin
    ``(3,)``, heading (rad about z); wrists / ankles ``(3,)`` world targets (None: hanging
    arm / standing leg); feet flat with the given headings (default: the pelvis heading)."""
    H = model.height
    Rp = rot_z(heading)
    out = _Pose()
    out.set("Pelvis", pelvis, Rp)
    for name, h in SPINE.items():
        out.set(name, pelvis + Rp @ np.array([0.0, 0.0, h * H]), Rp)
    fwd, down = Rp[:, 0], np.array([0.0, 0.0, -1.0])
    for side, sign, wrist in (("Right", -1.0, right_wrist), ("Left", 1.0, left_wrist)):
        shoulder = pelvis + Rp @ np.array([0.0, sign * model.shoulder_width / 2, SPINE["Neck"] * H])
        out.set(f"{side} Shoulder", pelvis + Rp @ np.array([0.0, sign * 0.02 * H, (SPINE["Neck"] - 0.018) * H]), Rp)
        if wrist is None:
            wrist = shoulder + 0.98 * (model.upper_arm + model.forearm) * (down + 0.05 * fwd)
        elbow, R1, R2 = limb(shoulder, wrist, model.upper_arm, model.forearm, down - 0.3 * fwd, flip=False)
        out.set(f"{side} Upper Arm", shoulder, R1)
        out.set(f"{side} Forearm", elbow, R2)
        out.set(f"{side} Hand", elbow + model.forearm * -R2[:, 2], R2)
    for side, sign, ankle, fh in (("Right", -1.0, right_ankle, right_foot_heading),
                                  ("Left", 1.0, left_ankle, left_foot_heading)):
        hip = pelvis + Rp @ np.array([0.0, sign * model.hip_width / 2, 0.0])
        if ankle is None:
            ankle = np.array([hip[0], hip[1], model.ankle_height]) + 0.02 * fwd
        knee, R1, R2 = limb(hip, ankle, model.thigh, model.shank, fwd, flip=True)
        Rf = rot_z(heading if fh is None else fh)
        foot = knee + model.shank * -R2[:, 2]
        out.set(f"{side} Upper Leg", hip, R1)
        out.set(f"{side} Lower Leg", knee, R2)
        out.set(f"{side} Foot", foot, Rf)
        out.set(f"{side} Toe", foot + Rf @ np.array([0.068 * H, 0.0, -0.030 * H]), Rf)
    return out.p, out.R


def _motion(t: np.ndarray, poses: list[tuple[np.ndarray, np.ndarray]]) -> Motion:
    pos = np.stack([p for p, _ in poses])
    quat = np.stack([[matrix_to_quat(R) for R in Rs] for _, Rs in poses])
    return Motion(t=t, positions=pos, quaternions=quat)


def spiral(model: HumanModel | None = None, duration: float = 10.0, rate: float = 60.0,
           turns: float = 3.0, r0: float = 0.03, r1: float = 0.15, reach: float = 0.75) -> Motion:
    """Standing person whose right wrist draws an outward spiral (radius ``r0`` -> ``r1`` m,
    ``turns`` turns) in the frontal plane centred ``reach (upper arm + forearm)`` in front of
    the right shoulder, for ``duration`` s at ``rate`` Hz."""
    model = model or HumanModel()
    t = np.arange(int(round(duration * rate)) + 1) / rate
    pelvis = np.array([0.0, 0.0, model.hip_height])
    shoulder = pelvis + np.array([0.0, -model.shoulder_width / 2, SPINE["Neck"] * model.height])
    centre = shoulder + np.array([reach * (model.upper_arm + model.forearm), 0.0, -0.10])
    s = t / t[-1]
    ang = 2 * np.pi * turns * s
    rad = r0 + (r1 - r0) * s
    poses = []
    for k in range(t.size):
        w = centre + np.array([0.0, rad[k] * np.cos(ang[k]), rad[k] * np.sin(ang[k])])
        poses.append(pose(model, pelvis, 0.0, right_wrist=w))
    return _motion(t, poses)


def walk_path(duration: float, rate: float, speed: float = 0.8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pelvis arc length ``s`` (m, signed), and the path as functions of arc length:
    returns ``t`` ``(T,)``, ``s`` ``(T,)`` and a lookup grid ``(N, 4)`` of ``(s, x, y, heading)``.

    Schedule (fractions of ``duration``): 0-0.1 stand, then walk forward at ``speed`` m/s,
    turning left by 90 deg over 0.25-0.40 and right by 90 deg over 0.55-0.70; at 0.80-0.90 one
    backward step (speed reversed), then stand.
    """
    t = np.arange(int(round(duration * rate)) + 1) / rate
    f = t / duration
    v = np.where((f >= 0.1) & (f < 0.8), speed, 0.0)
    v = np.where((f >= 0.82) & (f < 0.90), -0.5 * speed, v)
    # smooth starts/stops: moving average over 0.3 s
    k = max(1, int(0.3 * rate))
    v = np.convolve(v, np.ones(k) / k, mode="same")
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / rate)])
    turn_rate = np.zeros_like(f)
    turn_rate[(f >= 0.25) & (f < 0.40)] = (np.pi / 2) / (0.15 * duration)
    turn_rate[(f >= 0.55) & (f < 0.70)] = -(np.pi / 2) / (0.15 * duration)
    # heading as a function of arc length (so that a backward step retraces the path)
    grid_s = np.linspace(-1.0, float(s.max()) + 1.0, 4000)
    # turn rate per metre = turn rate per second / speed, applied where the walk is forward
    heading_t = np.concatenate([[0.0], np.cumsum(0.5 * (turn_rate[1:] + turn_rate[:-1]) / rate)])
    fwd = v > 1e-9
    s_f, h_f = s[fwd], heading_t[fwd]
    order = np.argsort(s_f, kind="stable")
    s_f, h_f = s_f[order], h_f[order]
    keep = np.concatenate([[True], np.diff(s_f) > 1e-12])
    grid_h = np.interp(grid_s, s_f[keep], h_f[keep])
    ds = np.diff(grid_s, prepend=grid_s[0])
    gx = np.cumsum(np.cos(grid_h) * ds)
    gy = np.cumsum(np.sin(grid_h) * ds)
    gx -= np.interp(0.0, grid_s, gx)
    gy -= np.interp(0.0, grid_s, gy)
    return t, s, np.column_stack([grid_s, gx, gy, grid_h])


def _on_path(grid: np.ndarray, s: float) -> tuple[float, float, float]:
    return (float(np.interp(s, grid[:, 0], grid[:, 1])), float(np.interp(s, grid[:, 0], grid[:, 2])),
            float(np.interp(s, grid[:, 0], grid[:, 3])))


def walk(model: HumanModel | None = None, duration: float = 20.0, rate: float = 60.0,
         speed: float = 0.8, step: float | None = None, lift: float = 0.06) -> Motion:
    """Walking along :func:`walk_path` (two turns and a backward step) at ``rate`` Hz.

    Feet: with stride ``2 step`` (default ``step = 0.2 H``), each foot is planted for half a
    stride of pelvis travel and swings (raised by ``lift sin``) during the other half, the
    two feet half a stride apart; a planted foot sits on the path, ``hip_width / 2`` to its
    side, flat with the path heading. The pelvis bobs by 1 cm at twice the step frequency;
    the arms swing opposite to the legs.
    """
    model = model or HumanModel()
    step = 0.2 * model.height if step is None else step
    stride = 2 * step
    t, s, grid = walk_path(duration, rate, speed)
    z0 = 0.96 * model.hip_height
    poses = []
    for k in range(t.size):
        x, y, h = _on_path(grid, s[k])
        w_bob = s[k] / step
        pelvis = np.array([x, y, z0 + 0.005 * np.cos(2 * np.pi * w_bob)])
        ankles, headings = [], []
        for offset, sign in ((0.0, -1.0), (step, 1.0)):  # right foot, left foot
            w = (s[k] - offset) / stride
            i = np.floor(w)
            frac = w - i
            g = 0.0 if frac < 0.5 else 0.5 - 0.5 * np.cos(2 * np.pi * (frac - 0.5))  # 0 -> 1 smooth
            sigma = offset + stride * (i + g) + 0.25 * stride
            fx, fy, fh = _on_path(grid, sigma)
            n = np.array([-np.sin(fh), np.cos(fh), 0.0])
            up = lift * np.sin(np.pi * 2 * (frac - 0.5)) if frac >= 0.5 else 0.0
            ankles.append(np.array([fx, fy, model.ankle_height + up]) + sign * model.hip_width / 2 * n)
            headings.append(fh)
        Rp = rot_z(h)
        swing = 0.25 * np.sin(2 * np.pi * s[k] / stride)
        wrists = []
        for sign, phase in ((-1.0, 1.0), (1.0, -1.0)):
            shoulder = pelvis + Rp @ np.array([0.0, sign * model.shoulder_width / 2, SPINE["Neck"] * model.height])
            hang = Rp @ rot_y(-phase * swing) @ np.array([0.05, 0.0, -1.0])
            wrists.append(shoulder + 0.96 * (model.upper_arm + model.forearm) * hang / np.linalg.norm(hang))
        poses.append(pose(model, pelvis, h, right_wrist=wrists[0], left_wrist=wrists[1],
                          right_ankle=ankles[0], left_ankle=ankles[1],
                          right_foot_heading=headings[0], left_foot_heading=headings[1]))
    return _motion(t, poses)
