"""The GUI's manual pose and real-arm panel: joint sliders and IK, connect to the board, send the motion or
the manual pose, STOP.

Sending goes through :func:`~assistive_arm_gym.hardware.session.run_real_arm`, deploy's own code
and checks (the GUI's scene among them: a motion that touches a box is refused, nothing sent), in a
thread, so STOP (which always works) stops the servos between two commands.
"""

from __future__ import annotations

import io
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import serial

from assistive_arm_gym.hardware.calibration import load_calibration
from assistive_arm_gym.hardware.pwm import board_class
from assistive_arm_gym.hardware.session import RealArmConfig, run_real_arm
from assistive_arm_gym.hardware.trajectory import Trajectory, write_trajectory_csv
from assistive_arm_gym.sim.arm import forward_kinematics
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.tasks import check_reachable, check_start_q
from assistive_arm_gym.util.strict import cut

__all__ = ["ARM_CONTROLS_OFF", "RealArmControls", "fmt_vec"]

ARM_CONTROLS_OFF = "**refused**: the real-arm controls need the GUI's token (it was started with --no-token)"


def fmt_vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.4f}" for x in v) + ")"


class RealArmControls:
    """The manual-pose and real-arm half of :class:`~.app.ArmGui` (its panel widgets are built there)."""

    arm_controls: bool
    arm_status: Any
    cal_input: Any
    serial_input: Any
    joint_sliders: list
    state: Any
    spec: Any
    scene: Any
    manual_text: Any
    _draw_arm: Callable[[np.ndarray], None]
    ik_target: Any
    ik_message: Any
    elbow: Any
    stop_event: threading.Event
    sending: threading.Thread | None
    send_folder: Path | None = None
    """One folder per GUI for what its sends write (each send's motion CSV and command log), made at the first send."""
    sends: int = 0

    # ---- the manual pose ------------------------------------------------------------------------
    def manual_pose(self) -> None:
        try:  # a client's message can set a slider to anything
            q = check_start_q([s.value for s in self.joint_sliders], self.spec, "manual pose")
        except (ValueError, TypeError) as exc:
            self.manual_text.content = f"**refused**: {cut(str(exc))}"
            return
        hand = forward_kinematics(q, self.spec)
        self.state.playing = False
        self._draw_arm(q)
        self.manual_text.content = f"hand {fmt_vec(hand)} m"

    def solve_ik(self) -> None:
        target = np.asarray(self.ik_target.value, float)
        try:
            target = check_reachable(target, self.spec, "IK target")
        except ValueError as exc:
            self.ik_message.content = f"**refused**: {exc}"
            return
        ik = inverse_kinematics(target, self.spec, elbow=self.elbow.value)
        if not bool(ik.success):
            self.ik_message.content = f"**refused**: no elbow-{self.elbow.value} solution ({ik.reason})"
            return
        for s, v in zip(self.joint_sliders, ik.q):
            s.value = float(v)
        self.ik_message.content = f"elbow {self.elbow.value}: q = {fmt_vec(ik.q)} rad"
        self.manual_pose()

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
        if self.send_folder is None:
            self.send_folder = Path(tempfile.mkdtemp(prefix="aag_gui_"))
        self.sends += 1
        csv_path = write_trajectory_csv(self.send_folder / f"send-{self.sends:03d}.csv", traj)
        scene = self.scene.to_file(self.send_folder / "scene.toml") if self.scene is not None else None
        cfg = RealArmConfig(
            calibration=Path(self.cal_input.value), port=self.serial_input.value, trajectory=csv_path, settle=0.2, scene=scene
        )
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
            self.arm_status.content = f"**{verdict}** (exit {code}): {err_text or text} (files: {csv_path.parent})"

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
