"""The GUI's picture in the docs, made again: a run's glass_of_water pick played to P1, in Debian's chromium.

    python training/moea_ffnn.py --preset gentle --out runs/gentle_s0
    python bench/gui_screenshot.py runs/gentle_s0 --out docs/gui.png
    python bench/gui_screenshot.py runs/gentle_s0 --mode curves --out docs/gui_curves.png
    python bench/gui_screenshot.py runs/gentle_s0 --mode manual --out docs/gui_manual.png
    assistive-arm train --preset gentle --arm examples/arms/so101.toml --out runs/so101_s0
    python bench/gui_screenshot.py runs/so101_s0 --mode real-arm --arm examples/arms/so101.toml \
        --calibration examples/arms/so101.calibration.toml --out docs/gui_real_arm.png

Serves the GUI on the run (as ``assistive-arm gui`` does, with its token), opens it in chromium
under Playwright (``executable_path``: Playwright's own browser download is not used), presses
glass_of_water, P1 (where the arm reaches it) and Play, waits for the motion's last frame, scrolls the
panel to the front's plot and saves a 1500 x 950 screenshot. ``--mode real-arm`` also starts the
project's emulator of the calibration's bus-servo arm on a pty (as ``assistive-arm emulator
--calibration ... --arm ...`` does), gives the GUI that port, presses Connect and Send motion, and
shows the commanded and measured angles once the motion has played on it.
The run directory shows as given, so give it relative to the checkout (no machine path in the picture).
"""

from __future__ import annotations

import secrets
import shutil
from dataclasses import dataclass
from typing import Annotated, Literal

import tyro

from assistive_arm_gym.commands.emulator import EmulatorConfig
from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.util.cli_help import optional


@dataclass(frozen=True)
class Screenshot:
    """The docs' GUI picture from a MOEA run."""

    run: tyro.conf.Positional[str]
    """The MOEA run to show (relative to the checkout, as it appears in the picture)."""
    out: str = "docs/gui.png"
    """Where the PNG goes."""
    mode: Literal["front", "curves", "manual", "real-arm"] = "front"
    """What the panel shows: the front's plot, the motion's curves, the Manual folder with a pose typed in, or
    the Real arm folder after the motion was sent to an emulated bus-servo arm (its commanded and measured angles)."""
    arm: Annotated[str | None, optional("FILE")] = None
    """The run's arm file (default: the paper's arm)."""
    calibration: Annotated[str | None, optional("FILE.json")] = None
    """With --mode real-arm: the bus-servo arm's calibration (feetech or dynamixel), emulated with its servos at home."""


def main(cfg: Screenshot) -> None:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("Debian's chromium is not installed (apt-get install chromium)")
    emu = None
    if cfg.mode == "real-arm":
        if cfg.calibration is None:
            raise SystemExit("--mode real-arm needs --calibration (a bus-servo arm's, e.g. examples/arms/so101.calibration.toml)")
        board = EmulatorConfig(calibration=cfg.calibration, arm=cfg.arm, quiet=True)
        emu = make_emulator(board.board_name, **board.emulator_options()).start()
    token = secrets.token_urlsafe(32)
    gui = GuiConfig(
        run_dir=cfg.run, port=8765, arm=cfg.arm, calibration=cfg.calibration, port_serial=None if emu is None else emu.port
    )
    server, app, _ = serve(gui, token=token)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium, args=["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
            )
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            page.goto(f"http://localhost:{server.get_port()}/?token={token}")
            _play_the_pick(page)
            if cfg.mode == "real-arm":  # while it plays in the browser
                _send_to_the_arm(page, app)
            _wait_for_the_last_frame(page, app)
            for close in page.locator(".mantine-Notification-closeButton").all():  # "software WebGL" notice
                close.click()
            if cfg.mode == "manual":  # a pose typed into the joint sliders' boxes (after near x2, start x3, goal x3, frame)
                boxes = page.locator("input[type=text]")
                for i, v in enumerate((0.6, -0.9, 1.1)):
                    boxes.nth(9 + i).fill(str(v))
                    boxes.nth(9 + i).press("Enter")
                    page.wait_for_timeout(300)
                page.get_by_text("q1 (rad)").first.scroll_into_view_if_needed()
            elif cfg.mode == "real-arm":
                page.locator(".uplot").filter(has_text="commanded and measured").scroll_into_view_if_needed()
            else:  # the panel shows the front's plot, or the curves
                page.locator(".js-plotly-plot" if cfg.mode == "front" else ".uplot").first.scroll_into_view_if_needed()
            page.wait_for_timeout(1000)
            page.screenshot(path=cfg.out)
            browser.close()
    finally:
        app.shutdown()
        server.stop()
        if emu is not None:
            emu.close()
    print(f"{cfg.out} written")


def _play_the_pick(page) -> None:
    """Press glass_of_water, P1 (unless the arm does not reach it: then the arm's default task) and Play."""
    page.get_by_role("button", name="glass_of_water").wait_for(timeout=60_000)
    for name in ("glass_of_water", "P1", "Play"):
        button = page.get_by_role("button", name=name)
        if button.is_enabled():
            button.click()
            page.wait_for_timeout(500)  # viser's client passes one message per 50 ms
    page.wait_for_function("() => !document.body.innerText.includes('t = 0.00 s')", timeout=60_000)  # the motion has started


def _wait_for_the_last_frame(page, app) -> None:
    """Until the motion playing has reached its last frame and the browser has drawn it."""
    for _ in range(600):
        if app.state.q is not None and app.state.frame >= len(app.state.q) - 1 and not app.state.playing:
            break
        page.wait_for_timeout(100)
    page.wait_for_timeout(1500)  # the browser draws the last frame


def _send_to_the_arm(page, app) -> None:
    """Connect, Send motion and wait until the arm has played it (or say why not) and the page shows so."""
    arm = app.real_arm
    page.get_by_role("button", name="Connect").click()
    page.get_by_text("connected: ").wait_for(timeout=60_000)
    page.get_by_role("button", name="Send motion").click()
    page.get_by_text("sending").first.wait_for(timeout=60_000)
    for _ in range(1200):
        if arm.sending is not None and not arm.sending.is_alive():
            break
        page.wait_for_timeout(100)
    if "**done**" not in arm.arm_status.content or arm.trace_curves.rows < 2:
        raise SystemExit(f"the motion did not play on the emulated arm: {arm.arm_status.content}")
    page.get_by_text("done (exit 0)").wait_for(timeout=60_000)


if __name__ == "__main__":
    main(tyro.cli(Screenshot))
