"""The front's plot without a browser: its axes, traces and hover text, the nearest member, the numbers."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

pytest.importorskip("plotly", reason="the [gui] extra is not installed")

from assistive_arm_gym.gui.front_plot import front_figure, nearest, with_unit
from assistive_arm_gym.util.strict import readable

F = np.array([[30.0, 0.05, 2.0], [40.0, 0.02, 1.5], [55.5, 0.0101, 1.1234567]])
IDS = ["c0000", "c0001", "c0002"]


def test_the_figure_has_titled_axes_with_units_named_picks_and_the_reference():
    ref = (["joint_minjerk_50"], np.array([[50.0, 0.0, 0.8]]))
    fig = front_figure(F, IDS, {"glass_of_water": "c0002", "balanced": "c0002", "empty_bottle": "c0000"}, ref, chosen="c0001")
    assert fig.layout.xaxis.title.text == "distance (mm)" and fig.layout.yaxis.title.text == "stability (m/s)"
    names = [t.name for t in fig.data]
    assert names == [
        "front (3 controllers)",
        "glass_of_water, balanced: c0002",
        "empty_bottle: c0000",
        "reference: IK + minimum jerk (held-out tasks)",
        "playing: c0001",
    ]
    front = fig.data[0]
    np.testing.assert_allclose(front.x, F[:, 1] * 1000)  # distance shown in mm
    assert front.marker.colorbar.title.text == "time (steps)"
    assert front.customdata[2] == "time 55.5 steps<br>distance 10.1 mm<br>stability 1.12 m/s"
    aware = front_figure(F, IDS, {}, (["rrtconnect_minjerk_4"], np.array([[21.0, 0.09, 5.2]])))
    assert aware.data[1].name == "reference: RRT-Connect (around the scene) + minimum jerk (held-out tasks)"
    time_on_x = front_figure(F, IDS, {}, x="f_time", y="f_distance")
    assert time_on_x.data[0].marker.colorbar.title.text == "stability (m/s)"
    with pytest.raises(ValueError, match="two different objectives"):
        front_figure(F, IDS, {}, x="f_time", y="f_time")


def test_the_nearest_member_weighs_both_axes_by_the_fronts_range():
    assert nearest(F, "f_distance", "f_stability", (50.0, 2.0)) == 0
    assert nearest(F, "f_distance", "f_stability", (10.0, 1.1)) == 2
    assert nearest(F, "f_time", "f_stability", (41.0, 1.5)) == 1
    with pytest.raises(ValueError, match="two finite numbers"):
        nearest(F, "f_time", "f_stability", (math.nan, 0.0))


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12))
@example(0.001953125)  # was 0.0020: four decimals cut a number below 0.01 to two significant digits
def test_a_readable_number_has_no_exponent_at_most_4_significant_digits_and_stays_close(x):
    text = readable(x)
    assert "e" not in text.lower()
    digits = re.sub(r"[^0-9]", "", text.split(".")[0] + (text.split(".")[1] if "." in text else ""))
    significant = digits.lstrip("0")
    if "," not in text:  # 12,300: a whole number rounded to three significant digits
        assert len(significant) <= 4, text
    value = float(text.replace(",", ""))
    if abs(x) >= 1e-3:
        assert abs(value - x) <= 0.006 * abs(x), (x, text)
    else:
        assert abs(value - x) <= 1e-4, (x, text)


def test_units_are_named_with_the_value():
    assert with_unit("f_distance", 0.0123) == "distance 12.3 mm"
    assert with_unit("f_time", 30.125) == "time 30.1 steps"
    assert readable(float("nan")) == "—" and readable(1.17157e-12) == "0" and readable(12345.6) == "12,300"


def test_the_playhead_is_a_vertical_stroke_at_the_frame_and_leaves_the_curves_as_they_are():
    from assistive_arm_gym.gui.curves import with_playhead

    t = np.arange(5) * 0.1
    q = np.array([0.0, 1.0, 3.0, 2.0, 1.0])
    x, y, head = with_playhead(t, [q], 2)
    np.testing.assert_allclose(x, [0.0, 0.1, 0.2, 0.2, 0.2, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(y, [0.0, 1.0, 3.0, 3.0, 3.0, 3.0, 2.0, 1.0])
    np.testing.assert_array_equal(head, [0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
    assert np.all(np.isfinite(head))  # uPlot draws nothing of a chart with a NaN in it
