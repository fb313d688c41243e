"""The GUI's picture in the docs, made again: a run's glass_of_water pick played to P1, in Debian's chromium.

    python training/moea_ffnn.py --preset gentle --out runs/gentle_s0
    python bench/gui_screenshot.py runs/gentle_s0 --out docs/gui.png
    python bench/gui_screenshot.py runs/gentle_s0 --mode curves --out docs/gui_curves.png
    python bench/gui_screenshot.py runs/gentle_s0 --mode manual --out docs/gui_manual.png

Serves the GUI on the run (as ``assistive-arm gui`` does, with its token), opens it in chromium
under Playwright (``executable_path``: Playwright's own browser download is not used), presses
glass_of_water, P1 and Play, waits for the motion's last frame, scrolls the panel to the front's plot
and saves a 1500 x 950 screenshot.
The run directory shows as given, so give it relative to the checkout (no machine path in the picture).
"""

from __future__ import annotations

import secrets
import shutil
from dataclasses import dataclass
from typing import Literal

import tyro

from assistive_arm_gym.gui import GuiConfig, serve


@dataclass(frozen=True)
class Screenshot:
    """The docs' GUI picture from a MOEA run."""

    run: tyro.conf.Positional[str]
    """The MOEA run to show (relative to the checkout, as it appears in the picture)."""
    out: str = "docs/gui.png"
    """Where the PNG goes."""
    mode: Literal["front", "curves", "manual"] = "front"
    """What the panel shows: the front's plot, the motion's curves, or the Manual folder with a pose typed in."""


def main(cfg: Screenshot) -> None:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("Debian's chromium is not installed (apt-get install chromium)")
    token = secrets.token_urlsafe(32)
    server, app, _ = serve(GuiConfig(run_dir=cfg.run, port=8765), token=token)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=chromium, args=["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
            )
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            page.goto(f"http://localhost:{server.get_port()}/?token={token}")
            for name in ("glass_of_water", "P1", "Play"):
                page.get_by_role("button", name=name).wait_for(timeout=60_000)
                page.get_by_role("button", name=name).click()
                page.wait_for_timeout(500)  # viser's client passes one message per 50 ms
            page.wait_for_function(
                "() => !document.body.innerText.includes('t = 0.00 s')", timeout=60_000
            )  # the motion has started
            for _ in range(600):  # ... and reached its last frame
                if app.state.q is not None and app.state.frame >= len(app.state.q) - 1 and not app.state.playing:
                    break
                page.wait_for_timeout(100)
            page.wait_for_timeout(1500)  # the browser draws the last frame
            for close in page.locator(".mantine-Notification-closeButton").all():  # "software WebGL" notice
                close.click()
            if cfg.mode == "manual":  # a pose typed into the joint sliders' boxes (after near x2, start x3, goal x3, frame)
                boxes = page.locator("input[type=text]")
                for i, v in enumerate((0.6, -0.9, 1.1)):
                    boxes.nth(9 + i).fill(str(v))
                    boxes.nth(9 + i).press("Enter")
                    page.wait_for_timeout(300)
                page.get_by_text("q1 (rad)").first.scroll_into_view_if_needed()
            else:  # the panel shows the front's plot, or the curves
                page.locator(".js-plotly-plot" if cfg.mode == "front" else ".uplot").first.scroll_into_view_if_needed()
            page.wait_for_timeout(1000)
            page.screenshot(path=cfg.out)
            browser.close()
    finally:
        app.shutdown()
        server.stop()
    print(f"{cfg.out} written")


if __name__ == "__main__":
    main(tyro.cli(Screenshot))
