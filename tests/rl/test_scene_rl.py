"""The RL baseline in a scene: its tasks are collision-free, its envs and evaluations run among the boxes, the
boxes go into config.json, and a --match run of another scene is refused."""

from __future__ import annotations

import json

import numpy as np

from assistive_arm_gym.commands.rl import main as baseline_main
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.loading.run import load_run
from assistive_arm_gym.rundir.contents import read_tasks
from assistive_arm_gym.sim.scene import Scene, clearance
from tests.helpers import ROOT, read_csv

TABLE = ROOT / "examples" / "scenes" / "table.toml"


def test_ppo_in_a_scene_trains_and_is_judged_among_the_boxes(tmp_path):
    out = tmp_path / "ppo_table"
    argv = ["--quick", "--scene", str(TABLE), "--profiles", "balanced", "--out", str(out), "--no-progress"]
    assert baseline_main(argv) == 0
    scene = Scene.from_file(TABLE)
    config = json.loads((out / "config.json").read_text())
    assert Scene.from_dict(config["scene"]) == scene
    run = load_run(out)
    assert run.scene == scene
    train, heldout = read_tasks(out)
    for tasks in (train, heldout):
        assert (clearance(np.array([t.start_q for t in tasks]).T, run.spec, scene) > 0).all()
    # the recorded held-out success is the one in the scene (a collision fails a task)
    ev = evaluate_policies(run.policies, heldout, run.spec, run.objective, scene=scene)
    rows = read_csv(out / "front.csv")
    np.testing.assert_allclose([float(r["heldout_success"]) for r in rows], ev.success_rate, atol=1e-6)


def test_match_with_another_scene_is_refused(moea_run, tmp_path, capsys):
    out = tmp_path / "ppo"
    assert baseline_main(["--quick", "--match", str(moea_run), "--scene", str(TABLE), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "trained in free space" in err and "'table'" in err
    assert not out.exists()
