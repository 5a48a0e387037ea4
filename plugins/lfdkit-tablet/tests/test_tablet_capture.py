"""Page payload -> demonstration: units, axes, origin, strokes, time order, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from lfdkit.plugin import DataError
from lfdkit_tablet.capture import CSS_PX_PER_MM, parse_variable, to_demonstration

VARS = (parse_variable("letter=C,S"), parse_variable("size=2,3"))


def _payload(**over):
    p = {"variables": {"letter": "C", "size": 2}, "pointer_type": "pen",
         "strokes": [[[10.0, 20.0, 100.0, 0.2, 5.0, -3.0], [20.0, 20.0, 110.0, 0.4, 6.0, -2.0]],
                     [[30.0, 50.0, 300.0, 0.6, 7.0, -1.0], [40.0, 60.0, 320.0, 0.8, 8.0, 0.0]]]}
    p.update(over)
    return p


def test_units_axes_origin_and_strokes():
    demo, dropped = to_demonstration(_payload(), VARS, "C-2-001", px_per_mm=2.0)
    assert dropped == 0
    np.testing.assert_allclose(demo.t, [0.0, 0.010, 0.200, 0.220])
    # x in mm from the last sample; y up (screen y grows downwards)
    np.testing.assert_allclose(demo["x"], [(10 - 40) / 2, (20 - 40) / 2, (30 - 40) / 2, 0.0])
    np.testing.assert_allclose(demo["y"], [-(20 - 60) / 2, -(20 - 60) / 2, -(50 - 60) / 2, 0.0])
    np.testing.assert_array_equal(demo["stroke"], [0, 0, 1, 1])
    np.testing.assert_allclose(demo["pressure"], [0.2, 0.4, 0.6, 0.8])
    np.testing.assert_allclose(demo["tilt_x"], [5, 6, 7, 8])
    assert demo.attrs["letter"] == "C" and demo.attrs["size"] == 2 and demo.attrs["pointer_type"] == "pen"
    assert demo.units["x"] == "mm" and demo.units["t"] == "s"


def test_default_scale_is_the_css_reference_pixel():
    demo, _ = to_demonstration(_payload(), VARS, "d")
    assert CSS_PX_PER_MM == pytest.approx(96 / 25.4)
    assert demo["x"][0] == pytest.approx(-30 / CSS_PX_PER_MM)


def test_repeated_timestamps_are_dropped_and_counted():
    strokes = [[[0.0, 0.0, 5.0, 0.5, 0, 0], [1.0, 0.0, 5.0, 0.5, 0, 0], [2.0, 0.0, 6.0, 0.5, 0, 0]]]
    demo, dropped = to_demonstration(_payload(strokes=strokes), VARS, "d")
    assert dropped == 1 and len(demo.t) == 2


@pytest.mark.parametrize("over, needle", [
    ({"variables": {"letter": "Q", "size": 2}}, "'letter': 'Q' is not one of"),
    ({"variables": {"letter": "C"}}, "variable 'size' is missing"),
    ({"variables": {"letter": "C", "size": 2, "x": 1}}, "unknown variable"),
    ({"variables": {"letter": "C", "size": True}}, "'size'"),
    ({"strokes": []}, "non-empty list"),
    ({"strokes": [[[0, 0, 0, 0.5, 0]]]}, "expected 6 finite numbers"),
    ({"strokes": [[[0, 0, 0, 0.5, 0, "a"]]]}, "expected 6 finite numbers"),
    ({"strokes": [[[0, 0, 0, 1.5, 0, 0], [1, 1, 1, 0.5, 0, 0]]]}, "pressure outside"),
    ({"strokes": [[[0, 0, 0, 0.5, 95, 0], [1, 1, 1, 0.5, 0, 0]]]}, "tilt outside"),
    ({"strokes": [[[0, 0, 0, 0.5, 0, 0]]]}, "at least 2"),
    ({"pointer_type": "laser"}, "pointer_type"),
])
def test_malformed_payloads_are_one_line_data_errors(over, needle):
    with pytest.raises(DataError) as info:
        to_demonstration(_payload(**over), VARS, "d")
    assert needle in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("text", ["size", "=1,2", "size=", "a b=1", "size=1,1", "letter=../x"])
def test_bad_variable_declarations(text):
    with pytest.raises(DataError):
        parse_variable(text)


def test_integer_variables_are_integers():
    assert parse_variable("size=2,3").choices == (2, 3)
    assert parse_variable("letter=C,2").choices == ("C", "2")
