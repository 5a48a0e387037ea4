"""The human-to-TIAGo correspondence map, thesis (5.41)-(5.46) (numerics only).

Poses are homogeneous transforms ``T_a^b`` ``(4, 4)`` = ``[[R_a^b, p_a^b], [0, 1]]``, the pose of
frame b in frame a (5.41). Person frames: po (capture origin, arbitrary), pf (footprint: the
pelvis projected onto the floor, with the pelvis yaw), pt (torso/chest, MVN ``T8``), ps
(shoulder: the shoulder joint with the chest orientation), pe (elbow: MVN ``Forearm`` origin and
orientation), pw (wrist: MVN ``Hand``). Robot frames: ro (world), rf (base footprint), rt (torso),
rs (shoulder; on TIAGo the torso frame, thesis fig. 5.15), re (elbow), rw (wrist).

Map (person -> robot targets), with the calibration of :meth:`Correspondence.calibrate`:

* rotations, (5.42) in the general form ``R_ra^rb = sR_ra^pa R_pa^pb sR_pb^rb``; the thesis
  prints ``sR_ra^pa R_pa^pb``, which equals it when ``sR_pb^rb = I`` and otherwise does not
  give back the calibration pose (../shared/seed/correspondence-reading.md, checked against the
  thesis text);
* footprint (5.43): ``p_ro^rf = p_po^pf``, after the origins are matched once:
  ``T_ro^po = T_ro^rf* (T_po^pf*)^-1`` (``*``: the calibration sample; as Algorithm 3);
* torso (5.44): ``p_rf^rt = L_rf^rt sR_rf^pf p_pf^pt / |p_pf^pt|``;
* elbow (5.45): ``p_rs^re = L_rs^re sR_rs^ps p_ps^pe / |p_ps^pe|``;
* wrist (5.46): ``p_rs^rw = p_rs^re + L_re^rw sR_rs^ps (p_ps^pw - p_ps^pe) / |p_ps^pw - p_ps^pe|``.

This is the generalised scaling model: each segment keeps the person's direction and takes the
robot's length. The thesis uses the directions of person frames directly in robot frames; here
they are premultiplied by the calibration rotation of the frame pair (``sR_rf^pf``,
``sR_rs^ps``), which is the identity when the frames are aligned in the sample pose, so the
printed equations are the special case. Robot lengths ``L`` are taken from the robot's sample
pose (``L_rf^rt`` may be given instead: the thesis uses the base-to-torso height with the torso
fully extended).

``sR_ra^pa = (R_ro^ra*)^T R_ro^po R_po^pa*``: the rotation from the robot frame to the
person's equivalent frame in the calibration sample, both in the robot's world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfdkit_xsens.rotations import quat_to_matrix
from lfdkit_xsens.segments import segment_index


def transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(4, 4)`` homogeneous transform of a rotation ``(3, 3)`` and a translation ``(3,)``."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform ``(4, 4)`` (``[R^T, -R^T p]``)."""
    R, p = T[:3, :3], T[:3, 3]
    return transform(R.T, -R.T @ p)


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not n > 1e-9:
        raise ValueError(f"correspondence: the {what} has zero length; its direction is undefined")
    return v / n


@dataclass(frozen=True)
class Frames:
    """Five frames in a world frame, each ``(4, 4)``: footprint, torso, shoulder, elbow, wrist
    (person: ``T_po^pf, T_po^pt, T_po^ps, T_po^pe, T_po^pw``; robot: the same with r)."""

    footprint: np.ndarray
    torso: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray


@dataclass(frozen=True)
class Targets:
    """Robot targets (thesis 5.4.3): ``base`` = ``T_ro^rf`` (world), ``torso`` = ``T_rf^rt``,
    ``elbow`` = ``T_rs^re``, ``wrist`` = ``T_rs^rw`` (shoulder frame), all ``(4, 4)``."""

    base: np.ndarray
    torso: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray


def footprint_of(pelvis: np.ndarray, floor_z: float = 0.0) -> np.ndarray:
    """``T_po^pf`` of a pelvis pose ``(4, 4)``: the pelvis origin projected onto the floor
    (``z = floor_z``), rotated by the pelvis yaw (heading of its x axis in the floor plane)."""
    R = pelvis[:3, :3]
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    c, s = np.cos(yaw), np.sin(yaw)
    return transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]),
                     np.array([pelvis[0, 3], pelvis[1, 3], floor_z]))


def person_frames(positions: np.ndarray, quaternions: np.ndarray, side: str = "right",
                  floor_z: float = 0.0) -> Frames:
    """Person frames from one MVN sample: ``positions`` ``(23, 3)`` m, ``quaternions``
    ``(23, 4)`` (w, x, y, z); ``side`` is the arm mapped (``right`` or ``left``)."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    S = side.capitalize()

    def seg(name: str) -> np.ndarray:
        i = segment_index(name)
        return transform(quat_to_matrix(quaternions[i]), np.asarray(positions[i], dtype=np.float64))

    chest = seg("T8")
    shoulder = transform(chest[:3, :3], positions[segment_index(f"{S} Upper Arm")])
    return Frames(footprint=footprint_of(seg("Pelvis"), floor_z), torso=chest, shoulder=shoulder,
                  elbow=seg(f"{S} Forearm"), wrist=seg(f"{S} Hand"))


@dataclass(frozen=True)
class Correspondence:
    """A calibrated correspondence map (see the module docstring)."""

    T_ro_po: np.ndarray       # (4, 4) person origin in the robot world
    sR_rf_pf: np.ndarray      # (3, 3)
    sR_pt_rt: np.ndarray      # (3, 3)
    sR_rs_ps: np.ndarray      # (3, 3)
    sR_pe_re: np.ndarray      # (3, 3)
    sR_pw_rw: np.ndarray      # (3, 3)
    L_torso: float            # L_rf^rt, m
    L_upper: float            # L_rs^re, m
    L_fore: float             # L_re^rw, m

    @classmethod
    def calibrate(cls, person: Frames, robot: Frames, torso_length: float | None = None) -> Correspondence:
        """Calibrate from one sample of an equivalent pose of ``person`` (frames in po) and
        ``robot`` (frames in ro)."""
        T_ro_po = robot.footprint @ inverse(person.footprint)  # (5.43), Algorithm 3

        def sR(ra: np.ndarray, pa: np.ndarray) -> np.ndarray:  # sR_ra^pa
            return ra[:3, :3].T @ (T_ro_po[:3, :3] @ pa[:3, :3])

        p_rs_re = (inverse(robot.shoulder) @ robot.elbow)[:3, 3]
        p_rs_rw = (inverse(robot.shoulder) @ robot.wrist)[:3, 3]
        L_t = float(np.linalg.norm((inverse(robot.footprint) @ robot.torso)[:3, 3])) \
            if torso_length is None else float(torso_length)
        return cls(T_ro_po=T_ro_po, sR_rf_pf=sR(robot.footprint, person.footprint),
                   sR_pt_rt=sR(robot.torso, person.torso).T, sR_rs_ps=sR(robot.shoulder, person.shoulder),
                   sR_pe_re=sR(robot.elbow, person.elbow).T, sR_pw_rw=sR(robot.wrist, person.wrist).T,
                   L_torso=L_t, L_upper=float(np.linalg.norm(p_rs_re)),
                   L_fore=float(np.linalg.norm(p_rs_rw - p_rs_re)))

    def map(self, person: Frames) -> Targets:
        """Robot targets for the person frames of one sample (5.42)-(5.46)."""
        T_pf_pt = inverse(person.footprint) @ person.torso
        T_ps_pe = inverse(person.shoulder) @ person.elbow
        T_ps_pw = inverse(person.shoulder) @ person.wrist
        base = self.T_ro_po @ person.footprint                                   # (5.43), R: (5.42)
        base[:3, :3] = base[:3, :3] @ self.sR_rf_pf.T                            # sR_pf^rf = (sR_rf^pf)^T
        torso = transform(self.sR_rf_pf @ T_pf_pt[:3, :3] @ self.sR_pt_rt,       # (5.42)
                          self.L_torso * self.sR_rf_pf @ _unit(T_pf_pt[:3, 3], "footprint-torso vector"))  # (5.44)
        p_e = self.L_upper * self.sR_rs_ps @ _unit(T_ps_pe[:3, 3], "upper arm")                         # (5.45)
        p_w = p_e + self.L_fore * self.sR_rs_ps @ _unit(T_ps_pw[:3, 3] - T_ps_pe[:3, 3], "forearm")    # (5.46)
        elbow = transform(self.sR_rs_ps @ T_ps_pe[:3, :3] @ self.sR_pe_re, p_e)
        wrist = transform(self.sR_rs_ps @ T_ps_pw[:3, :3] @ self.sR_pw_rw, p_w)
        return Targets(base=base, torso=torso, elbow=elbow, wrist=wrist)
