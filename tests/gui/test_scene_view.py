"""The GUI in a scene (no browser: the server's own state): the boxes drawn, a colliding motion said and drawn red,
a goal in a box refused, and a colliding motion never sent to the real arm."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.gui.scene_view import LINK, RED
from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import paper_task
from tests.gui.test_gui import _free_port
from tests.hardware.helpers import write_calibration

TABLE = "examples/scenes/table.toml"


@pytest.fixture
def gui(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", min_max=(500, 2500))
    emu = make_emulator("ssc32").start()
    server, app, _ = serve(GuiConfig(port=_free_port(), calibration=str(cal), port_serial=emu.port, scene=TABLE), token="t" * 43)
    try:
        yield app, emu
    finally:
        app.shutdown()
        server.stop()
        emu.close()


def test_the_gui_draws_the_scene_and_refuses_a_motion_through_the_table(gui):
    app, emu = gui
    scene = Scene.from_file(TABLE)
    assert sorted(app.view.box_handles) == sorted(b.name for b in scene.boxes)
    for b in scene.boxes:
        np.testing.assert_allclose(app.view.box_handles[b.name].position, b.center)
    # the straight-line reference on P1 goes through the table's edge: said, and the arm is red where it touches
    app.select("reference: straight line")
    app.set_task(paper_task("P1", app.spec))
    assert "**collides**" in app.state.summary and "'table'" in app.state.summary, app.state.summary
    app.show_frame(len(app.state.q) - 1)
    assert tuple(np.asarray(app.view.links.colors).reshape(-1, 3)[0]) == RED
    app.show_frame(0)
    assert tuple(np.asarray(app.view.links.colors).reshape(-1, 3)[0]) == LINK
    # sending it: deploy's scene check refuses, nothing reaches the board
    arm = app.real_arm
    arm.connect()
    arm.send(manual=False)
    assert arm.sending is not None
    arm.sending.join(30)
    assert "refused, nothing sent" in arm.arm_status.content and "table" in arm.arm_status.content, arm.arm_status.content
    time.sleep(0.2)
    assert bytes(emu.raw).count(b"#") == 0
    # a reachable goal that puts the hand into the table is refused with the env's words
    app.set_goal(np.array([0.15, 0.25, -0.40]))
    assert "refused" in app.task_message.content and "'table'" in app.task_message.content, app.task_message.content


def test_a_run_trained_in_a_scene_is_shown_in_it_and_another_scene_is_refused(tmp_path):
    from tests.helpers import run_script

    torso = "examples/scenes/torso.toml"
    out = tmp_path / "torso_run"
    run_script("training/moea_ffnn.py", "--quick", "--scene", torso, "--out", out, "--no-progress", "--no-figures")
    with pytest.raises(ValueError, match="trained in scene 'torso'"):
        serve(GuiConfig(run_dir=str(out), port=_free_port(), scene=TABLE), token="t" * 43)
    server, app, _ = serve(GuiConfig(run_dir=str(out), port=_free_port()), token="t" * 43)
    try:
        assert app.scene == Scene.from_file(torso) and sorted(app.view.box_handles) == ["torso"]
    finally:
        app.shutdown()
        server.stop()


def test_an_arm_with_a_level_wrist_is_drawn_to_its_tools_tip():
    from assistive_arm_gym.sim.arm import ArmSpec, forward_kinematics

    arm = "examples/arms/so101.toml"
    server, app, _ = serve(GuiConfig(port=_free_port(), arm=arm), token="t" * 43)
    try:
        spec = ArmSpec.from_file(arm)
        app.view.draw_arm(np.asarray(spec.home))
        segs = np.asarray(app.view.links.points)
        assert segs.shape[0] == 4  # base to shoulder, upper arm, forearm, and the tool
        np.testing.assert_allclose(segs[-1, 1], forward_kinematics(np.asarray(spec.home), spec), atol=1e-6)
    finally:
        app.shutdown()
        server.stop()
