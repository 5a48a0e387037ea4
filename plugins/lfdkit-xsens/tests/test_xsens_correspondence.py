"""The correspondence map (lfdkit_xsens.correspondence) against hand-computed cases."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit_xsens.correspondence import Correspondence, Frames, footprint_of, inverse, person_frames, transform
from lfdkit_xsens.motion import HumanModel, pose
from lfdkit_xsens.rotations import matrix_to_quat, rot_y, rot_z

I3 = np.eye(3)


def _t(p, R=I3):
    return transform(np.asarray(R, float), np.asarray(p, float))


def _person(base=(0.0, 0.0), yaw=0.0, lean=0.0, arm_fwd=0.0, elbow_flex=0.0):
    """Hand-built person frames: footprint at ``base`` with ``yaw``; chest 0.5 m above the
    footprint, leaned forward by ``lean``; shoulder 0.2 m right of the chest; upper arm 0.3 m,
    raised forward by ``arm_fwd``; forearm 0.25 m, flexed by ``elbow_flex`` further."""
    Rf = rot_z(yaw)
    f = _t([base[0], base[1], 0.0], Rf)
    Rt = Rf @ rot_y(lean)
    torso = f @ _t(0.5 * np.array([np.sin(lean), 0.0, np.cos(lean)]), rot_y(lean))
    shoulder = torso @ _t([0.0, -0.2, 0.0])
    Ru = Rt @ rot_y(-arm_fwd)
    elbow = shoulder @ _t(rot_y(-arm_fwd) @ [0, 0, -0.3], rot_y(-arm_fwd))
    wrist = elbow @ _t(rot_y(-elbow_flex) @ [0, 0, -0.25], rot_y(-elbow_flex))
    assert np.allclose(elbow[:3, :3], Ru)
    return Frames(footprint=f, torso=torso, shoulder=shoulder, elbow=elbow, wrist=wrist)


def _robot():
    """Robot sample: base at (2, 1) with yaw 90 deg; torso 1.0 m above the base; the
    shoulder frame is the torso frame; arm 0.4 m + 0.35 m hanging; frames rotated by a fixed
    offset so the calibration rotations are not identities."""
    off = rot_z(0.3) @ rot_y(0.2)
    f = _t([2.0, 1.0, 0.0], rot_z(np.pi / 2))
    torso = f @ _t([0.0, 0.0, 1.0], off)
    elbow = torso @ _t(off.T @ [0, 0, -0.4], off)
    wrist = torso @ _t(off.T @ [0, 0, -0.75], rot_y(0.1))
    return Frames(footprint=f, torso=torso, shoulder=torso, elbow=elbow, wrist=wrist)


@pytest.fixture
def calibrated():
    return Correspondence.calibrate(_person(), _robot())


def test_the_calibration_pose_is_reproduced(calibrated):
    r = _robot()
    out = calibrated.map(_person())
    assert np.allclose(out.base, r.footprint)
    assert np.allclose(out.torso, inverse(r.footprint) @ r.torso)
    assert np.allclose(out.elbow, inverse(r.shoulder) @ r.elbow)
    assert np.allclose(out.wrist, inverse(r.shoulder) @ r.wrist)
    assert (calibrated.L_torso, calibrated.L_upper, calibrated.L_fore) == pytest.approx((1.0, 0.4, 0.35))


def test_footprint_moves_unscaled_in_the_calibrated_world(calibrated):
    # person walks 1.5 m along its x and turns left by 30 deg; the robot (facing +y in its world)
    # moves 1.5 m along +y and turns by the same 30 deg (5.43)
    out = calibrated.map(_person(base=(1.5, 0.0), yaw=np.pi / 6))
    assert np.allclose(out.base[:3, 3], [2.0, 2.5, 0.0])
    assert np.allclose(out.base[:3, :3], rot_z(np.pi / 2 + np.pi / 6))


def test_torso_keeps_direction_and_takes_robot_length(calibrated):
    # lean by 45 deg: p_pf^pt = 0.5 (sin, 0, cos); robot: 1.0 (sin, 0, cos) (5.44)
    out = calibrated.map(_person(lean=np.pi / 4))
    assert np.allclose(out.torso[:3, 3], [np.sqrt(0.5), 0.0, np.sqrt(0.5)])


def test_elbow_and_wrist_directions_scaled_to_robot_lengths():
    # aligned frames (all calibration rotations identity): the printed equations exactly
    person = _person()
    f = _t([0.0, 0.0, 0.0])
    torso = _t([0.0, 0.0, 1.0])
    robot = Frames(footprint=f, torso=torso, shoulder=torso, elbow=torso @ _t([0, 0, -0.4]),
                   wrist=torso @ _t([0, 0, -0.75]))
    c = Correspondence.calibrate(person, robot)
    for R in (c.sR_rf_pf, c.sR_rs_ps, c.sR_pt_rt, c.sR_pe_re, c.sR_pw_rw):
        assert np.allclose(R, I3)
    # arm raised forward 90 deg, elbow flexed 90 deg up: person elbow (0.3, 0, 0), wrist (0.3, 0, 0.25)
    out = c.map(_person(arm_fwd=np.pi / 2, elbow_flex=np.pi / 2))
    assert np.allclose(out.elbow[:3, 3], [0.4, 0.0, 0.0])            # (5.45): 0.4 along +x
    assert np.allclose(out.wrist[:3, 3], [0.4, 0.0, 0.35])           # (5.46): + 0.35 along +z
    assert np.allclose(out.elbow[:3, :3], rot_y(-np.pi / 2))         # (5.42) with sR = I
    assert np.allclose(out.wrist[:3, :3], rot_y(-np.pi))


def test_printed_rotation_form_fails_where_the_general_one_holds(calibrated):
    # with sR_pb^rb != I, the printed (5.42) sR_ra^pa R_pa^pb does not reproduce the sample pose
    p, r = _person(), _robot()
    printed = calibrated.sR_rs_ps @ (inverse(p.shoulder) @ p.elbow)[:3, :3]
    assert not np.allclose(printed, (inverse(r.shoulder) @ r.elbow)[:3, :3])
    assert np.allclose(calibrated.map(p).elbow[:3, :3], (inverse(r.shoulder) @ r.elbow)[:3, :3])


def test_footprint_is_pelvis_on_the_floor_with_its_yaw():
    pelvis = _t([1.0, 2.0, 0.9], rot_z(0.7) @ rot_y(0.3))
    f = footprint_of(pelvis)
    assert np.allclose(f[:3, 3], [1.0, 2.0, 0.0]) and np.allclose(f[:3, :3], rot_z(0.7))


def test_person_frames_from_mvn_segments():
    m = HumanModel()
    pos, Rs = pose(m, np.array([0.5, 0.0, m.hip_height]), 0.4)
    q = np.array([matrix_to_quat(R) for R in Rs])
    fr = person_frames(pos, q)
    assert np.allclose(fr.footprint[:3, 3], [0.5, 0.0, 0.0]) and np.allclose(fr.footprint[:3, :3], rot_z(0.4))
    assert np.allclose(np.linalg.norm((inverse(fr.shoulder) @ fr.elbow)[:3, 3]), m.upper_arm)
    with pytest.raises(ValueError, match="side"):
        person_frames(pos, q, side="middle")
