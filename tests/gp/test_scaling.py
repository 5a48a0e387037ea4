"""lfdkit.gp.scaling: output standardisation with a relative rule instead of an absolute epsilon
(issue 12, case 8: the old threshold was std < 2.2e-15, so data at 1e-16 were not standardised
and data at 1e-300 had a spread of 0)."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.errors import DataError
from lfdkit.gp.scaling import REL_SPREAD, STD_MAX, STD_MIN, standardise_outputs

RNG = np.random.default_rng(3)
Y = RNG.normal(size=(40, 3)) * [1.0, 1e-3, 1e4] + [0.0, 5.0, -3.0]


def test_equals_nanmean_nanstd_bit_for_bit_at_ordinary_scales():
    mean, std = standardise_outputs(Y)
    np.testing.assert_array_equal(mean, Y.mean(0))
    np.testing.assert_array_equal(std, Y.std(0))
    Yn = Y.copy()
    Yn[[1, 7], 0] = np.nan
    mean, std = standardise_outputs(Yn)
    np.testing.assert_array_equal(mean, np.nanmean(Yn, 0))
    np.testing.assert_array_equal(std, np.nanstd(Yn, 0))


@pytest.mark.parametrize("k", [1e-140, 1e-16, 2.0**-60, 1e3, 1e140])
def test_scale_follows_the_data(k):
    """Old: at 1e-16 the std (1e-16) was below 2.2e-15 and set to 1; at 1e-140 the squares
    underflowed. Now the scale of k * Y is k times the scale of Y."""
    mean, std = standardise_outputs(Y[:, :1])
    mk, sk = standardise_outputs(k * Y[:, :1])
    np.testing.assert_allclose(sk, k * std, rtol=1e-13)
    np.testing.assert_allclose(mk, k * mean, rtol=1e-12)


def test_squares_that_would_underflow_or_overflow():
    y = np.array([[1.0], [2.0], [4.0]])
    assert np.std(y * 1e-170) == 0.0  # what the old code read (and then took the output for constant)
    with pytest.raises(DataError, match=r"standard deviation 1\.25e-170 is outside"):  # read right, refused
        standardise_outputs(y * 1e-170)
    np.testing.assert_allclose(standardise_outputs(y * 1e-147)[1], np.std(y) * 1e-147, rtol=1e-14)
    with np.errstate(over="ignore"):
        assert np.isinf(np.std(y * 1e160))
    np.testing.assert_allclose(standardise_outputs(y * 1e150)[1], np.std(y) * 1e150, rtol=1e-14)


def test_constant_outputs_use_a_relative_rule():
    c = 1e6 + 1e-10 * np.arange(10.0)  # spread 3e-10: rounding-level against 1e6
    assert np.std(c) > 10 * np.finfo(float).eps  # the old absolute rule took it for signal
    Yc = np.c_[np.zeros(10), np.full(10, 7.0), np.full(10, np.nan), c, np.full(10, -1e-100)]
    mean, std = standardise_outputs(Yc)
    np.testing.assert_array_equal(std, [1.0, 7.0, 1.0, c.max(), 1e-100])
    np.testing.assert_array_equal(mean, [0.0, 7.0, 0.0, np.mean(c), -1e-100])
    assert np.std(c) <= REL_SPREAD * c.max()


@pytest.mark.parametrize("k, what", [(1e-300, "standard deviation"), (1e-150, "standard deviation"),
                                     (1e200, "standard deviation")])
def test_out_of_range_scales_are_refused_with_the_output(k, what):
    Yk = np.c_[Y[:, 0], k * Y[:, 1]]
    with pytest.raises(DataError, match=rf"^output 1 \(column 1 of Y\): its {what} .* is outside "
                                        r"\[3\.13e-148, 3\.27e\+150\].*rescale the output"):
        standardise_outputs(Yk)
    with pytest.raises(DataError, match="output 1"):
        standardise_outputs(Yk, normalize=False)  # the units are just as unrepresentable


def test_a_constant_output_out_of_range_is_refused_by_its_magnitude():
    with pytest.raises(DataError, match=r"its magnitude 1e-300 \(it is constant up to rounding\)"):
        standardise_outputs(np.full((5, 1), 1e-300))


def test_without_normalize():
    mean, std = standardise_outputs(Y, normalize=False)
    np.testing.assert_array_equal(mean, np.zeros(3))
    np.testing.assert_array_equal(std, np.ones(3))
    assert STD_MIN < 1e-147 and STD_MAX > 1e150
