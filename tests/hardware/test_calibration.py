"""The calibration file: the example is valid, errors name the key, the angle <-> pulse mapping is exact."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assistive_arm_gym.hardware.calibration import CalibrationError, load_calibration
from tests.hardware.helpers import (
    EXAMPLE_CAL,
    SPEC,
)


def test_example_calibration_is_valid_and_home_fits():
    cal = load_calibration(EXAMPLE_CAL)
    assert cal.board == "ssc32" and cal.baud == 115200 and cal.rate_hz == 50
    assert cal.channels == (0, 1, 2) and cal.gripper is not None
    pulses = cal.pulses(SPEC.home)
    assert all(j.min_us <= p <= j.max_us for j, p in zip(cal.joints, pulses))


@pytest.mark.parametrize(
    "edit, expected",
    [
        (
            lambda s: s.replace("\nzero_us = 1500", "\nzero_usec = 1500", 1),
            ["zero_usec", "did you mean 'zero_us'", "allowed keys: channel, zero_us"],
        ),
        (lambda s: s.replace('\nboard = "ssc32"', '\nboard = "ssc-32"'), ["ssc-32", "'ssc32', 'maestro'"]),
        (lambda s: s.replace('\nboard = "ssc32"', "\nboard = []"), ["board = []", "'ssc32', 'maestro'"]),
        (lambda s: s.replace("\nbaud = 115200", "\nbaud = 57600"), ["57600", "9600, 38400, 115200"]),
        (lambda s: s.replace("[joints.lower_arm]", "[joints.lowerarm]"), ["lowerarm", "did you mean 'lower_arm'"]),
        (lambda s: s.replace("\ninvert = false", '\ninvert = "no"', 1), ["invert must be true or false"]),
        (lambda s: s.replace("\nchannel = 1", "\nchannel = 0", 1), ["channel 0 is used by both shoulder and upper_arm"]),
        (lambda s: s.replace("\nmin_us = 600", "\nmin_us = 400", 1), ["min_us = 400", "500..2500"]),
        (lambda s: s.replace("\nus_per_rad = 636.62", "\nus_per_rad = -636.62", 1), ["us_per_rad must be positive", "invert"]),
        (lambda s: s + "\nspeed = 3\n", ["[gripper]: unknown key 'speed'"]),
        (lambda s: s.replace("\nrate_hz = 50", "\nrate_hz = 50 50"), ["not valid TOML"]),
    ],
    ids=[
        "key-typo",
        "board",
        "board-array",
        "baud",
        "joint-typo",
        "invert-type",
        "channel-twice",
        "min-range",
        "negative-scale",
        "gripper-key",
        "toml",
    ],
)
def test_calibration_errors_name_the_key_and_allowed_values(tmp_path, edit, expected):
    path = tmp_path / "cal.toml"
    path.write_text(edit(EXAMPLE_CAL.read_text()))
    with pytest.raises(CalibrationError) as info:
        load_calibration(path)
    for text in expected:
        assert text in str(info.value)


@settings(max_examples=60, deadline=None)
@given(
    q=st.floats(-2.5, 2.5),
    zero=st.floats(1000, 2000),
    upr=st.floats(100, 1000),
)
def test_mapping_is_exact_and_inversion_mirrors_around_zero(q, zero, upr):
    from assistive_arm_gym.hardware.calibration import JointCalibration

    plain = JointCalibration(0, zero, upr, 500, 2500, invert=False)
    mirrored = JointCalibration(0, zero, upr, 500, 2500, invert=True)
    assert plain.pulse(q) == zero + upr * q
    assert mirrored.pulse(q) == zero - upr * q
    assert np.isclose(plain.pulse(q) + mirrored.pulse(q), 2 * zero)
    assert np.isclose(plain.angle(plain.pulse(q)), q, atol=1e-9)
    assert np.isclose(mirrored.angle(mirrored.pulse(q)), q, atol=1e-9)


def test_calibration_messages_stay_short_and_a_byte_order_mark_is_harmless(tmp_path):
    from assistive_arm_gym.hardware.calibration import CalibrationError, load_calibration
    from tests.helpers import ROOT

    example = (ROOT / "deploy" / "calibration.example.toml").read_text()
    path = tmp_path / "c.toml"
    path.write_bytes(("\ufeff" + example).encode())
    assert load_calibration(path).board == "ssc32"
    path.write_text(example.replace("channel = 0", "channel = " + "9" * 300))  # refused as TOML reads it
    with pytest.raises(CalibrationError, match=r"a whole number of 300 digits; numbers here fit in 64 bits") as info:
        load_calibration(path)
    message = str(info.value)
    assert str(path) in message and len(message.replace(str(path), "")) < 150  # the path's length is the machine's
