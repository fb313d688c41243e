"""Trajectory CSV files: round trip and errors that name the line."""

from __future__ import annotations

import re

import numpy as np
import pytest

from assistive_arm_gym.hardware.trajectory import Trajectory, TrajectoryError, read_trajectory_csv, write_trajectory_csv
from assistive_arm_gym.util.strict import strict_float
from tests.hardware.helpers import (
    expected_played,
    known_motion,
)


def test_trajectory_csv_round_trip_and_errors(tmp_path):
    t, q = known_motion()
    path = write_trajectory_csv(tmp_path / "a.csv", Trajectory(t, q))
    back = read_trajectory_csv(path)
    np.testing.assert_array_equal(back.t, t)
    np.testing.assert_array_equal(back.q, q)
    np.testing.assert_allclose(back.resample(50.0).q, expected_played(t, q), atol=1e-12)
    slow = back.resample(50.0, speed_scale=0.5)
    assert slow.t[-1] == pytest.approx(2 * t[-1])
    np.testing.assert_allclose(slow.q, expected_played(t, q, speed_scale=0.5), atol=1e-12)

    bad = tmp_path / "bad.csv"
    bad.write_text("time,q1,q2,q3\n0,0,0,0\n")
    with pytest.raises(TrajectoryError, match="line 1: expected the header t,q1,q2,q3"):
        read_trajectory_csv(bad)
    bad.write_text("t,q1,q2,q3\n0,0,0,0\n0.1,0,zero,0\n")
    with pytest.raises(TrajectoryError, match="line 3: 'zero' is not a finite decimal number"):
        read_trajectory_csv(bad)
    bad.write_text("t,q1,q2,q3\n0,0,0,0\n0,0,0,0\n")
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        read_trajectory_csv(bad)


@pytest.mark.parametrize(
    "data, message",
    [
        (b"t,q1,q2,q3\n0,0,0,\xff\n", "not UTF-8 text (byte 17"),
        (b"t,q1,q2,q3\n0,0,0,abc" + b"x" * 300 + b"\n", "(303 characters) is not a finite decimal number"),
        # Python's float() reads each of these: 0_1 as 1.0 rad, nan and inf as themselves
        (b"t,q1,q2,q3\n0,0_1,0,0\n1,0,0,0\n", "line 2: '0_1' is not a finite decimal number"),
        (b"t,q1,q2,q3\n0,nan,0,0\n1,0,0,0\n", "line 2: 'nan' is not a finite decimal number"),
        (b"t,q1,q2,q3\n0,0,0,0\n1,-Infinity,0,0\n", "line 3: '-Infinity' is not a finite decimal number"),
        (b"t,q1,q2,q3\n0,0,0,0\n1,1e999,0,0\n", "line 3: '1e999' is not a finite decimal number"),
        (b"t,q1,q2,q3\n0,0,0,0\n0x1,1,0,0\n", "line 3: '0x1' is not a finite decimal number"),
    ],
)
def test_unreadable_csv_says_so_briefly(tmp_path, data, message):
    path = tmp_path / "m.csv"
    path.write_bytes(data)
    with pytest.raises(TrajectoryError, match=re.escape(message)) as info:
        read_trajectory_csv(path)
    assert len(str(info.value)) < 200


def test_the_strict_parser_reads_decimal_numbers_only():
    for text, value in (("0", 0.0), (" -1.5 ", -1.5), ("+.25", 0.25), ("3.", 3.0), ("1e-3", 0.001), ("\t2E2", 200.0)):
        assert strict_float(text) == value
    for text in ("0_1", "1_000.5", "nan", "inf", "-infinity", "1e999", "0x10", "", "1.2.3", "١", "1e", "--1"):
        with pytest.raises(ValueError):
            strict_float(text)


def test_a_byte_order_mark_before_the_header_is_harmless(tmp_path):
    path = tmp_path / "m.csv"
    path.write_bytes("\ufefft,q1,q2,q3\n0,0,-1.45,0.15\n1,0,-1.45,0.15\n".encode())
    assert len(read_trajectory_csv(path).t) == 2
