"""The simulator GUI in a real browser: Debian's chromium driven by Playwright, the server in a
subprocess over a --quick run, the real-arm panel against a pty emulator ([gui] extra)."""

from __future__ import annotations

import csv
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")
pytest.importorskip("yourdfpy", reason="the [gui] extra is not installed")

import yourdfpy

from assistive_arm_gym import ArmSpec, forward_kinematics
from assistive_arm_gym.commands.urdf import main as urdf_main
from assistive_arm_gym.evaluation.evaluator import rollout
from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.policies.controller import load_controller
from assistive_arm_gym.sim.tasks import paper_task
from tests.hardware.helpers import CHANNELS, JOINTS, decode_ssc32, pulse_to_angle, write_calibration
from tests.helpers import ROOT

GOAL_X, FRAME = 5, 8
"""The panel's text boxes: the front's "near" (x, y), start x, y, z, goal x, y, z, the frame, q1..q3, ..."""
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# One test process runs the browser tests, one after the other (pytest -n 2 --dist loadgroup): each has its own
# GUI server, board emulator and chromium, and their waits are real time.
pytestmark = pytest.mark.xdist_group("browser")
STATE_TIMEOUT = 120_000
"""How long (ms) a test waits for the page to show a state or to take a click: generous, since a machine
loaded on both cores takes seconds to render what takes milliseconds alone (and Playwright's own 30 s
default then runs out); the wait ends as soon as it shows."""


def test_urdf_forward_kinematics_equals_the_package(tmp_path):
    spec = ArmSpec()
    path = tmp_path / "arm.urdf"
    assert urdf_main(["--out", str(path)]) == 0
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert robot.actuated_joint_names == [j.name for j in spec.joints]
    for j, name in zip(spec.joints, robot.actuated_joint_names):
        limit = robot.joint_map[name].limit
        assert (limit.lower, limit.upper) == pytest.approx(j.qlim) and limit.velocity == pytest.approx(spec.max_joint_speed)
    rng = np.random.default_rng(0)
    for q in rng.uniform(spec.qlim[:, 0], spec.qlim[:, 1], size=(50, 3)):
        robot.update_cfg(q)
        np.testing.assert_allclose(robot.get_transform("hand", "base_link")[:3, 3], forward_kinematics(q, spec), atol=1e-9)
    # an offset or a d on a pitch joint is carried too (a spec other than the paper's)
    import dataclasses

    other = dataclasses.replace(
        spec, joints=(spec.joints[0], dataclasses.replace(spec.joints[1], offset=0.3, d=0.05), spec.joints[2])
    )
    robot = yourdfpy.URDF.load(io.StringIO(other.to_urdf()), build_scene_graph=True, load_meshes=False)
    q = np.array([0.4, -0.7, 0.9])
    robot.update_cfg(q)
    np.testing.assert_allclose(robot.get_transform("hand", "base_link")[:3, 3], forward_kinematics(q, other), atol=1e-9)


def _launch(playwright):
    """Debian's chromium under Playwright, as root without a GPU."""
    return playwright.chromium.launch(
        executable_path=CHROMIUM, args=["--no-sandbox", "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
    )


def _page(browser, **kwargs):
    """A new page whose every wait and click allows STATE_TIMEOUT."""
    page = browser.new_page(**kwargs)
    page.set_default_timeout(STATE_TIMEOUT)
    return page


def _settle(page) -> None:
    """viser's client (1.1) sends a panel's GUI messages through one throttled sender: at most one per
    50 ms, and of those held back only the newest goes. So two widget changes or clicks within 50 ms
    of a sent one lose the first (seen here: a typed value the server never got). Between actions
    whose effect a test does not wait for, it waits that window out."""
    page.wait_for_timeout(150)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def gui_server(moea_run, tmp_path):
    """The GUI over the session's --quick run, with a calibration and an SSC-32 emulator on a pty."""
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))  # room for the quick run's wide swings
    emu = make_emulator("ssc32").start()
    port = _free_port()
    tmp = tmp_path / "tmp"  # the GUI's temporary files (its sends' folder), to see them removed at the end
    tmp.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-m", "assistive_arm_gym.commands", "gui", str(moea_run), "--port", str(port)]
        + ["--calibration", str(cal), "--port-serial", emu.port],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        cwd=ROOT,
        env={**os.environ, "TMPDIR": str(tmp)},
    )
    try:
        line = ""
        deadline = time.time() + 60
        while "GUI at http://" not in line and time.time() < deadline:
            line = proc.stdout.readline() if proc.stdout else ""
            assert proc.poll() is None, line
        url = line.split("GUI at ", 1)[1].split()[0]  # with its token
        assert url.startswith(f"http://localhost:{port}/?token="), line
        yield url, emu, proc
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C stops it cleanly (a no-op if the test stopped it already)
        try:
            out, _ = proc.communicate(timeout=20)
        finally:
            proc.kill()
            emu.close()
        assert proc.returncode == 0 and "GUI stopped" in out, out
    assert not list(tmp.glob("aag_gui_*")), "the sends' folder outlives the GUI"


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_gui_in_a_real_browser(gui_server, moea_run, tmp_path):
    from playwright.sync_api import expect, sync_playwright

    from assistive_arm_gym.gui.app import fmt_objectives
    from assistive_arm_gym.gui.real_arm import fmt_vec

    url, emu, _ = gui_server
    spec = ArmSpec()
    selected = json.loads((moea_run / "selected.json").read_text())
    with sync_playwright() as p:
        browser = _launch(p)
        page = _page(browser, viewport={"width": 1400, "height": 1000})
        page.goto(url)
        page.get_by_role("button", name="glass_of_water").wait_for()
        page.screenshot(path=tmp_path / "loaded.png")
        _check_front_plot(page, selected, tmp_path)
        _check_numbers_are_readable(page.locator("body").inner_text())

        # a task-profile button selects its pick and shows its objectives as selected.json has them
        page.get_by_role("button", name="glass_of_water").click()
        pick = selected["glass_of_water"]
        shown = fmt_objectives([pick["f_time"], pick["f_distance"], pick["f_stability"]])  # time 30.1 steps, distance ...
        page.get_by_text(f"profile glass_of_water → {pick['id']}").wait_for()
        assert shown in page.get_by_text("profile glass_of_water").inner_text()

        # play: the time slider advances (its number box: inputs are the front's "near" x2, start x3, goal x3,
        # frame, q1..q3, IK target x3)
        boxes = page.locator("input[type=text]")
        assert boxes.nth(FRAME).input_value() == "0"
        angles = page.locator(".uplot").filter(has_text="joint angles (rad)")
        angles.scroll_into_view_if_needed()
        angles.screenshot(path=tmp_path / "curves_0.png")
        page.get_by_role("button", name="Play").click()
        expect(boxes.nth(FRAME)).not_to_have_value("0", timeout=STATE_TIMEOUT)  # the frame moves on, however loaded the machine
        assert int(boxes.nth(FRAME).input_value()) > 0
        assert "t = 0.00 s" not in page.get_by_text("t = ").inner_text()
        page.get_by_role("button", name="Pause").click()
        _settle(page)
        angles.screenshot(path=tmp_path / "curves_k.png")  # the playhead has moved with the frame
        assert _pixels(tmp_path / "curves_0.png").shape == _pixels(tmp_path / "curves_k.png").shape
        assert np.abs(_pixels(tmp_path / "curves_0.png") - _pixels(tmp_path / "curves_k.png")).sum() > 0

        # the joint sliders (typed into their number boxes): the shown hand equals forward_kinematics.
        # All three are typed, so the expected hand depends on nothing read back from the page. (Once,
        # typed without a pause, the hand did not show: viser's throttled sender had dropped an angle.)
        q = [0.5, -1.2, 0.8]
        for i, v in enumerate(q):
            boxes.nth(FRAME + 1 + i).fill(str(v))
            boxes.nth(FRAME + 1 + i).press("Enter")
            _settle(page)
        want = forward_kinematics(np.array(q), spec)
        hand = f"hand {fmt_vec(want)} m"
        try:
            page.get_by_text(hand).wait_for()
        except Exception:  # say what the page shows instead
            pytest.fail(f"no '{hand}' after typing q = {q}; the page shows: {page.get_by_text('hand (').all_inner_texts()}")

        # an unreachable goal, typed: the env's own message, nothing runs
        before = page.get_by_text("steps (").inner_text()
        goal_x = boxes.nth(GOAL_X)
        goal_x.fill("0.9")
        goal_x.press("Enter")
        page.get_by_text("refused: goal").wait_for()
        assert "is not reachable" in page.get_by_text("refused: goal").inner_text()
        assert page.get_by_text("steps (").inner_text() == before
        goal_x.fill("0.15")
        goal_x.press("Enter")
        page.get_by_text("goal reachable").wait_for()

        # the real arm: connect to the emulator, send the motion, the emulator gets the planned pulses
        page.get_by_role("button", name="Connect").click()
        page.get_by_text("connected: ssc32").wait_for()
        page.get_by_role("button", name="glass_of_water").click()
        page.get_by_role("button", name="Send motion").click()
        page.get_by_text("done (exit 0)").wait_for()
        assert list((tmp_path / "tmp").glob("aag_gui_*/send-001.csv"))  # until the GUI stops (gui_server's check)
        page.screenshot(path=tmp_path / "sent.png")
        page.get_by_role("button", name="STOP").click()
        page.get_by_text("stopped (nothing was being sent)").wait_for()

        # a member chosen on the plot: the point nearest to a typed (distance, stability) is selected and plays
        front = list(csv.DictReader(io.StringIO((moea_run / "front.csv").read_text())))
        far = max(front, key=lambda r: float(r["f_distance"]))
        near = page.locator("input[type=text]")
        for i, v in enumerate((float(far["f_distance"]) * 1000, float(far["f_stability"]))):
            near.nth(i).fill(f"{v:.3f}")
            near.nth(i).press("Enter")
            _settle(page)
        page.get_by_role("button", name="Select nearest").click()
        page.get_by_text(f"{far['id']}: time").wait_for()
        expect(boxes.nth(FRAME)).not_to_have_value("0", timeout=STATE_TIMEOUT)  # it plays
        _check_numbers_are_readable(page.locator("body").inner_text())
        browser.close()
    # the emulator got the planned motion: the pick's rollout from P1's start to P1's goal, ending at its last pose
    net = load_controller(moea_run / "controllers" / f"{pick['id']}.safetensors")
    _, q_sim, _ = rollout(net, paper_task("P1", spec), spec)
    moves, _, _ = decode_ssc32(bytes(emu.raw))
    assert len(moves) >= len(q_sim)
    angles = [float(pulse_to_angle(moves[-1][ch], joint)) for ch, joint in zip(CHANNELS, JOINTS.values())]
    np.testing.assert_allclose(angles, q_sim[-1], atol=0.003)  # 1 µs of pulse is ~0.0016 rad


def _check_front_plot(page, selected: dict, tmp_path) -> None:
    """The front as the browser draws it: axis titles with units, one named marker per profile pick and the
    reference family in the legend, and the picks' red markers in the plot's pixels."""
    from PIL import Image
    from playwright.sync_api import expect

    plot = page.locator(".js-plotly-plot").first
    plot.scroll_into_view_if_needed()
    expect(plot.locator(".xtitle")).to_have_text("distance (mm)")
    expect(plot.locator(".ytitle")).to_have_text("stability (m/s)")
    expect(plot.locator(".cbtitle")).to_contain_text("time (steps)")
    legend = plot.locator(".legendtext").all_text_contents()  # SVG text: no innerText
    for profile, pick in selected.items():  # one entry per picked member, naming every profile that picks it
        assert any(profile in t.split(":")[0] and t.endswith(f": {pick['id']}") for t in legend), legend
    assert any(t.startswith("reference: IK + minimum jerk") for t in legend), legend
    plot.screenshot(path=tmp_path / "front.png")
    rgb = np.asarray(Image.open(tmp_path / "front.png").convert("RGB")).astype(int)
    red = (rgb[..., 0] > 200) & (rgb[..., 1] < 60) & (rgb[..., 2] < 60)
    assert red.sum() > 40, f"{red.sum()} red pixels: the picks' markers are not drawn"


def _pixels(path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _check_numbers_are_readable(text: str) -> None:
    """No number the page shows has an exponent or more than 4 significant digits."""
    assert not re.search(r"\d[eE][+-]?\d", text), re.findall(r"\S*\d[eE][+-]?\d\S*", text)
    for number in re.findall(r"(?<![\w.])\d+\.\d+", text):
        digits = number.replace(".", "").lstrip("0")
        assert len(digits) <= 4, f"{number} has {len(digits)} significant digits"


def _server_has(other_tab, path: str) -> None:
    """The run path typed in one tab reached the server: the other tab shows it (before a click that
    reads it; see _settle)."""
    from playwright.sync_api import expect

    expect(other_tab.get_by_role("textbox").first).to_have_value(path, timeout=STATE_TIMEOUT)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_gui_bad_input_never_takes_the_server_down(gui_server, moea_run, tmp_path):
    """Two tabs share one state; a missing run, a broken controller file and a serial port that
    vanishes mid-motion each show an error and the server stays up; a closed tab leaves it running."""
    from playwright.sync_api import expect, sync_playwright

    url, emu, proc = gui_server
    broken = tmp_path / "broken_run"
    shutil.copytree(moea_run, broken)
    first = sorted((broken / "controllers").iterdir())[0]
    first.write_bytes(b"not a controller")
    with sync_playwright() as p:
        browser = _launch(p)
        one, two = _page(browser), _page(browser)
        for page in (one, two):
            page.goto(url)
            page.get_by_role("button", name="Load run").wait_for()
        for bad, says in ((tmp_path / "missing", ": no such run directory"), (broken, " holds a run the GUI cannot read")):
            box = one.get_by_role("textbox").first
            box.fill(str(bad))
            box.press("Enter")
            _server_has(two, str(bad))
            one.get_by_role("button", name="Load run").click()
            # the other tab sees the same state
            two.get_by_text(f"cannot load: {bad}{says}").wait_for()
        # back to the good run; send a motion and pull the serial port away while it plays
        box = one.get_by_role("textbox").first
        box.fill(str(moea_run))
        box.press("Enter")
        _server_has(two, str(moea_run))
        one.get_by_role("button", name="Load run").click()
        two.get_by_text("controllers on the front").wait_for()
        one.get_by_role("button", name="balanced").click()
        two.get_by_text("profile balanced →").wait_for()
        one.get_by_role("button", name="Send motion").click()
        two.get_by_text("sending").wait_for()
        # pull the board away once the motion is playing on it
        assert emu.wait_for(lambda events: sum(e.kind == "move" for e in events) >= 3, timeout=30)
        emu.close()  # the board vanishes mid-motion
        try:
            two.get_by_text("board failure").wait_for()
        except Exception:  # say what the page shows instead
            pytest.fail(
                "no 'board failure' after the board vanished; the page says:\n" + two.locator("body").inner_text()[-3000:]
            )
        one.close()  # a closed tab leaves the server running
        two.get_by_role("button", name="P2").click()
        expect(two.locator("input[type=text]").nth(GOAL_X)).to_have_value("0.05", timeout=STATE_TIMEOUT)  # P2's goal x, 5 cm
        two.get_by_role("button", name="STOP").click()
        two.get_by_text("stopped (nothing was being sent)").wait_for()
        browser.close()
    assert proc.poll() is None


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_stopping_the_gui_mid_motion_stops_the_servos_first(gui_server):
    """SIGTERM while a motion is being sent: the board gets the stop before the server goes, exit 0."""
    from playwright.sync_api import sync_playwright

    url, emu, proc = gui_server
    with sync_playwright() as p:
        browser = _launch(p)
        page = _page(browser)
        page.goto(url)
        page.get_by_role("button", name="balanced").wait_for()
        page.get_by_role("button", name="balanced").click()
        _settle(page)
        page.get_by_role("button", name="Send motion").click()
        assert emu.wait_for(lambda events: sum(e.kind == "move" for e in events) >= 3, timeout=30)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
        browser.close()
    _, events = emu.snapshot()
    kinds = [e.kind for e in events]
    assert "stop" in kinds, kinds[-10:]
    assert "move" not in kinds[kinds.index("stop") :], "nothing moves after the stop"


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_dragging_the_goal_gizmo_out_of_reach_is_refused(gui_server):
    """Drag the goal gizmo's x arrow with the mouse (the initial camera puts it at a known pixel in a
    1200 x 800 page): inside the reach the goal follows; beyond it the env's message, nothing runs."""
    from playwright.sync_api import sync_playwright

    url, _, _ = gui_server
    with sync_playwright() as p:
        browser = _launch(p)
        page = _page(browser, viewport={"width": 1200, "height": 800})
        page.goto(url)
        page.get_by_role("button", name="P1").wait_for()
        goal_x = page.locator("input[type=text]").nth(GOAL_X)
        assert goal_x.input_value() == "0.15"
        motion = page.get_by_text("steps (").inner_text()
        refused = page.get_by_text("is not reachable")
        # The drag works once the 3-D scene is drawn, which nothing on the page announces (a loaded machine
        # takes seconds): drag, and drag again until the server has answered it (the refusal shows).
        deadline = time.time() + 60
        while not refused.is_visible():
            assert time.time() < deadline, "the gizmo never took the drag"
            page.mouse.move(752, 306)  # on the gizmo's x arrow, beside the goal marker
            page.mouse.down()
            for k in range(1, 21):
                page.mouse.move(752 + 4 * k, 306 + 2 * k)
                page.wait_for_timeout(30)
            page.mouse.up()
            try:
                refused.wait_for(timeout=3_000)
            except Exception:  # not drawn yet: the drag went to the empty canvas
                pass
        assert "refused: goal" in page.get_by_text("is not reachable").inner_text()
        moved = float(goal_x.input_value())
        assert 0.15 < moved < 0.3  # the goal followed the drag while it was reachable, then stopped
        assert page.get_by_text("steps (").inner_text() != motion  # re-planned to the last reachable goal
        browser.close()


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
@pytest.mark.slow  # 33 s in the suite; the GUI's smoke and its real-arm panel (test_real_arm.py) run by default
def test_the_docs_screenshot_is_made_by_its_script(moea_run, tmp_path):
    """--mode real-arm: the default mode's steps (the pick played to its last frame), and the pick played on an
    emulated bus-servo arm; the script exits 0 only once the arm has played it ("done") and its trace is charted.
    Here a Feetech arm of the paper's shape, its range wide enough for the quick run."""
    from PIL import Image

    from tests.hardware.test_closed_loop import write_bus_calibration
    from tests.helpers import run_script

    cal = write_bus_calibration(tmp_path / "cal.toml", "feetech", rate_hz=20)
    cal.write_text(cal.read_text().replace("min = 1024", "min = 300").replace("max = 3072", "max = 3800"))
    out = tmp_path / "gui_real_arm.png"
    run_script("bench/gui_screenshot.py", moea_run, "--mode", "real-arm", "--calibration", cal, "--out", out, timeout=300)
    assert Image.open(out).size == (1500, 950)
