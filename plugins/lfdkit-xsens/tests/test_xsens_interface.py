"""The ``mvnx`` interface (lfdkit_xsens.interface) against lfdkit's interface contract."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import lfdkit
from lfdkit.plugin import DataError, Demonstration
from lfdkit_xsens.commands import save_motion
from lfdkit_xsens.interface import MvnxSpec
from lfdkit_xsens.motion import spiral
from lfdkit_xsens.segments import position_channels


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("xsens")
    m = spiral(duration=1.0, rate=30.0)
    save_motion(m, d / "a.mvnx", {"label": "a"})
    save_motion(m, d / "b.npz", {"source": "generated-spiral"})
    return d


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_builds_from_the_task_file_mapping_and_loads(folder):
    src = lfdkit.build("interface", {"type": "mvnx", "paths": ["*.mvnx", "*.npz"]})
    before = _digest(folder)
    demos = src.load(np.random.default_rng(0), base_dir=folder)
    assert [d.name for d in demos] == ["a", "b"]
    assert all(isinstance(d, Demonstration) for d in demos)
    assert demos[0].attrs["source"] == "mvnx" and demos[0].attrs["frame_rate"] == pytest.approx(30.0)
    assert demos[1].attrs["source"] == "generated-spiral"
    assert np.allclose(demos[0].channels["right_hand_x"], demos[1].channels["right_hand_x"])
    assert _digest(folder) == before  # nothing the user gave changed
    again = src.load(np.random.default_rng(1), base_dir=folder)  # deterministic
    assert all(np.array_equal(a.channels[c], b.channels[c]) for a, b in zip(demos, again) for c in a.channels)


def test_spec_round_trips_and_rejects_unknown_keys():
    spec = MvnxSpec.model_validate({"type": "mvnx", "paths": ["x/*.mvnx"], "segments": ["right_hand"]})
    assert MvnxSpec.model_validate(spec.to_mapping()) == spec
    with pytest.raises(Exception, match="extra"):
        MvnxSpec.model_validate({"type": "mvnx", "paths": ["a"], "colour": 1})
    with pytest.raises(Exception, match="unknown segment"):
        MvnxSpec.model_validate({"type": "mvnx", "paths": ["a"], "segments": ["tail"]})
    with pytest.raises(Exception, match="leaves the task folder"):
        MvnxSpec.model_validate({"type": "mvnx", "paths": ["../a.mvnx"]})


def test_segments_and_subsample_select(folder):
    src = MvnxSpec(type="mvnx", paths=["a.mvnx"], segments=["right_hand", "pelvis"], subsample=2).build()
    (d,) = src.load(None, base_dir=folder)
    assert set(d.channels) == set(position_channels(10) + position_channels(0)) | {
        f"{k}_{c}" for k in ("right_hand", "pelvis") for c in ("qw", "qx", "qy", "qz")}
    assert d.t.size == 16


def test_missing_files_and_duplicate_names_are_data_errors(folder, tmp_path):
    with pytest.raises(DataError, match="matches no .mvnx or .npz"):
        MvnxSpec(type="mvnx", paths=["none*.mvnx"]).build().load(None, base_dir=folder)
    (tmp_path / "sub").mkdir()
    for p in ("a.mvnx",):
        (tmp_path / p).write_bytes((folder / p).read_bytes())
        (tmp_path / "sub" / p).write_bytes((folder / p).read_bytes())
    with pytest.raises(DataError, match="two files give the demonstration name 'a'"):
        MvnxSpec(type="mvnx", paths=["**/*.mvnx"]).build().load(None, base_dir=tmp_path)


def test_passes_lfdkit_interface_contract(folder):
    from lfdkit.testing import check_interface

    demos = check_interface({"type": "mvnx", "paths": ["*.mvnx", "*.npz"]}, base_dir=folder, file_field="paths")
    assert [d.name for d in demos] == ["a", "b"]
