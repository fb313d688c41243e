"""The GUI's real-arm panel: connect to the board, send the motion or the manual pose, STOP.

Sending goes through :func:`~assistive_arm_gym.hardware.session.run_real_arm`, deploy's own code
and checks, in a thread, so STOP (which always works) stops the servos between two commands.
"""

from __future__ import annotations

import io
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np
import serial

from ..hardware.boards import board_class
from ..hardware.calibration import load_calibration
from ..hardware.session import RealArmConfig, run_real_arm
from ..hardware.trajectory import Trajectory, write_trajectory_csv

__all__ = ["ARM_CONTROLS_OFF", "RealArmControls"]

ARM_CONTROLS_OFF = "**refused**: the real-arm controls need the GUI's token (it was started with --no-token)"


class RealArmControls:
    """The real-arm half of :class:`~.app.ArmGui` (its panel widgets are built there)."""

    arm_controls: bool
    arm_status: Any
    cal_input: Any
    serial_input: Any
    joint_sliders: list
    state: Any
    spec: Any
    stop_event: threading.Event
    sending: threading.Thread | None

    # ---- the real arm ------------------------------------------------------------------
    def connect(self) -> None:
        """Open the port with the calibration's board and read its identification (then close it again)."""
        if not self.arm_controls:
            self.arm_status.content = ARM_CONTROLS_OFF
            return
        try:
            cal = load_calibration(self.cal_input.value)
            board = board_class(cal.board)(
                serial.serial_for_url(self.serial_input.value, baudrate=cal.baud, timeout=0.5), limits=cal.limits
            )
            ident = board.open()
            board.close()
        except Exception as exc:
            self.arm_status.content = f"**not connected**: {exc}"
            return
        self.arm_status.content = f"connected: {cal.board} on {self.serial_input.value}; board says {ident!r}"

    def send(self, manual: bool) -> None:
        """Play the current motion (or hold the manual pose) on the arm through deploy's run_real_arm."""
        if not self.arm_controls:
            self.arm_status.content = ARM_CONTROLS_OFF
            return
        if self.sending is not None and self.sending.is_alive():
            self.arm_status.content = "**busy**: a motion is being sent (STOP first)"
            return
        st = self.state
        if manual:
            q = np.array([s.value for s in self.joint_sliders], float)
            traj = Trajectory(np.array([0.0, 1.0]), np.vstack([q, q]))
        else:
            if st.q is None:
                self.arm_status.content = "**nothing to send**: no motion"
                return
            traj = Trajectory(np.arange(len(st.q)) * self.spec.dt, st.q)
        folder = Path(tempfile.mkdtemp(prefix="aag_gui_"))
        csv_path = write_trajectory_csv(folder / "motion.csv", traj)
        cfg = RealArmConfig(calibration=Path(self.cal_input.value), port=self.serial_input.value, trajectory=csv_path, settle=0.2)
        self.stop_event.clear()
        out, err = io.StringIO(), io.StringIO()
        self.arm_status.content = "sending ..."

        def work() -> None:
            try:
                code = run_real_arm(cfg, out, err, stop=self.stop_event)
            except Exception as exc:  # a bug, not a refusal: never claim that nothing was sent
                self.arm_status.content = (
                    f"**failed** ({type(exc).__name__}: {exc}); the servos may not have been stopped: check the arm"
                )
                return
            err_text = err.getvalue().strip()
            text = (out.getvalue().strip().splitlines() or [""])[-1]
            verdict = {0: "done", 2: "refused, nothing sent", 3: "board failure, servos stopped", 130: "stopped"}.get(
                code, f"exit {code}"
            )
            self.arm_status.content = f"**{verdict}** (exit {code}): {err_text or text}"

        self.sending = threading.Thread(target=work, daemon=True)
        self.sending.start()

    def shutdown(self, timeout: float = 10.0) -> None:
        """Before the server goes: stop a motion being sent (as STOP does) and wait for its thread to
        send the stop and close the port."""
        self.stop()
        if self.sending is not None:
            self.sending.join(timeout)

    def stop(self) -> None:
        """Always works: stops a motion being sent between two commands (servos stop where they are)."""
        self.stop_event.set()
        self.state.playing = False
        if self.sending is None or not self.sending.is_alive():
            self.arm_status.content = "stopped (nothing was being sent)"
