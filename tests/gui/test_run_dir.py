"""A run directory given on the GUI's command line that it cannot show: a path that is no directory is exit 2;
an empty directory or a damaged run starts the GUI anyway, its status saying what is wrong and what to do,
with the reference planners playable (the server's own state, no browser)."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("viser", reason="the [gui] extra is not installed")

from assistive_arm_gym.commands.gui import main as gui_main
from assistive_arm_gym.gui import GuiConfig, serve
from assistive_arm_gym.gui.app import REFERENCES
from tests.gui.test_gui import _free_port

PLANNERS_ONLY = "; until then, the classical reference planners only"


def _status_at_start(run_dir) -> str:
    """The status line of a GUI started on ``run_dir``, after checking it shows the reference planners only
    and their motion."""
    server, app, _ = serve(GuiConfig(run_dir=str(run_dir), port=_free_port()), token="t" * 43)
    try:
        assert app.run is None and app.selected == {} and all(b.disabled for b in app.profile_buttons.values())
        assert app.choice.options == tuple(REFERENCES) and app.state.label in REFERENCES
        assert app.run_text.value == str(run_dir)
        assert app.state.q is not None and len(app.state.q) > 1  # the planner's motion, rolled out
        app.show_frame(len(app.state.q) - 1)  # as Step and Play do
        assert app.state.frame == len(app.state.q) - 1
        return app.status.content
    finally:
        app.shutdown()
        server.stop()


def test_an_empty_run_directory_starts_the_gui_and_says_to_train_one(tmp_path):
    empty = tmp_path / "x"
    empty.mkdir()
    assert _status_at_start(empty) == (
        f"**cannot load**: {empty} holds no trained run (no config.json): "
        f"train one with `assistive-arm train --out {empty}`{PLANNERS_ONLY}"
    )


def test_a_corrupted_selected_json_starts_the_gui_and_says_what_is_wrong(tmp_path, moea_run):
    run = tmp_path / "run"
    shutil.copytree(moea_run, run)
    (run / "selected.json").write_text('{"balanced": {"id": ')
    status = _status_at_start(run)
    what = f"**cannot load**: {run} holds a run the GUI cannot read ({run}/selected.json: not readable JSON"
    assert status.startswith(what), status
    todo = f"train it again (`assistive-arm train --out {run} --overwrite` and its other flags) or load another run"
    assert status.endswith(todo + PLANNERS_ONLY), status


def test_a_path_that_is_no_directory_is_refused_at_start(tmp_path, capsys):
    assert gui_main([str(tmp_path / "nowhere"), "--port", str(_free_port())]) == 2
    assert capsys.readouterr().err.strip() == f"error: {tmp_path / 'nowhere'}: no such run directory"
