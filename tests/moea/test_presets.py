"""Presets and the training command line: a preset sets defaults, explicit flags override it."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from assistive_arm_gym.commands.train import main
from assistive_arm_gym.moea.train_config import PRESETS, QUICK, TrainConfig, parse_train_config, preset_config


def test_paper_preset_is_table_2():
    cfg = parse_train_config([])
    assert cfg == TrainConfig() == preset_config("paper")
    assert cfg.search.islands == (500, 500, 400) and cfg.search.generations == 80
    assert set(PRESETS) >= {"paper"}


def test_explicit_flags_override_quick_and_the_preset():
    quick = parse_train_config(["--quick"])
    assert quick.quick and quick.search.islands == QUICK["search"]["islands"] and quick.train_tasks == QUICK["train_tasks"]
    mixed = parse_train_config(["--quick", "--generations", "3", "--train-tasks", "5"])
    assert mixed.search.generations == 3 and mixed.train_tasks == 5 and mixed.search.islands == quick.search.islands
    assert parse_train_config(["--generations", "3", "--quick"]).search.generations == 3  # order does not matter


def test_config_round_trips_through_json():
    cfg = replace(preset_config("paper", quick=True), seed=7, out="runs/x")
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--preset", "fastest"], "--preset must be one of"),
        (["--budget-minutes", "nan"], "--budget-minutes must be a finite number >= 0"),
        (["--stop-after", "-1"], "--stop-after must be >= 0"),
        (["--migration-count", "-3"], "--migration-count must be a whole number in 0..100,000"),
        (["--weight-bound", "inf"], "--weight-bound must be a positive finite number"),
        (["--islands", "5", "5"], "--strategies names 3"),
    ],
)
def test_bad_settings_exit_2_in_process(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.setenv("COLUMNS", "200")  # tyro wraps its error box to the terminal width
    try:
        code = main(["--out", str(tmp_path / "bad"), "--no-progress", *argv])
    except SystemExit as exc:  # tyro reports a config's ValueError itself, with exit code 2
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_best_and_gentle_presets_keep_the_paper_budget():
    paper, best, gentle = (preset_config(n) for n in ("paper", "best", "gentle"))
    for cfg in (best, gentle):  # the same evaluations as the paper: 1400 x 80
        assert abs(cfg.search.evaluations - 112_000) <= 0.01 * 112_000
    assert best.search.islands == (70, 70, 70) and best.action_mode == paper.action_mode == "joint"
    assert best.search.ranks_on == ("td", "ds", "ts") and paper.search.ranks_on == ()
    assert (gentle.action_mode, gentle.stability, gentle.cover_tasks, gentle.heldout_tasks) == (
        "minimum_jerk",
        "smooth",
        True,
        500,
    )
    for cfg in (paper, best, gentle):  # every preset trains on covering tasks and picks on validated members
        assert cfg.cover_tasks and cfg.validation_tasks == 200 and cfg.min_validation_success == 0.98
    assert not parse_train_config(["--no-cover-tasks"]).cover_tasks
    flags = parse_train_config(["--preset", "gentle", "--stability", "paper", "--quick"])
    assert flags.stability == "paper" and flags.action_mode == "minimum_jerk" and flags.quick
    assert flags.search.islands == (80, 80) and flags.search.strategies == ("sbx_pm1",) * 2


def test_the_scene_preset_keeps_the_budget_and_its_table():
    from assistive_arm_gym.sim.scene import Scene

    scene = preset_config("scene")
    assert abs(scene.search.evaluations - 112_000) <= 0.01 * 112_000
    assert (scene.obs_mode, scene.action_mode, scene.line_collides_share, scene.train_tasks, scene.train_misses) == (
        "joints_line",
        "checked_via",
        0.5,
        128,
        6,
    )
    assert Scene.from_file(scene.scene).name == "table"
    quick = parse_train_config(["--preset", "scene", "--quick"])
    assert quick.train_tasks == 2 and quick.train_misses == 0 and quick.scene == scene.scene
