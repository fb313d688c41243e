"""What the serial port says when it trips users up: the group to join, the adapter's latency timer."""

from __future__ import annotations

import errno

from assistive_arm_gym.hardware.port_check import latency_problem, port_hint, usb_latency_ms


def test_a_port_one_may_not_open_names_its_group(tmp_path):
    dev = tmp_path / "ttyUSB0"
    dev.write_text("")
    hint = port_hint(PermissionError(errno.EACCES, "Permission denied"), str(dev))
    assert "sudo usermod -aG" in hint and "log out and in again" in hint
    assert "is the adapter plugged in" in port_hint(FileNotFoundError(errno.ENOENT, "No such file"), "/dev/ttyUSB9")
    assert port_hint(OSError("something else"), "/dev/x") == "something else"


def test_a_latency_timer_longer_than_a_quarter_period_is_a_problem_with_its_fix(tmp_path):
    sysfs = tmp_path / "usb-serial"
    (sysfs / "ttyUSB0").mkdir(parents=True)
    (sysfs / "ttyUSB0" / "latency_timer").write_text("16\n")
    assert usb_latency_ms("/dev/ttyUSB0", sysfs) == 16
    problem = latency_problem("/dev/ttyUSB0", 0.02, sysfs)
    assert problem is not None and "16 ms" in problem and "echo 1 | sudo tee" in problem
    (sysfs / "ttyUSB0" / "latency_timer").write_text("1\n")
    assert latency_problem("/dev/ttyUSB0", 0.02, sysfs) is None
    assert usb_latency_ms("/dev/pts/3", sysfs) is None and latency_problem("/dev/pts/3", 0.02, sysfs) is None
