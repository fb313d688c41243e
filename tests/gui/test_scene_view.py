"""The GUI in a scene (no browser: the server's own state): the shapes drawn (a mesh as its triangles), a colliding
motion said and drawn red, a goal in a shape refused, and a colliding motion never sent to the real arm."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.gui.scene_view import BOX_COLOUR, LINK, RED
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
    assert all(tuple(solid.color) == RED for solid in app.view.solids)
    app.show_frame(0)
    assert all(tuple(solid.color) == LINK for solid in app.view.solids)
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
        from assistive_arm_gym.sim.scene import arm_segments

        spec = ArmSpec.from_file(arm)
        q = np.asarray(spec.home)
        app.view.draw_arm(q)
        starts, ends, radii = arm_segments(q.reshape(3, 1), spec)
        assert len(app.view.solids) == len(radii) == 6  # two of the base row (d, a), upper arm, forearm, tool, hand
        np.testing.assert_allclose(app.view.solids[-1].position, forward_kinematics(q, spec), atol=1e-6)
        for solid, a, b in zip(app.view.solids, starts[..., 0], ends[..., 0]):  # each capsule lies on its segment
            w, x, y, z = solid.wxyz
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
                ]
            )
            np.testing.assert_allclose(np.asarray(solid.position) + R @ [0, 0, np.linalg.norm(b - a) / 2], b, atol=1e-9)
    finally:
        app.shutdown()
        server.stop()


def test_the_start_gizmo_follows_the_start_and_a_dragged_start_moves_the_numbers():
    server, app, _ = serve(GuiConfig(port=_free_port()), token="t" * 43)
    try:
        np.testing.assert_allclose(app.view.start_gizmo.position, app._start_hand(), atol=1e-9)
        app.set_task(paper_task("P2", app.spec))
        np.testing.assert_allclose(app.view.start_gizmo.position, app._start_hand(), atol=1e-9)
        dragged = np.asarray(app._start_hand()) + [0.0, 0.0, 0.03]
        app.set_start_hand(dragged)  # what the gizmo's callback calls with its new position
        assert app.task_message.content == "start reachable"
        np.testing.assert_allclose(app.start_input.value, np.round(dragged, 4), atol=1e-4)
        np.testing.assert_allclose(app.view.start_gizmo.position, dragged, atol=1e-6)
        app.set_start_hand(np.array([2.0, 0.0, 0.0]))  # out of reach: refused, the start stays
        assert "refused" in app.task_message.content
        np.testing.assert_allclose(app._start_hand(), dragged, atol=1e-6)
    finally:
        app.shutdown()
        server.stop()


def test_a_playing_motion_hides_the_task_gizmos_and_workspace_then_shows_them_again():
    """While a motion plays, what is only for placing a task is hidden (a browser without a GPU spends most of a
    frame drawing it); paused or ended, it is back. The frames' text is rewritten on the first and the last."""
    server, app, _ = serve(GuiConfig(port=_free_port()), token="t" * 43)
    handles = (app.view.goal_gizmo, app.view.start_gizmo, app.view.workspace)
    try:
        assert all(h.visible for h in handles)
        app.play()
        deadline = time.time() + 30
        while app.state.frame < 2 and time.time() < deadline:
            time.sleep(0.01)
        assert app.state.playing and not any(h.visible for h in handles)
        app.state.playing = False  # what the Pause button does
        while any(not h.visible for h in handles) and time.time() < deadline:
            time.sleep(0.01)
        assert all(h.visible for h in handles)
        time.sleep(0.2)  # the player's next ticks: the text is the paused frame's, not one of 4 frames before
        assert f"t = {app.state.frame * app.spec.dt:.2f} s" in app.motion_text.content
        app.play()
        while app.state.playing and time.time() < deadline:
            time.sleep(0.01)
        last = len(app.state.q) - 1
        assert app.state.frame == last and f"t = {last * app.spec.dt:.2f} s" in app.motion_text.content
        while any(not h.visible for h in handles) and time.time() < deadline:
            time.sleep(0.01)
        assert all(h.visible for h in handles)
    finally:
        app.shutdown()
        server.stop()


@pytest.mark.parametrize(
    ("path", "goal", "into"),
    [
        ("examples/scenes/seated_person.toml", (0.45, 0.2, 0.12), "sphere 'head'"),  # a goal in the head
        ("examples/scenes/tray_table.toml", (0.15, 0.35, -0.43), "mesh 'tray_table'"),  # in the tray's top
    ],
    ids=["seated_person", "tray_table"],
)
def test_the_gui_draws_a_scenes_spheres_capsules_and_meshes(path, goal, into):
    server, app, _ = serve(GuiConfig(port=_free_port(), scene=path), token="t" * 43)
    try:
        scene = Scene.from_file(path)
        assert sorted(app.view.box_handles) == sorted(s.name for s in scene.shapes)
        for s in scene.rounds:  # each mesh centred on its segment
            np.testing.assert_allclose(app.view.box_handles[s.name].position, (np.array(s.a) + np.array(s.b)) / 2)
        for m in scene.meshes:  # its own triangles where they are, in the obstacles' colour
            drawn = app.view.box_handles[m.name]
            assert len(drawn.faces) == len(m.triangles)
            np.testing.assert_allclose(drawn.vertices[drawn.faces], m.triangles, atol=1e-6)  # float32
            np.testing.assert_allclose(drawn.position, (0.0, 0.0, 0.0))
            assert tuple(drawn.color) == BOX_COLOUR and drawn.opacity == 0.6
        app.set_goal(np.array(goal))
        assert "refused" in app.task_message.content and into in app.task_message.content, app.task_message.content
    finally:
        app.shutdown()
        server.stop()


def test_a_frame_is_drawn_once_and_the_slider_still_draws_the_frame_it_is_moved_to(gui, monkeypatch):
    """show_frame moves the frame slider, whose callback used to draw the same frame a second time: every message
    twice to every browser, each frame of a playback."""
    app, _ = gui
    app.set_task(paper_task("P1", app.spec))
    drawn = []
    draw = app.view.draw_arm
    monkeypatch.setattr(app.view, "draw_arm", lambda q: (drawn.append(np.array(q)), draw(q)))
    app.show_frame(3)
    app.show_frame(4)
    time.sleep(0.2)  # a callback run later would have drawn by now
    assert len(drawn) == 2 and app.time_slider.value == 4.0
    app.time_slider.value = 7.0  # as the browser's slider does
    time.sleep(0.2)
    assert len(drawn) == 3 and app.state.frame == 7
    np.testing.assert_array_equal(drawn[-1], app.state.q[7])
