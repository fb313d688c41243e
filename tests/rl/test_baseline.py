"""The PPO baseline run (training/rl_baseline.py) as a user runs it: subprocess, --quick."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import assistive_arm_gym as aag
from assistive_arm_gym.commands.rl import main as baseline_main
from assistive_arm_gym.evaluation.profiles import profile_weights
from assistive_arm_gym.sim.tasks import make_run_tasks, tasks_to_json
from tests.helpers import read_csv


def test_rl_baseline_quick_run_directory(ppo_run, moea_run):
    cfg = json.loads((ppo_run / "config.json").read_text())
    assert cfg["kind"] == "rl" and cfg["status"] == "finished" and cfg["config"]["quick"] and cfg["arch"]["obs_mode"] == "joints"
    assert aag.ArmSpec.from_dict(cfg["spec"]) == aag.ArmSpec()
    rows = read_csv(ppo_run / "front.csv")
    assert list(rows[0])[:6] == ["id", "f_time", "f_distance", "f_stability", "train_success", "heldout_success"]
    assert [r["profile"] for r in rows] == ["glass_of_water", "empty_bottle", "shortest_path", "balanced"]
    for r in rows:
        assert (ppo_run / "models" / f"{r['id']}.zip").is_file()
        np.testing.assert_allclose([float(r[k]) for k in ("w_time", "w_distance", "w_stability")], profile_weights(r["profile"]))
        assert int(r["env_steps"]) == 512 and r["stopped_by"] == "timesteps"
    assert cfg["env_steps"] == sum(int(r["env_steps"]) for r in rows) == 4 * 512
    assert cfg["wall_clock_s"] > 0
    history = read_csv(ppo_run / "history.csv")
    assert {h["id"] for h in history} == {r["id"] for r in rows}
    assert all(int(h["env_steps"]) % 256 == 0 for h in history)
    # Every second rollout (--quick's curve_every) the policy is evaluated on held-out tasks.
    curve = [h for h in history if h["heldout_success"] != ""]
    assert curve and all(int(h["iteration"]) % 2 == 0 and 0 <= float(h["heldout_success"]) <= 1 for h in curve)
    assert (ppo_run / "figures" / "learning_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for r in rows:  # Wilson interval around the held-out success rate
        assert float(r["heldout_success_low"]) <= float(r["heldout_success"]) <= float(r["heldout_success_high"])
        sidecar = json.loads((ppo_run / "models" / f"{r['id']}.json").read_text())
        assert sidecar["obs_mode"] == "joints" and sidecar["obs_norm"] is not None
    assert cfg["reach"] == {**cfg["reach"], "distance": 1.0, "success_bonus": 1.0, "lagrangian": False}
    assert any((ppo_run / "tensorboard").rglob("events.out.tfevents.*"))
    # Tasks are drawn as the MOEA draws them: same seed and counts, same tasks.
    tasks = json.loads((ppo_run / "tasks.json").read_text())
    assert (len(tasks["train"]), len(tasks["heldout"])) == (3, 20)
    assert tasks == {k: tasks_to_json(v) for k, v in zip(("train", "heldout"), make_run_tasks(0, 3, 20))}
    moea_tasks = json.loads((moea_run / "tasks.json").read_text())
    moea_seed = json.loads((moea_run / "config.json").read_text())["config"]["seed"]
    train, heldout = make_run_tasks(moea_seed, len(moea_tasks["train"]), len(moea_tasks["heldout"]))
    assert {k: moea_tasks[k] for k in ("train", "heldout")} == {"train": tasks_to_json(train), "heldout": tasks_to_json(heldout)}


def test_rl_baseline_refuses_to_overwrite(ppo_run, capsys):
    before = (ppo_run / "front.csv").read_text()
    assert baseline_main(["--quick", "--out", str(ppo_run)]) == 2
    assert "already holds a finished run" in capsys.readouterr().err
    assert (ppo_run / "front.csv").read_text() == before


def test_rl_baseline_dummy_vec_and_match(ppo_matched, moea_run):
    out = ppo_matched
    cfg = json.loads((out / "config.json").read_text())
    moea_cfg = json.loads((moea_run / "config.json").read_text())
    assert cfg["config"]["vec"] == "dummy" and cfg["budget_s"] == pytest.approx(moea_cfg["wall_clock_s"])
    rows = read_csv(out / "front.csv")
    assert [r["profile"] for r in rows] == ["balanced", "empty_bottle"] and {r["obs_mode"] for r in rows} == {"joints"}
    moea_tasks = json.loads((moea_run / "tasks.json").read_text())  # its train and held-out tasks (RL validates on none)
    assert json.loads((out / "tasks.json").read_text()) == {k: moea_tasks[k] for k in ("train", "heldout")}
    assert not (out / "tensorboard").exists() and cfg["tensorboard"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--profiles", "full_bucket"], "unknown task profile"),
        (["--obs-mode", "pixels"], "observation mode"),
        (["--vec", "subproc"], "--vec must be one of"),
        (["--stability", "wobbly"], "--stability must be one of"),
        (["--budget-minutes", "-1"], "--budget-minutes"),
    ],
)
def test_rl_baseline_rejects_bad_input(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.setenv("COLUMNS", "200")  # tyro wraps its error box to the terminal width
    try:
        code = baseline_main(["--quick", "--out", str(tmp_path / "x"), *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_capql_without_the_morl_extra_says_how_to_install(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "morl_baselines", None)  # as if the [morl] extra were not installed
    out = tmp_path / "capql"
    assert baseline_main(["--algo", "capql", "--quick", "--out", str(out), "--no-progress"]) == 2
    assert "pip install -e '.[morl]'" in capsys.readouterr().err
    assert not out.exists()


def test_match_takes_the_moea_runs_modes_unless_flags_say_otherwise(moea_run):
    from assistive_arm_gym.rl.config import matched_modes, parse_baseline_config

    moea_cfg = json.loads((moea_run / "config.json").read_text())
    modes = {"obs_mode": moea_cfg["arch"]["obs_mode"], "action_mode": moea_cfg["arch"]["action_mode"]}
    assert matched_modes(str(moea_run)) == {**modes, "stability": moea_cfg["objective"]["stability"]}
    cfg = parse_baseline_config(["--quick", "--match", str(moea_run)])
    assert (cfg.obs_mode, cfg.action_mode) == (modes["obs_mode"], modes["action_mode"]) != ("joints", "joint")
    cfg = parse_baseline_config(["--quick", "--match", str(moea_run), "--obs-mode", "joints"])
    assert cfg.obs_mode == "joints"  # a flag wins
    assert matched_modes("/no/such/run") == {}


def test_rl_baseline_trains_and_replays_in_the_primitives_action_mode(tmp_path):
    """--action-mode minimum_jerk: PPO chooses the gentle preset's primitive; its models replay in that mode."""
    from assistive_arm_gym.evaluation.evaluator import evaluate_policies
    from assistive_arm_gym.loading.run import load_run

    out = tmp_path / "ppo_mj"
    argv = ["--quick", "--out", str(out), "--profiles", "balanced", "--action-mode", "minimum_jerk", "--no-progress"]
    assert baseline_main([*argv, "--no-tensorboard"]) == 0
    rows = read_csv(out / "front.csv")
    assert [r["action_mode"] for r in rows] == ["minimum_jerk"]
    assert json.loads((out / "models" / "balanced_s0.json").read_text())["action_mode"] == "minimum_jerk"
    assert json.loads((out / "config.json").read_text())["arch"]["action_mode"] == "minimum_jerk"
    run = load_run(out)
    (policy,) = run.policies
    assert policy.action_mode == "minimum_jerk"
    ev = evaluate_policies([policy], run.train_tasks, run.spec, run.objective)
    np.testing.assert_allclose(ev.objectives[0], [float(rows[0][k]) for k in ("f_time", "f_distance", "f_stability")], rtol=1e-9)
    # the same network read as joint increments moves another way: the mode is part of the policy
    as_joint = evaluate_policies([dataclasses.replace(policy, action_mode="joint")], run.train_tasks, run.spec, run.objective)
    assert not np.allclose(as_joint.objectives[0], ev.objectives[0])
