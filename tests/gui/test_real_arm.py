"""The GUI's real-arm panel in this process (no browser: the server's own state): what its sends write
lives in one temporary folder, removed when the GUI stops."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

from assistive_arm_gym.gui import GuiConfig, serve
from tests.gui.test_gui import _free_port
from tests.hardware.helpers import write_calibration
from tests.helpers import ROOT


@contextlib.contextmanager
def _board(*options: str) -> Iterator[str]:
    """``assistive-arm emulator`` in a process of its own, as a real board is, and its device path: in this
    process the GUI's threads could hold the GIL long enough for a write to it to time out (seen once)."""
    cmd = [sys.executable, "-m", "assistive_arm_gym.commands", "emulator", "--quiet", *options]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/"), (port, proc.stderr.read() if proc.poll() is not None else "")
        yield port
    finally:
        proc.terminate()
        proc.wait(10)


def test_the_sends_folder_is_removed_when_the_gui_stops(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))
    with _board("--board", "ssc32") as port:
        config = GuiConfig(port=_free_port(), calibration=str(cal), port_serial=port, scene="examples/scenes/table.toml")
        server, app, _ = serve(config, token="t" * 43)
        folder = None
        try:
            arm = app.real_arm
            for _ in range(2):
                arm.send(manual=True)
                assert arm.sending is not None
                arm.sending.join(30)
            folder = arm.send_folder
            assert folder is not None and str(folder) in arm.arm_status.content, arm.arm_status.content
            written = sorted(p.name for p in folder.iterdir() if p.suffix != ".log")
            assert written == ["arm.toml", "scene.toml", "send-001.csv", "send-002.csv"]
        finally:
            app.shutdown()
            server.stop()
    assert not folder.exists()
    assert app.real_arm.send_folder is None


def test_a_bus_servo_arm_shows_its_measured_angles_beside_the_commanded_ones(tmp_path):
    import numpy as np

    from tests.hardware.test_closed_loop import write_bus_calibration

    cal = write_bus_calibration(tmp_path / "cal.toml", "feetech", rate_hz=20)
    text = cal.read_text().replace("min = 1024", "min = 300").replace("max = 3072", "max = 3800")
    cal.write_text(text)
    with _board("--calibration", str(cal)) as port:  # the servos resting at the paper arm's home pose
        server, app, _ = serve(GuiConfig(port=_free_port(), calibration=str(cal), port_serial=port), token="t" * 43)
        try:
            arm = app.real_arm
            arm.send(manual=True)
            assert arm.sending is not None
            arm.sending.join(30)
            assert "**done** (exit 0)" in arm.arm_status.content, arm.arm_status.content
            shown = arm.measured_text.content
            assert "commanded (" in shown and "measured (" in shown, shown
            parts = shown.split("rad")[:2]
            cmd, meas = (np.array([float(v) for v in part.split("(")[1].split(")")[0].split(",")]) for part in parts)
            assert np.abs(cmd - meas).max() < 0.05  # the servos are where they were told
            assert arm.trace_curves.rows >= 2  # the chart of commanded and measured angles holds the trace
        finally:
            app.shutdown()
            server.stop()


def test_the_motion_is_checked_and_played_on_the_guis_own_arm(tmp_path):
    """--arm: the panel sends to the SO-101 (its calibration, its emulator at home), checked against the SO-101's
    limits, not the paper arm's (whose q2 range needs counts outside the SO-101's calibration)."""
    arm, cal = "examples/arms/so101.toml", "examples/arms/so101.calibration.toml"
    with _board("--calibration", cal, "--arm", arm) as port:
        server, app, _ = serve(GuiConfig(port=_free_port(), arm=arm, calibration=cal, port_serial=port), token="t" * 43)
        try:
            app.real_arm.send(manual=True)
            assert app.real_arm.sending is not None
            app.real_arm.sending.join(30)
            assert "**done** (exit 0)" in app.real_arm.arm_status.content, app.real_arm.arm_status.content
            assert "servos 1, 2, 3, 4" in app.real_arm.arm_status.content  # the wrist servo too
        finally:
            app.shutdown()
            server.stop()
