"""Tests of lfdkit.data.demonstration."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.data import Dataset, Demonstration, phase
from lfdkit.errors import DataError


def demo(name: str = "d0", T: int = 11, **attrs) -> Demonstration:
    t = np.linspace(1.0, 3.0, T)
    return Demonstration(name, t, {"x": t**2, "y": -t}, attrs=attrs, units={"x": "mm"})


def test_phase_endpoints_and_shape():
    s = phase(np.array([2.0, 2.5, 4.0]))
    np.testing.assert_allclose(s, [0.0, 0.25, 1.0])
    d = demo()
    assert d.phase.shape == (11,) and d.phase[0] == 0.0 and d.phase[-1] == 1.0
    np.testing.assert_allclose(d["phase"], (d.t - 1.0) / 2.0)


def test_arrays_are_float64_and_readonly():
    d = Demonstration("a", [0, 1, 2], {"x": [1, 2, 3]})
    assert d.t.dtype == np.float64 and d.channels["x"].dtype == np.float64
    with pytest.raises(ValueError):
        d.t[0] = 5.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_channel_names_demo_channel_and_index(bad):
    x = np.arange(5.0)
    x[3] = bad
    with pytest.raises(DataError, match=r"'rec7'.*channel 'x'.*sample 3"):
        Demonstration("rec7", np.arange(5.0), {"x": x})


def test_nonfinite_time():
    t = np.arange(5.0)
    t[2] = np.nan
    with pytest.raises(DataError, match=r"'r'.*time 't'.*sample 2"):
        Demonstration("r", t, {"x": np.zeros(5)})


def test_mismatched_length():
    with pytest.raises(DataError, match=r"'r'.*channel 'y'.*shape \(4,\).*\(5,\)"):
        Demonstration("r", np.arange(5.0), {"x": np.zeros(5), "y": np.zeros(4)})


@pytest.mark.parametrize("t", [[0, 1, 1, 2], [0, 1, 0.5, 2]])
def test_non_increasing_time(t):
    with pytest.raises(DataError, match=r"'r'.*not strictly increasing at sample 2"):
        Demonstration("r", np.array(t, float), {"x": np.zeros(4)})


def test_other_validation():
    with pytest.raises(DataError, match="at least 2 samples"):
        Demonstration("r", [0.0], {"x": [1.0]})
    with pytest.raises(DataError, match="reserved"):
        Demonstration("r", [0.0, 1.0], {"phase": [1.0, 2.0]})
    with pytest.raises(DataError, match="clashes"):
        Demonstration("r", [0.0, 1.0], {"x": [1.0, 2.0]}, attrs={"x": 1})
    with pytest.raises(DataError, match="non-finite"):
        Demonstration("r", [0.0, 1.0], {"x": [1.0, 2.0]}, attrs={"a": float("nan")})
    with pytest.raises(DataError, match="no channels"):
        Demonstration("r", [0.0, 1.0], {})
    with pytest.raises(DataError, match="not numeric"):
        Demonstration("r", [0.0, 1.0], {"x": ["a", "b"]})


def test_attr_numpy_scalars_normalised():
    d = demo(size=np.int64(3), radius=np.float32(0.5))
    assert type(d.attrs["size"]) is int and type(d.attrs["radius"]) is float


def test_subsample_and_resample():
    d = demo(T=11)
    s = d.subsample(3)
    np.testing.assert_allclose(s.t, d.t[::3])
    assert len(d.subsample(3, keep_last=True)) == 5
    r = d.resample(5)
    np.testing.assert_allclose(r.t, np.linspace(1, 3, 5))
    np.testing.assert_allclose(r["y"], -r.t)  # linear channel interpolated exactly
    with pytest.raises(DataError):
        d.resample(1)
    with pytest.raises(DataError):
        d.subsample(0)


def test_design_channels_attrs_phase():
    ds = Dataset([demo("a", T=3, size=2, letter="N"), demo("b", T=4, size=5, letter="G")])
    X, Y = ds.design(["phase", "size", "letter"], ["x", "y"])
    assert X.shape == (7, 3) and Y.shape == (7, 2)
    np.testing.assert_allclose(X[:3, 0], [0, 0.5, 1])
    np.testing.assert_allclose(X[:, 1], [2, 2, 2, 5, 5, 5, 5])
    np.testing.assert_allclose(X[:, 2], [1, 1, 1, 0, 0, 0, 0])  # default levels sorted: G, N
    X2, _ = ds.design(["letter"], ["x"], levels={"letter": ["N", "G"]})
    np.testing.assert_allclose(X2[:, 0], [0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(ds.groups(), [0, 0, 0, 1, 1, 1, 1])
    with pytest.raises(DataError, match="not one of the levels"):
        ds.design(["letter"], ["x"], levels={"letter": ["N"]})
    with pytest.raises(DataError, match="no channel or attr 'z'"):
        ds.design(["z"], ["x"])


def test_dataset_names_unique_and_splits():
    with pytest.raises(DataError, match="named 'a'"):
        Dataset([demo("a"), demo("a")])
    ds = Dataset([demo(n, k=i % 2) for i, n in enumerate("abcd")])
    train, test = ds.split(["b", "d"])
    assert train.names == ["a", "c"] and test.names == ["b", "d"]
    folds = list(ds.leave_one_out())
    assert [h.name for h, _ in folds] == list("abcd")
    assert folds[1][1].names == ["a", "c", "d"]
    assert ds.where(k=1).names == ["b", "d"]
    assert isinstance(ds[1:], Dataset) and ds[0].name == "a"
    tr, te = ds.random_split(0.5, np.random.default_rng(0), stratify="k")
    assert len(tr) == len(te) == 2 and {d.attrs["k"] for d in te} == {0, 1}
    with pytest.raises(DataError):
        ds.split(["zz"])
    assert ds.channel_names() == ["x", "y"]
    assert ds.n_samples == 44


def test_uniform_times_give_bit_identical_phases():
    a = Demonstration("a", np.arange(25) * 0.004695 + 0.1, {"x": np.zeros(25)})
    b = Demonstration("b", np.arange(25) * 0.0057 * (1 + 1e-13 * np.arange(25)), {"x": np.zeros(25)})
    np.testing.assert_array_equal(a.phase, np.linspace(0, 1, 25))
    np.testing.assert_array_equal(a.phase, b.phase)
    c = Demonstration("c", [0.0, 0.1, 0.3, 0.4], {"x": np.zeros(4)})  # non-uniform
    np.testing.assert_allclose(c.phase, [0, 0.25, 0.75, 1])
