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


@pytest.mark.parametrize("big", [1e300, -1e151])
def test_values_that_overflow_the_standardisation_are_refused(big):
    """The squares of ~1e300 overflow: the policy's output std would be inf, its save NaN."""
    from lfdkit.data.demonstration import MAX_ABS_VALUE

    x = np.arange(5.0)
    x[4] = big
    with pytest.raises(DataError, match=r"'rec7'.*channel 'x': value .* at sample 4 is too large"):
        Demonstration("rec7", np.arange(5.0), {"x": x})
    ok = Demonstration("rec7", np.arange(5.0), {"x": np.full(5, MAX_ABS_VALUE)})
    Xd, Yd = Dataset([ok]).design(["phase"], ["x"])
    assert np.isfinite(np.std(Yd))  # what the policies standardise with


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


def test_level_index_matches_numbers_by_their_written_form():
    from lfdkit.data.demonstration import level_index

    assert level_index("0", ["1", "0"]) == 1
    assert level_index(0, ["1", "0"]) == 1
    assert level_index(np.int64(4), ["2", "4"]) == 1
    assert level_index(2.0, ["2", "4"]) == 0  # an integral float matches the int level
    assert level_index(2.0, ["2.0"]) == 0
    assert level_index(0.5, ["0.5"]) == 0
    assert level_index(2.5, ["2", "3"]) is None
    assert level_index(True, ["1", "True"]) is None  # booleans are no levels
    assert level_index("G", ["C"]) is None


def test_numeric_attrs_map_through_the_given_levels():
    """A numeric attr with levels is categorical like a string attr: its value's level index,
    not the number itself (flag=0 with levels ["1", "0"] is code 1)."""
    ds = Dataset([demo("a", T=3, flag=0), demo("b", T=2, flag=1)])
    X, _ = ds.design(["flag"], ["x"], levels={"flag": ["1", "0"]})
    np.testing.assert_array_equal(X[:, 0], [1, 1, 1, 0, 0])
    X, _ = ds.design(["flag"], ["x"])  # no levels: the number as it is
    np.testing.assert_array_equal(X[:, 0], [0, 0, 0, 1, 1])
    ds = Dataset([demo("a", T=2, size=2), demo("b", T=2, size=4.0), demo("c", T=2, size=0.5)])
    X, _ = ds.design(["phase", "size"], ["x"], levels={"size": ["2", "4", "0.5"]})
    np.testing.assert_array_equal(X[:, 1], [0, 0, 1, 1, 2, 2])
    np.testing.assert_array_equal(ds[1].column("size", ["2", "4", "0.5"]), [1, 1])
    with pytest.raises(DataError, match=r"demonstration 'b': categorical input 'size': attr value 4\.0 is not "
                                        r"one of the levels \['2', '0\.5'\]"):
        ds.design(["size"], ["x"], levels={"size": ["2", "0.5"]})


def test_integer_inputs_must_hold_integers():
    ok = Dataset([demo("a", T=3, size=2), demo("b", T=3, size=3.0)])
    X, _ = ok.design(["phase", "size"], ["x"], integers=["size"])
    np.testing.assert_array_equal(X[:, 1], [2, 2, 2, 3, 3, 3])
    bad = Dataset([demo("a", T=3, size=2), demo("b", T=3, size=2.5)])
    with pytest.raises(DataError, match="demonstration 'b': integer input 'size' has the non-integer attr value 2.5"):
        bad.design(["phase", "size"], ["x"], integers=["size"])
    assert bad.design(["size"], ["x"])[0][-1, 0] == 2.5  # not an integer input: as it is
    t = np.arange(3.0)
    chan = Dataset([Demonstration("c", t, {"k": [1.0, 2.0, 2.25], "x": t})])
    with pytest.raises(DataError, match=r"demonstration 'c': integer input 'k' has the non-integer value 2\.25 "
                                        r"at sample 2"):
        chan.design(["k"], ["x"], integers=["k"])
