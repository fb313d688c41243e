"""The multi-objective RL peer: morl-baselines' CAPQL through training/rl_baseline.py --algo capql ([morl] extra)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from assistive_arm_gym.sim.objectives import OBJECTIVE_NAMES, ObjectiveConfig

pytest.importorskip("morl_baselines", reason="the [morl] extra is not installed")

from assistive_arm_gym.commands.rl import main as baseline_main
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.profiles import profile_weights
from assistive_arm_gym.loading.rl_models import load_capql_policy, load_rl_policy
from assistive_arm_gym.loading.run import load_run
from assistive_arm_gym.report.compare import compare_runs
from assistive_arm_gym.report.compare_files import write_comparison
from assistive_arm_gym.rl.capql import make_capql_env
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.objectives import OBJECTIVE_SCALES
from assistive_arm_gym.sim.tasks import make_run_tasks
from assistive_arm_gym.wrappers import ReachCost, reach_reward
from tests.helpers import read_csv, run_script


@pytest.fixture(scope="module")
def capql_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "capql"
    proc = run_script("training/rl_baseline.py", "--algo", "capql", "--quick", "--out", out, "--weight-set", 1, "--no-progress")
    assert "CAPQL policies" in proc.stdout
    return out


def test_capql_env_adds_the_ppo_reach_cost_to_every_component():
    cost = ReachCost()
    env = make_capql_env("joints", "paper", cost)
    plain = gym.make("AssistiveArmReach-v0", obs_mode="joints")
    obs, info = env.reset(seed=3)
    obs2, _ = plain.reset(seed=3)
    np.testing.assert_array_equal(obs, obs2)
    d = info["distance"]
    for _ in range(5):
        a = np.array([0.3, -0.2, 0.1])
        _, r, term, trunc, info = env.step(a)
        _, r2, *_ = plain.step(a)
        extra = reach_reward(cost, d, info["distance"], term, trunc and not term)
        d = info["distance"]
        np.testing.assert_allclose(r, np.asarray(r2) / OBJECTIVE_SCALES + extra, rtol=1e-6)
        # weights summing to 1 see the PPO profile's scalar reward, the reach cost once
        w = profile_weights("glass_of_water")
        np.testing.assert_allclose(w @ r, w @ (np.asarray(r2) / OBJECTIVE_SCALES) + extra, rtol=1e-5)


def test_capql_run_directory_and_policies(capql_run):
    cfg = json.loads((capql_run / "config.json").read_text())
    assert cfg["kind"] == "rl" and cfg["algo"] == "capql" and cfg["algo_name"] == "CAPQL" and "morl_baselines" in cfg["versions"]
    rows = read_csv(capql_run / "front.csv")
    # one network per seed, read out at the 4 profiles and the 3 weight vectors of --weight-set 1
    assert [r["profile"] for r in rows] == [
        "glass_of_water",
        "empty_bottle",
        "shortest_path",
        "balanced",
        "w0_0_1",
        "w0_1_0",
        "w1_0_0",
    ]
    assert len(cfg["runs"]) == 1 and cfg["env_steps"] == 512
    history = read_csv(capql_run / "history.csv")
    assert [int(h["env_steps"]) for h in history] == [256, 512]
    assert history[-1]["heldout_success"] != ""  # learning-curve point every --curve-every chunks
    spec = ArmSpec()
    _, heldout = make_run_tasks(0, 3, 20)
    policies = [load_rl_policy(capql_run / "models" / f"{r['id']}.safetensors", spec=spec, name=r["id"]) for r in rows]
    ev = evaluate_policies(policies, heldout, spec, ObjectiveConfig())
    for i, r in enumerate(rows):  # the stored policies reproduce the reported held-out objectives
        np.testing.assert_allclose(ev.objectives[i], [float(r[f"heldout_{k}"]) for k in OBJECTIVE_NAMES], rtol=1e-9)
    # the read-outs are one network at different preferences: different actions
    obs = np.random.default_rng(0).normal(size=(8, core.obs_dim("joints")))
    assert not np.allclose(policies[0].act(obs), policies[2].act(obs))
    assert load_run(capql_run, "rl").policies[0].name == rows[0]["id"]


def test_capql_compares_with_a_moea_run(capql_run, moea_run, tmp_path):
    cmp = compare_runs(moea_run, capql_run, max_heldout=10, n_partitions=3)
    assert cmp.rl == "CAPQL" and cmp.indicators["ppo"]["set"] == "CAPQL (all policies)"
    md = write_comparison(cmp, tmp_path).read_text()
    assert md.startswith("# MOEA vs CAPQL") and "| CAPQL |" in md


def test_capql_bad_input(capql_run, tmp_path, capsys):
    assert baseline_main(["--algo", "sac", "--quick", "--out", str(tmp_path / "x")]) == 2
    assert "--algo must be one of" in capsys.readouterr().err
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a CAPQL model"):
        load_capql_policy(bad)
    with pytest.raises(ValueError, match="no such CAPQL model"):
        load_capql_policy(tmp_path / "missing.safetensors")
