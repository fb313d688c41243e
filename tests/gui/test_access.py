"""Only the GUI's own page, opened with its token, can use the GUI: raw websocket clients with a
foreign Origin or no token, and a foreign page in Debian's chromium, get no state and move nothing."""

from __future__ import annotations

import http.server
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

import msgspec
import viser
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.gui.access import Access
from assistive_arm_gym.hardware.emulator import make_emulator
from tests.gui.test_gui import CHROMIUM, STATE_TIMEOUT, _free_port, _launch
from tests.hardware.helpers import decode_ssc32, write_calibration

pytestmark = pytest.mark.xdist_group("browser")
TOKEN = "t0ken-for-tests_" + "x" * 27


@pytest.fixture
def gui(tmp_path):
    """The GUI in this process (no run: the reference planners), with an SSC-32 emulator on a pty."""
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))
    emu = make_emulator("ssc32").start()
    server, app, _ = serve(GuiConfig(port=_free_port(), calibration=str(cal), port_serial=emu.port), token=TOKEN)
    try:
        yield server, app, emu
    finally:
        app.shutdown()
        server.stop()
        emu.close()


def _ws(port: int, origin: str | None, query: str = "", host: str = "localhost"):
    """A websocket client of the GUI at ``host`` (a name other than localhost: as after DNS rebinding)."""
    return connect(
        f"ws://{host}:{port}/{query}",
        sock=socket.create_connection(("127.0.0.1", port)),
        origin=origin,  # type: ignore[arg-type]
        subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
        open_timeout=10,
        max_size=16 << 20,  # the first message carries plotly.min.js (about 1.7 MB) for the front's plot
    )


def _click(ws, handle) -> None:
    """What viser's client sends when a button is clicked (after the camera message by which viser
    counts a client as connected)."""
    camera = {
        "type": "ViewerCameraMessage",
        "wxyz": [1.0, 0.0, 0.0, 0.0],
        "position": [1.0, 1.0, 1.0],
        "fov": 1.0,
        "image_height": 480,
        "image_width": 640,
        "near": 0.01,
        "far": 100.0,
        "look_at": [0.0, 0.0, 0.0],
        "up_direction": [0.0, 0.0, 1.0],
    }
    ws.send(msgspec.msgpack.encode(camera))
    ws.send(msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": True}}))


def test_a_foreign_origin_or_a_missing_token_gets_nothing_and_moves_nothing(gui):
    server, app, emu = gui
    port = server.get_port()
    own = f"http://localhost:{port}"
    refused = {
        "foreign origin, right token": (f"http://evil.example:{port}", f"?token={TOKEN}", None),
        "same host, other port": ("http://localhost:1", f"?token={TOKEN}", None),
        "own origin, no token": (own, "", None),
        "own origin, wrong token": (own, "?token=" + "y" * 43, None),
        "no origin, no token": (None, "", None),
        "DNS rebinding: foreign Host and Origin": (f"http://evil.example:{port}", f"?token={TOKEN}", "evil.example"),
    }
    for name, (origin, query, host) in refused.items():
        host = host or "localhost"
        with pytest.raises(InvalidStatus) as exc:
            _ws(port, origin, query, host)
        assert exc.value.response.status_code == 403, name
        assert b"refused" in exc.value.response.body, name
    time.sleep(0.5)
    assert bytes(emu.raw) == b""  # nothing reached the board

    # the same client with the page's own origin and the token: gets the GUI's state, and its click moves the arm
    with _ws(port, own, f"?token={TOKEN}") as ws:
        first = ws.recv(timeout=10)  # viser's state (msgpack, binary buffers after it)
        assert isinstance(first, bytes) and len(first) > 100
        _click(ws, app.real_arm.send_button)
        deadline = time.time() + 30
        while not bytes(emu.raw) and time.time() < deadline:
            time.sleep(0.1)
    assert bytes(emu.raw), f"the token holder's click did not reach the board: {app.real_arm.arm_status.content}"


def test_the_rule_itself():
    acc = Access(TOKEN)
    ok = {"Host": "localhost:8080", "Origin": "http://localhost:8080", "Upgrade": "websocket"}
    cookie = {**ok, "Cookie": f"other=1; {acc.cookie_name(8080)}={TOKEN}"}
    assert acc.refusal(8080, ok, f"/?token={TOKEN}") is None
    assert acc.refusal(8080, cookie, "/") is None
    # a cookie of another GUI on this machine (another port) is not this one's
    assert acc.refusal(8081, cookie, "/") is not None
    assert "may not connect" in (acc.refusal(8080, {**ok, "Origin": "http://localhost:9999"}, f"/?token={TOKEN}") or "")
    assert "token" in (acc.refusal(8080, ok, "/?token=") or "")
    # listening on every interface: the machine's own name is its origin, still only with the token
    wide = Access(TOKEN, "0.0.0.0")
    lan = {"Host": "arm-pc:8080", "Origin": "http://arm-pc:8080", "Upgrade": "websocket"}
    assert wide.refusal(8080, lan, f"/?token={TOKEN}") is None
    assert wide.refusal(8080, lan, "/") is not None
    assert acc.refusal(8080, lan, f"/?token={TOKEN}") is not None  # a loopback GUI is only localhost
    # --no-token: the origin is still checked
    open_ = Access(None)
    assert open_.refusal(8080, ok, "/") is None
    assert open_.refusal(8080, {**ok, "Origin": "http://evil.example"}, "/") is not None


def test_no_token_refuses_the_real_arm_controls(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))
    emu = make_emulator("ssc32").start()
    server, app, access = serve(GuiConfig(port=_free_port(), calibration=str(cal), port_serial=emu.port, token=False))
    try:
        assert access.token is None and app.real_arm.send_button.disabled
        app.real_arm.send(manual=True)
        app.real_arm.connect()
        assert "refused" in app.real_arm.arm_status.content
        time.sleep(0.3)
        assert bytes(emu.raw) == b""
    finally:
        app.shutdown()
        server.stop()
        emu.close()


class _EvilPage(http.server.BaseHTTPRequestHandler):
    """A page of another site that tries to open the GUI's websocket (cross-site websocket hijacking)."""

    gui_port = 0

    def do_GET(self):
        body = f"""<html><body><script>
        const ws = new WebSocket("ws://localhost:{self.gui_port}/", ["viser-v{viser.__version__}"]);
        ws.onopen = () => {{ document.title = "OPEN"; }};
        ws.onerror = () => {{ document.title = "REFUSED"; }};
        </script></body></html>""".encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
def test_a_page_of_another_site_cannot_use_the_gui_in_the_users_browser(gui):
    from playwright.sync_api import sync_playwright

    server, app, emu = gui
    port = server.get_port()
    _EvilPage.gui_port = port
    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _EvilPage)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    try:
        with sync_playwright() as p:
            browser = _launch(p)
            context = browser.new_context()
            context.set_default_timeout(STATE_TIMEOUT)
            page = context.new_page()
            # without the token the page says where to find it
            response = page.goto(f"http://localhost:{port}/")
            assert response is not None and response.status == 403
            assert "printed at start" in page.content()
            # the user's own page, opened with the URL printed at start: the GUI loads (and sets the cookie)
            page.goto(f"http://localhost:{port}/?token={TOKEN}")
            page.get_by_role("button", name="Send motion").wait_for()
            page.goto(f"http://localhost:{port}/")  # the cookie now stands for the token
            page.get_by_role("button", name="Send motion").wait_for()
            # a page of another site (another port of localhost, or 127.0.0.1), in the same browser
            for host in ("localhost", "127.0.0.1"):
                other = context.new_page()
                other.goto(f"http://{host}:{evil.server_port}/")
                other.wait_for_function("document.title !== ''")
                assert other.title() == "REFUSED", host
            browser.close()
    finally:
        evil.shutdown()
    assert bytes(emu.raw) == b""
    np.testing.assert_equal(app.state.playing, False)


HOSTILE_VALUES = [1e308, -1e308, float("nan"), float("inf"), "x", None, [], {}, True, 2**63 - 1]
HOSTILE_VECTORS = [[1e308, 0.0, 0.0], [float("nan")] * 3, [1.0, 2.0], "abc", [True, 1, 2], None, [[0.1], 0.2, 0.3]]


def test_hostile_messages_of_the_token_holder_are_refused_and_the_gui_stays_up(gui):
    """What no widget of the page would send (NaN, 1e308, a string, a list of the wrong length), sent
    as viser's messages by a client holding the token, then Send: refused in the status, never a
    failure, a traceback or an unchecked pose on the board; the GUI still serves its state after."""
    server, app, emu = gui
    port = server.get_port()
    own = f"http://localhost:{port}"
    rng = np.random.default_rng(0)
    arm = app.real_arm
    numbers = [*arm.joint_sliders, app.time_slider]
    vectors = [app.goal_input, app.start_input, arm.ik_target]
    with _ws(port, own, f"?token={TOKEN}") as ws:
        ws.recv(timeout=10)
        for k in range(24):
            handle, values = (
                (numbers[rng.integers(len(numbers))], HOSTILE_VALUES)
                if k % 2
                else (vectors[rng.integers(len(vectors))], HOSTILE_VECTORS)
            )
            value = values[rng.integers(len(values))]
            update = {"type": "GuiUpdateMessage", "uuid": handle._impl.uuid, "updates": {"value": value}}
            ws.send(msgspec.msgpack.encode(update))
            _click(ws, arm.mirror_button if k % 3 else arm.send_button)
            time.sleep(0.3)
            if arm.sending is not None and arm.sending.is_alive():  # a valid motion (an earlier value stayed): stop it
                arm.stop()
                arm.sending.join(timeout=30)
            with app.lock:
                status = f"{app.status.content} {arm.arm_status.content}"
            assert "failed" not in status and "may not have been stopped" not in status, (value, status)
    # whatever reached the board was a pose the calibration allows (a refused value sends nothing)
    moves, _, other = decode_ssc32(bytes(emu.raw))
    assert all(500 <= us <= 2500 for move in moves for us in move.values())
    assert not [line for line in other if not line.startswith((b"VER", b"Q", b"STOP"))], other[:5]
    with _ws(port, own, f"?token={TOKEN}") as ws:  # still up
        assert len(ws.recv(timeout=10)) > 100
