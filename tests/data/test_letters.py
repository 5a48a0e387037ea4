"""Tests of lfdkit.data.letters (thesis 6.6.2 layout from LASA letters)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.data.lasa import load_demo
from lfdkit.data.letters import load_letters, scale_to_height
from lfdkit.errors import DataError


def test_layout_100_demos_with_exact_heights():
    ds = load_letters()
    assert len(ds) == 100
    assert ds.attr_levels("letter") == ["C", "G", "N", "S"]
    assert ds.attr_levels("size") == [2, 3, 4, 5, 6]
    assert ds.names[:2] == ["C-2-0", "C-2-1"]
    for d in ds:
        assert np.ptp(d["y"]) == pytest.approx(d.attrs["size"] * 8.0, rel=1e-12)
        assert d["x"][-1] == 0.0 and d["y"][-1] == 0.0  # scaled about the end point
    for letter in "CGNS":
        for size in (2, 3, 4, 5, 6):
            assert len(ds.where(letter=letter, size=size)) == 5


def test_scaling_is_uniform_and_keeps_time():
    base = load_demo("GShape", 2)
    d = scale_to_height(base, 40.0)
    f = 40.0 / np.ptp(base["y"])
    for k in ("x", "y", "dx", "dy"):
        np.testing.assert_allclose(d[k], f * base[k])
    np.testing.assert_array_equal(d.t, base.t)


def test_design_with_typed_inputs():
    ds = load_letters(subsample=40)
    assert all(len(d) == 25 for d in ds)
    X, Y = ds.design(["phase", "size", "letter"], ["x", "y"], levels={"letter": ["C", "G", "N", "S"]})
    assert X.shape == (2500, 3) and Y.shape == (2500, 2)
    assert len(np.unique(X, axis=0)) == 500  # 5 replicates per unique input (thesis 6.5)
    assert set(X[:, 2]) == {0.0, 1.0, 2.0, 3.0}


def test_errors():
    with pytest.raises(DataError, match="not LASA letters"):
        load_letters(letters=["A"])
    with pytest.raises(DataError, match="repeats"):
        load_letters(sizes=[2, 2])
    with pytest.raises(DataError, match="positive"):
        load_letters(sizes=[0])
