"""Tests of the built-in interface specs (lfdkit.builtins.interfaces)."""

from __future__ import annotations

import numpy as np
import pytest

import lfdkit
from lfdkit.builtins.interfaces import FilesSpec, LasaSpec
from lfdkit.data import Demonstration
from lfdkit.data.formats import write
from lfdkit.errors import DataError, SpecError


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


def test_lasa_from_mapping(rng):
    src = lfdkit.build("interface", {"type": "lasa", "shapes": ["GShape"], "demos": [0, 1, 2],
                                     "subsample": 10})
    demos = src.load(rng)
    assert [d.name for d in demos] == ["GShape-0", "GShape-1", "GShape-2"]
    assert all(len(d) == 100 for d in demos)
    assert len(lfdkit.build("interface", {"type": "lasa"}).load(rng)) == 7


@pytest.mark.parametrize("mapping, field", [
    ({"type": "lasa", "shapes": ["Gshape"]}, "did you mean 'GShape'"),
    ({"type": "lasa", "shapes": []}, "shapes"),
    ({"type": "lasa", "demos": [7]}, "0-6"),
    ({"type": "lasa", "demos": "some"}, "demos"),
    ({"type": "lasa", "subsample": 0}, "subsample"),
    ({"type": "lasa", "subsample": "10"}, "subsample"),
    ({"type": "lasa", "resample": 1}, "at least 2"),
    ({"type": "lasa", "shape": ["GShape"]}, "shape"),
    ({"type": "files"}, "paths"),
    ({"type": "files", "paths": ["a"], "format": "xls"}, "format"),
    ({"type": "files", "paths": ["a"], "resample": 1}, "at least 2"),
])
def test_bad_mappings(mapping, field):
    with pytest.raises(SpecError, match=field):
        lfdkit.build("interface", mapping)


def test_files_relative_to_base_dir(tmp_path, rng):
    (tmp_path / "demos").mkdir()
    t = np.linspace(0, 1, 20)
    for i in range(2):
        write(Demonstration(f"d{i}", t, {"x": t * i}, attrs={"radius": 0.5 + i}),
              tmp_path / "demos" / f"d{i}.csv")
    src = lfdkit.build("interface", {"type": "files", "paths": ["demos/*.csv"], "subsample": 2})
    demos = src.load(rng, base_dir=tmp_path)
    assert [d.name for d in demos] == ["d0", "d1"] and len(demos[0]) == 10
    assert demos[1].attrs == {"radius": 1.5}
    with pytest.raises(DataError, match="no demonstration files match"):
        src.load(rng, base_dir=tmp_path / "demos")


def test_specs_registered_and_documented():
    for cls in (LasaSpec, FilesSpec):
        assert cls.kind == "interface"
        doc = cls.__doc__ or ""
        for name in cls.model_fields:
            if name != "type":
                assert name in doc, f"{cls.__name__} does not document {name}"
    from lfdkit.registry import get_registry

    names = {c.type_name() for c in get_registry().spec_classes("interface")}
    assert {"lasa", "files"} <= names


def test_synthetic_door_from_mapping(rng):
    from lfdkit.builtins.interfaces import SyntheticDoorSpec

    src = lfdkit.build("interface", {"type": "synthetic_door", "radii": [0.4, 1], "seed": 2,
                                     "target_angle_deg": 90, "samples": 50})
    demos = src.load(rng)
    assert [d.name for d in demos] == ["door-r0.4-0", "door-r0.4-1", "door-r1-0", "door-r1-1"]
    assert all(len(d) == 50 for d in demos)
    assert demos[0].attrs["target_angle"] == pytest.approx(np.pi / 2)
    again = lfdkit.build("interface", {"type": "synthetic_door", "radii": [0.4, 1], "seed": 2,
                                       "target_angle_deg": 90, "samples": 50})
    np.testing.assert_array_equal(again.load(np.random.default_rng(99))[3]["x"], demos[3]["x"])
    for bad in ({"target_angle_deg": 180}, {"samples": 1}, {"radii": [0.5, -1]},
                {"pause_probability": 1.5}, {"noise": -0.1}, {"radius": [1]}):
        with pytest.raises(SpecError):
            lfdkit.build("interface", {"type": "synthetic_door", **bad})
    doc = SyntheticDoorSpec.__doc__ or ""
    assert all(name in doc for name in SyntheticDoorSpec.model_fields if name != "type")


def test_letters_from_mapping(rng):
    from lfdkit.builtins.interfaces import LettersSpec

    src = lfdkit.build("interface", {"type": "letters", "letters": ["G", "W"], "sizes": [3, 5],
                                     "demos": [0, 1], "resample": 30})
    demos = src.load(rng)
    assert [d.name for d in demos][:3] == ["G-3-0", "G-3-1", "G-5-0"] and len(demos) == 8
    assert all(len(d) == 30 for d in demos)
    assert len(lfdkit.build("interface", {"type": "letters", "subsample": 50}).load(rng)) == 100
    for bad in ({"letters": ["A"]}, {"sizes": [0]}, {"sizes": [2, 2]}, {"demos": [7]},
                {"unit_height": 0}, {"resample": 1}):
        with pytest.raises(SpecError):
            lfdkit.build("interface", {"type": "letters", **bad})
    doc = LettersSpec.__doc__ or ""
    assert all(name in doc for name in LettersSpec.model_fields if name != "type")


@pytest.mark.parametrize("mapping, message", [
    ({"type": "synthetic_door", "seed": -1}, "seed: Input should be greater than or equal to 0, got -1"),
    ({"type": "files", "paths": ["a"], "resample": 10**9}, "resample allows at most 100000 samples"),
    ({"type": "lasa", "resample": 10**6}, "resample allows at most 100000 samples"),
    ({"type": "letters", "resample": 10**6}, "resample allows at most 100000 samples"),
])
def test_seed_and_resample_bounds(mapping, message):
    with pytest.raises(SpecError, match=message):
        lfdkit.build("interface", mapping)


def test_door_teacher_refuses_a_negative_seed():
    from lfdkit.data.synthetic_door import DoorTeacher

    with pytest.raises(DataError, match="synthetic_door: seed must be a whole number >= 0, got -1"):
        DoorTeacher(seed=-1)
    assert len(DoorTeacher(radii=(0.5,), samples=10, seed=np.int64(3)).load()) == 2
