"""``assistive-arm gui``: the simulator GUI in the browser (the ``[gui]`` extra: viser).

    assistive-arm gui runs/paper                  # prints the URL to open (with its token); Ctrl-C stops it
    assistive-arm gui runs/gentle --calibration deploy/calibration.example.toml --port-serial /dev/pts/5

Only the page opened with the URL it prints (its token) can use the GUI; see docs/gui.md.
"""

from __future__ import annotations

import sys
import time

import tyro

from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.util.cli_help import description
from assistive_arm_gym.util.signals import StopSignals
from assistive_arm_gym.util.strict import cut

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Exit 0 on Ctrl-C or SIGTERM, 2 if the GUI cannot start (viser missing). A port in use moves to the
    next free one (viser's choice); the printed URL says which. A motion being sent to the arm when
    it stops is stopped first (servos stop where they are), as the STOP button does."""
    cfg = tyro.cli(GuiConfig, args=argv, prog="assistive-arm gui", description=description(__doc__))
    try:
        server, gui, access = serve(cfg)
    except (ValueError, OSError) as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    if cfg.run_dir is not None and gui.run is None:  # a directory without a run it can show: the panel says why, and so does this
        print(f"warning: {cut(gui.status.content.replace('**', ''))}", file=sys.stderr)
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
