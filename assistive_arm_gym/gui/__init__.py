"""The simulator GUI: ``python -m assistive_arm_gym.gui [RUN_DIR] [--port 8080]`` (the ``[gui]`` extra: viser).

    python -m assistive_arm_gym.gui runs/paper                  # prints the local URL; Ctrl-C stops it
    python -m assistive_arm_gym.gui runs/gentle --calibration deploy/calibration.example.toml --port-serial /dev/pts/5

The paper's control panel as a local web app: the arm in 3-D with the workspace, start, goal (a
draggable gizmo) and the hand path; a run's Pareto front (click a point) and the task-profile
picks; P1 / P2 and numeric start and goal; play, pause, step and a time slider; the joint, hand,
speed and acceleration plots of the current motion; joint sliders and Cartesian IK; and the real
arm through deploy/real_arm.py's own code, with a Stop button.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import tyro

from ..signals import StopSignals

__all__ = ["GuiConfig", "serve", "main"]


@dataclass(frozen=True)
class GuiConfig:
    """Serve the simulator GUI on this machine."""

    run_dir: tyro.conf.Positional[str | None] = None
    """A MOEA run directory (training/moea_ffnn.py) whose front to show; without one, the reference planners only."""
    port: int = 8080
    """Port of the web page (http://localhost:PORT); if it is taken, the next free one (the printed URL says)."""
    host: str = "127.0.0.1"
    """Interface to listen on (0.0.0.0 to reach it from other machines)."""
    calibration: str | None = None
    """Calibration TOML of the real arm (as deploy/real_arm.py takes it)."""
    port_serial: str | None = None
    """Serial port or pyserial URL of the arm's board (the emulator's /dev/pts/N included)."""


def serve(cfg: GuiConfig):
    """Start the server and build the GUI; returns ``(server, gui)``."""
    try:
        import viser
    except ImportError:
        raise ValueError("the GUI needs viser: pip install -e '.[gui]'") from None
    from .app import ArmGui

    server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
    server.gui.configure_theme(control_width="large")
    return server, ArmGui(server, cfg.run_dir, cfg.calibration, cfg.port_serial)


def main(argv: list[str] | None = None) -> int:
    """Exit 0 on Ctrl-C or SIGTERM, 2 if the GUI cannot start (viser missing). A port in use moves to the
    next free one (viser's choice); the printed URL says which. A motion being sent to the arm when
    it stops is stopped first (servos stop where they are), as the STOP button does."""
    cfg = tyro.cli(GuiConfig, args=argv, prog="python -m assistive_arm_gym.gui", description=__doc__)
    try:
        server, gui = serve(cfg)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    host = "localhost" if cfg.host in ("127.0.0.1", "0.0.0.0") else cfg.host
    print(f"assistive_arm_gym GUI at http://{host}:{server.get_port()} (Ctrl-C stops it)", flush=True)
    with StopSignals() as sig:  # not KeyboardInterrupt: absent when started with SIGINT ignored
        try:
            while sig.received is None:
                time.sleep(0.5)
        finally:
            gui.shutdown()
            server.stop()
    print("GUI stopped", flush=True)
    return 0
