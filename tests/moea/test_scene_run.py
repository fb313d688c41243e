"""Training in a scene: the tasks are collision-free, the boxes go into config.json, and no member of the
front touches the scene on a training task (a collision is infeasible)."""

from __future__ import annotations

import json
import re

import numpy as np

from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.planning import SCENE_REFERENCE_STEPS, ScenePlanner
from assistive_arm_gym.loading.run import load_run
from assistive_arm_gym.report.summary import reference_lines
from assistive_arm_gym.rundir.contents import read_tasks
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.scene import Scene, clearance
from assistive_arm_gym.sim.tasks import straight_line_collides
from tests.helpers import ROOT, run_script

TABLE = ROOT / "examples" / "scenes" / "table.toml"


def test_a_run_in_a_scene_keeps_no_colliding_controller(tmp_path):
    out = tmp_path / "table"
    run_script("training/moea_ffnn.py", "--quick", "--scene", TABLE, "--out", out, "--no-progress", "--no-figures")
    config = json.loads((out / "config.json").read_text())
    scene = Scene.from_dict(config["scene"])
    assert scene == Scene.from_file(TABLE)
    train, heldout = read_tasks(out)
    spec = ArmSpec.from_dict(config["spec"])
    for tasks in (train, heldout):
        q = np.array([t.start_q for t in tasks]).T
        assert (clearance(q, spec, scene) > 0).all()
    run = load_run(out)
    assert run.scene == scene
    hard = straight_line_collides(heldout, spec, scene)
    for pick in json.loads((out / "selected.json").read_text()).values():
        if hard.any():  # the held-out tasks a straight line cannot do, reported apart
            assert pick["heldout_line_collides"] == int(hard.sum())
            assert 0.0 <= pick["heldout_success_line_collides"] <= 1.0
        else:
            assert "heldout_line_collides" not in pick
    if run.policies:  # every member of the front reaches every training task without touching the table
        ev = evaluate_policies(run.policies, train, spec, run.objective, scene=scene)
        assert not ev.collision.any() and ev.success.all()
    # the summary names the scene, and judges the front against the collision-aware reference (OMPL)
    summary = (out / "summary.md").read_text()
    assert "Scene `table`: table, torso" in summary
    assert "## Beside the classical reference" in summary and "The classical reference is collision-aware" in summary
    names = [line.split(",")[0] for line in (out / "reference.csv").read_text().splitlines()[1:]]
    assert names == [f"rrtconnect_minjerk_{n}" for n in SCENE_REFERENCE_STEPS]
    ref = evaluate_policies(
        [ScenePlanner(steps=n, spec=spec, scene=scene, stay_on_failure=True) for n in (4,)],
        heldout,
        spec,
        run.objective,
        scene=scene,
    )
    assert not ref.collision.any()  # it goes around the boxes
    # without OMPL the collision-unaware family is said to be one
    text = (out / "reference.csv").read_text().replace("rrtconnect_minjerk_", "joint_minjerk_")
    (out / "reference.csv").write_text(text)
    selected = json.loads((out / "selected.json").read_text())
    ids = [line.split(",")[0] for line in (out / "front.csv").read_text().splitlines()[1:]]
    lines = "\n".join(reference_lines(out, ids, selected, scene="table"))
    assert "In scene `table` this reference does not see the boxes" in lines and "pip install 'ompl>=2'" in lines


def test_a_reference_that_fails_tasks_dominates_no_controller_that_reaches_more():
    from assistive_arm_gym.report.summary import reference_dominators

    R = np.array([[10.0, 0.01, 0.5], [50.0, 0.05, 2.0]])  # the first better everywhere, on the tasks it reached
    h = np.array([30.0, 0.02, 1.0])
    assert reference_dominators(h, 1.0, R, np.array([0.77, 1.0])).tolist() == []  # it failed 23 % of them
    assert reference_dominators(h, 0.7, R, np.array([0.77, 1.0])).tolist() == [0]
    assert reference_dominators(h, 1.0, R, np.array([1.0, 1.0])).tolist() == [0]


def test_a_bad_scene_file_is_refused_before_anything_is_written(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[boxes]]\nname = "flat"\ncenter = [0, 0, 0]\nsize = [1, 1, 0]\n')
    out = tmp_path / "run"
    proc = run_script("training/moea_ffnn.py", "--quick", "--scene", bad, "--out", out, check=False)
    assert proc.returncode == 2 and "at least 1 mm" in proc.stderr and str(bad) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_the_scene_preset_and_its_bench(tmp_path):
    out = tmp_path / "scene"
    run_script("training/moea_ffnn.py", "--preset", "scene", "--quick", "--out", out, "--no-progress", "--no-figures")
    config = json.loads((out / "config.json").read_text())["config"]
    assert (config["obs_mode"], config["action_mode"], config["line_collides_share"]) == ("joints_line", "checked_via", 0.5)
    _, heldout = read_tasks(out)
    spec, scene = ArmSpec(), Scene.from_file(TABLE)
    assert straight_line_collides(heldout, spec, scene).sum() == len(heldout) // 2
    bench = tmp_path / "bench"
    args = ("bench/scene.py", out, "--reference-steps", "20", "40", "--seconds", "0.5", "--out", bench)
    last = run_script(*args).stdout.strip().splitlines()[-1]
    pattern = (
        r"min_pick_success=\d\.\d{4} min_pick_success_line_collides=\d\.\d{4} max_pick_collisions=\d+ "
        r"reference_success=\d\.\d{4} reference_collisions=\d+ dominated_picks=\d+ hv_front_minus_reference=-?\d\.\d{4}"
    )
    assert re.fullmatch(pattern, last), last
    md = (bench / "scene.md").read_text()
    assert "| rrtconnect_minjerk_20 |" in md and "| rrtconnect_minjerk_40 |" in md and "| balanced |" in md
    # a pick's network alone (its via points unchecked): a success share and a collision count, not a dash
    row = next(line for line in md.splitlines() if line.startswith("| scene | balanced |"))
    assert re.search(r"\| \d+\.\d % / \d+ \|$", row), row
    # the plans are kept: a second bench of the same tasks plans nothing and finds the same figures
    assert run_script(*args).stdout.strip().splitlines()[-1] == last
