"""The GUI's real-arm panel in this process (no browser: the server's own state): what its sends write
lives in one temporary folder, removed when the GUI stops."""

from __future__ import annotations

import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.hardware.emulator import make_emulator
from tests.gui.test_gui import _free_port
from tests.hardware.helpers import write_calibration


def test_the_sends_folder_is_removed_when_the_gui_stops(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))
    emu = make_emulator("ssc32").start()
    server, app, _ = serve(
        GuiConfig(port=_free_port(), calibration=str(cal), port_serial=emu.port, scene="examples/scenes/table.toml"),
        token="t" * 43,
    )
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
        emu.close()
    assert not folder.exists()
    assert app.real_arm.send_folder is None


def test_a_bus_servo_arm_shows_its_measured_angles_beside_the_commanded_ones(tmp_path):
    import numpy as np

    from assistive_arm_gym.hardware.calibration import COUNTS_PER_RAD
    from assistive_arm_gym.sim.arm import ArmSpec
    from tests.hardware.test_closed_loop import write_bus_calibration

    cal = write_bus_calibration(tmp_path / "cal.toml", "feetech", rate_hz=20)
    text = cal.read_text().replace("min = 1024", "min = 300").replace("max = 3072", "max = 3800")
    cal.write_text(text)
    home = {i + 1: round(2048 + COUNTS_PER_RAD * q) for i, q in enumerate(ArmSpec().home)}
    emu = make_emulator("feetech", ids=(1, 2, 3), positions=home).start()
    server, app, _ = serve(GuiConfig(port=_free_port(), calibration=str(cal), port_serial=emu.port), token="t" * 43)
    try:
        arm = app.real_arm
        arm.send(manual=True)
        assert arm.sending is not None
        arm.sending.join(30)
        assert "**done** (exit 0)" in arm.arm_status.content, arm.arm_status.content
        shown = arm.measured_text.content
        assert "commanded (" in shown and "measured (" in shown, shown
        cmd, meas = (np.array([float(v) for v in part.split("(")[1].split(")")[0].split(",")]) for part in shown.split("rad")[:2])
        assert np.abs(cmd - meas).max() < 0.05  # the servos are where they were told
        assert arm.trace_curves.rows >= 2  # the chart of commanded and measured angles holds the trace
    finally:
        app.shutdown()
        server.stop()
        emu.close()


def test_the_motion_is_checked_and_played_on_the_guis_own_arm(tmp_path):
    """--arm: the panel sends to the SO-101 (its calibration, its emulator at home), checked against the SO-101's
    limits, not the paper arm's (whose q2 range needs counts outside the SO-101's calibration)."""
    from assistive_arm_gym.commands.emulator import EmulatorConfig

    arm, cal = "examples/arms/so101.toml", "examples/arms/so101.calibration.toml"
    board = EmulatorConfig(calibration=cal, arm=arm, quiet=True)
    emu = make_emulator(board.board_name, **board.emulator_options()).start()
    server, app, _ = serve(GuiConfig(port=_free_port(), arm=arm, calibration=cal, port_serial=emu.port), token="t" * 43)
    try:
        app.real_arm.send(manual=True)
        assert app.real_arm.sending is not None
        app.real_arm.sending.join(30)
        assert "**done** (exit 0)" in app.real_arm.arm_status.content, app.real_arm.arm_status.content
        assert "servos 1, 2, 3, 4" in app.real_arm.arm_status.content  # the wrist servo too
    finally:
        app.shutdown()
        server.stop()
        emu.close()
