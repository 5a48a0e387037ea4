"""Orientation outputs in the tangent space of a reference rotation (lfdkit.data.orientation)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from lfdkit.data.demonstration import Dataset, Demonstration
from lfdkit.data.orientation import (FRAME_FILE, MAX_ANGLE, OrientationFrame, predict_rotations, read_frame,
                                     recorded_outputs, tangent_channels, with_tangent_units)
from lfdkit.errors import DataError
from lfdkit.lie import so3

DECL = SimpleNamespace(name="rot", quaternion=["qx", "qy", "qz", "qw"], scalar_first=False)
OUTPUTS = ["x", "rot_tx", "rot_ty", "rot_tz"]


def _demo(name: str, rotvecs: np.ndarray, signs: np.ndarray | None = None) -> Demonstration:
    q = Rotation.from_rotvec(rotvecs).as_quat()  # an independent quaternion implementation
    if signs is not None:
        q = q * signs[:, None]
    n = len(q)
    return Demonstration(name, np.linspace(0.0, 1.0, n),
                         {"x": np.linspace(0.0, 1.0, n), "qx": q[:, 0], "qy": q[:, 1], "qz": q[:, 2], "qw": q[:, 3]})


def _data(seed: int = 0, k: int = 4, n: int = 30) -> Dataset:
    rng = np.random.default_rng(seed)
    centre = Rotation.from_rotvec([0.5, -0.9, 1.2])
    demos = []
    for i in range(k):
        walk = np.cumsum(0.05 * rng.standard_normal((n, 3)), axis=0) + 0.3 * rng.standard_normal(3)
        demos.append(_demo(f"d{i}", (centre * Rotation.from_rotvec(walk)).as_rotvec()))
    return Dataset(demos)


def _quats(d: Demonstration) -> np.ndarray:
    return np.stack([d.channels[c] for c in DECL.quaternion], axis=1)


def test_tangent_channels_and_recorded_outputs() -> None:
    assert tangent_channels("rot") == ["rot_tx", "rot_ty", "rot_tz"]
    assert recorded_outputs(OUTPUTS, [DECL]) == ["x", "qx", "qy", "qz", "qw"]
    assert recorded_outputs(["x"], []) == ["x"]


def test_reference_is_the_karcher_mean_of_the_training_samples_only() -> None:
    data = _data()
    train, test = data.split(["d3"])
    frame = OrientationFrame.fit(train, OUTPUTS, [DECL])
    samples = np.concatenate([so3.quat_to_axis_angle(_quats(d)) for d in train])
    assert so3.geodesic_distance(frame.references[0], so3.karcher_mean(samples)) < 1e-12
    everything = OrientationFrame.fit(data, OUTPUTS, [DECL])
    assert so3.geodesic_distance(frame.references[0], everything.references[0]) > 1e-3  # the test demo would move it
    assert frame.columns == ((1, 2, 3),)


def test_apply_gives_log_at_the_reference_and_maps_back_to_exact_unit_quaternions() -> None:
    data = _data()
    frame = OrientationFrame.fit(data, OUTPUTS, [DECL])
    out = frame.apply(data)
    for d, e in zip(data, out):
        xi = np.stack([e.channels[c] for c in tangent_channels("rot")], axis=1)
        R = Rotation.from_rotvec(frame.references[0]) * Rotation.from_rotvec(xi)
        np.testing.assert_allclose(R.as_matrix(), Rotation.from_quat(_quats(d)).as_matrix(), atol=1e-12)
        assert e.units["rot_tx"] == "rad" and set(d.channels) < set(e.channels)
        mean = np.column_stack([d.channels["x"], xi])
        rot = frame.rotations(mean, np.full_like(mean, 1e-4))["rot"]
        np.testing.assert_allclose(np.linalg.norm(rot.quaternion, axis=1), 1.0, atol=1e-15)
        angle = so3.geodesic_distance(so3.quat_to_axis_angle(rot.quaternion), so3.quat_to_axis_angle(_quats(d)))
        assert np.max(angle) < 1e-10
        np.testing.assert_allclose(rot.matrix, R.as_matrix(), atol=1e-12)
        # hemisphere of the reference quaternion
        assert np.all(rot.quaternion @ so3.axis_angle_to_quat(frame.references[0]) >= 0)


def test_quaternion_signs_do_not_matter() -> None:
    data = _data()
    rng = np.random.default_rng(7)
    flipped = Dataset(_demo(d.name, so3.quat_to_axis_angle(_quats(d)), np.where(rng.random(len(d)) < 0.5, -1.0, 1.0))
                      for d in data)
    a = OrientationFrame.fit(data, OUTPUTS, [DECL])
    b = OrientationFrame.fit(flipped, OUTPUTS, [DECL])
    assert so3.geodesic_distance(a.references[0], b.references[0]) < 1e-12
    for d, e in zip(a.apply(data), b.apply(flipped)):
        for c in tangent_channels("rot"):
            np.testing.assert_allclose(d.channels[c], e.channels[c], atol=1e-12)


def test_scalar_first_channels() -> None:
    data = _data()
    decl = SimpleNamespace(name="rot", quaternion=["qw", "qx", "qy", "qz"], scalar_first=True)  # (w, x, y, z)
    a = OrientationFrame.fit(data, OUTPUTS, [DECL]).apply(data)
    frame = OrientationFrame.fit(data, OUTPUTS, [decl])
    b = frame.apply(data)
    for c in tangent_channels("rot"):
        np.testing.assert_allclose(a[0].channels[c], b[0].channels[c], atol=1e-12)
    xi = np.stack([b[0].channels[c] for c in tangent_channels("rot")], axis=1)
    q = frame.rotations(np.column_stack([b[0].channels["x"], xi]), np.zeros((len(xi), 4)))["rot"].quaternion
    q_xyzw = q[:, [1, 2, 3, 0]]  # returned scalar first, as declared
    angle = so3.geodesic_distance(so3.quat_to_axis_angle(q_xyzw), so3.quat_to_axis_angle(_quats(data[0])))
    assert np.max(angle) < 1e-10


def test_samples_near_pi_from_the_reference_are_refused() -> None:
    data = _data(k=2)
    frame = OrientationFrame.fit(data, OUTPUTS, [DECL])
    ref = frame.references[0]
    far = so3.log_map(so3.exp_map(ref) @ so3.exp_map(np.array([0.0, 0.0, MAX_ANGLE + 0.05])))
    near = so3.log_map(so3.exp_map(ref) @ so3.exp_map(np.array([0.0, 0.0, MAX_ANGLE - 0.05])))
    frame.apply(Dataset([_demo("ok", np.array([near, near]))]))
    with pytest.raises(DataError, match=r"'bad'.*sample 1 is 164\.9 deg from the reference"):
        frame.apply(Dataset([_demo("bad", np.array([near, far]))]))


def test_zero_or_missing_quaternions_are_data_errors() -> None:
    d = _data(k=1)[0]
    zero = d.replace(channels={**d.channels, "qx": np.where(np.arange(len(d)) == 4, 0.0, d.channels["qx"]),
                               "qy": np.where(np.arange(len(d)) == 4, 0.0, d.channels["qy"]),
                               "qz": np.where(np.arange(len(d)) == 4, 0.0, d.channels["qz"]),
                               "qw": np.where(np.arange(len(d)) == 4, 0.0, d.channels["qw"])})
    with pytest.raises(DataError, match="norm 0 at sample 4"):
        OrientationFrame.fit(Dataset([zero]), OUTPUTS, [DECL])
    lacking = d.replace(channels={k: v for k, v in d.channels.items() if k != "qw"})
    with pytest.raises(DataError, match="missing qw"):
        OrientationFrame.fit(Dataset([lacking]), OUTPUTS, [DECL])


def test_covariance_is_the_tangent_covariance_moved_to_the_predicted_rotation() -> None:
    frame = OrientationFrame(("rot",), (("qx", "qy", "qz", "qw"),), (False,), np.array([[0.3, 0.2, -0.4]]), ((0, 1, 2),))
    mu = np.array([[0.9, -0.6, 0.5]])
    var = np.array([[4e-4, 1e-4, 9e-4]])
    rot = frame.rotations(mu, var)["rot"]
    J = so3.right_jacobian(mu[0])
    np.testing.assert_allclose(rot.cov[0], J @ np.diag(var[0]) @ J.T, rtol=1e-12)
    # Monte Carlo: R_ref exp(mu + e), e ~ N(0, diag(var)), seen from the predicted rotation
    rng = np.random.default_rng(0)
    e = rng.standard_normal((40000, 3)) * np.sqrt(var[0])
    R = so3.exp_map(frame.references[0]) @ so3.exp_map(mu[0] + e)
    delta = so3.relative_log(rot.rotvec[0], so3.log_map(R))
    np.testing.assert_allclose(np.cov(delta.T), rot.cov[0], atol=3e-5)
    assert not np.allclose(rot.cov[0], np.diag(var[0]), atol=3e-5)  # J_r matters at this mu


def test_frame_round_trips_through_json_and_refuses_malformed_files(tmp_path: Path) -> None:
    data = _data()
    frame = OrientationFrame.fit(data, OUTPUTS, [DECL])
    frame.save(tmp_path)
    back = read_frame(tmp_path)
    assert back is not None and back.names == frame.names and back.columns == frame.columns
    np.testing.assert_array_equal(back.references, frame.references)
    assert read_frame(tmp_path / "nowhere") is None
    bad = frame.to_dict()
    bad["outputs"][0]["columns"] = [1, 2]
    (tmp_path / FRAME_FILE).write_text(json.dumps(bad))
    with pytest.raises(DataError, match="malformed orientation frame"):
        read_frame(tmp_path)
    (tmp_path / FRAME_FILE).write_text(json.dumps({"outputs": [{"name": "rot"}]}))
    with pytest.raises(DataError, match="malformed orientation frame"):
        read_frame(tmp_path)


def test_predict_rotations_uses_the_policy_and_its_frame() -> None:
    frame = OrientationFrame(("rot",), (("qx", "qy", "qz", "qw"),), (False,), np.array([[0.0, 0.0, 0.5]]), ((1, 2, 3),))

    class Fixed:  # a policy predicting a constant tangent vector
        input_schema = None
        orientation_frame = frame

        def predict(self, X: np.ndarray) -> SimpleNamespace:
            n = len(X)
            return SimpleNamespace(mean=np.tile([7.0, 0.0, 0.0, 0.25], (n, 1)), var=np.full((n, 4), 1e-6))

    rot = predict_rotations(Fixed(), np.zeros((3, 1)))["rot"]
    np.testing.assert_allclose(rot.rotvec, np.tile([0.0, 0.0, 0.75], (3, 1)), atol=1e-12)
    with pytest.raises(DataError, match="no orientation frame"):
        predict_rotations(SimpleNamespace(predict=Fixed().predict), np.zeros((1, 1)))


def test_with_tangent_units() -> None:
    data = with_tangent_units(_data(k=1), [DECL])
    assert data[0].units["rot_tz"] == "rad"
    assert with_tangent_units(_data(k=1), [])[0].units == {}
