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
from .access import Access, guarded_handshake, new_token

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
    no_token: bool = False
    """Serve without the URL's secret token (any program on this machine may then connect; the real-arm
    controls are refused). Pages from other sites stay refused either way."""


def serve(cfg: GuiConfig, token: str | None = None):
    """Start the server and build the GUI; returns ``(server, gui, access)``. Every request is checked
    by ``access`` (:mod:`.access`: the page's own origin and ``token``, a new one if not given)."""
    try:
        import viser
    except ImportError:
        raise ValueError("the GUI needs viser: pip install -e '.[gui]'") from None
    from .app import ArmGui

    access = Access(None if cfg.no_token else (token or new_token()), cfg.host)
    with guarded_handshake(access) as guarded:
        server = viser.ViserServer(host=cfg.host, port=cfg.port, verbose=False)
    if not guarded:  # fail closed: an unchecked GUI would let any web page move the arm
        server.stop()
        raise ValueError(f"viser {viser.__version__} starts its server in a way the GUI cannot check; refusing to serve")
    server.gui.configure_theme(control_width="large")
    return server, ArmGui(server, cfg.run_dir, cfg.calibration, cfg.port_serial, arm_controls=access.token is not None), access


def main(argv: list[str] | None = None) -> int:
    """Exit 0 on Ctrl-C or SIGTERM, 2 if the GUI cannot start (viser missing). A port in use moves to the
    next free one (viser's choice); the printed URL says which. A motion being sent to the arm when
    it stops is stopped first (servos stop where they are), as the STOP button does."""
    cfg = tyro.cli(GuiConfig, args=argv, prog="python -m assistive_arm_gym.gui", description=__doc__)
    try:
        server, gui, access = serve(cfg)
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if access.token is None:
        print("warning: --no-token: any program on this machine can use the GUI; its real-arm controls are off", file=sys.stderr)
    host = "localhost" if cfg.host in ("127.0.0.1", "0.0.0.0") else cfg.host
    print(f"assistive_arm_gym GUI at {access.url(host, server.get_port())} (Ctrl-C stops it)", flush=True)
    with StopSignals() as sig:  # not KeyboardInterrupt: absent when started with SIGINT ignored
        try:
            while sig.received is None:
                time.sleep(0.5)
        finally:
            gui.shutdown()
            server.stop()
    print("GUI stopped", flush=True)
    return 0
