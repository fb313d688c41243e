"""PPO baseline and the MOEA-vs-RL comparison: the SB3 VecEnv, the policy evaluator, the
indicators, and the three scripts run as a user runs them (subprocesses, --quick)."""

from __future__ import annotations

import csv
import json
import re
import shutil
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv

import assistive_arm_gym as aag
from assistive_arm_gym import rl
from assistive_arm_gym.moea import hypervolume
from assistive_arm_gym.sb3_vec import ReachVecEnv
from assistive_arm_gym.tasks import make_run_tasks
from assistive_arm_gym.wrappers import scalarize

from conftest import ik_policy_for

ROOT = Path(__file__).resolve().parents[1]
WEIGHTS = (0.1, 0.2, 0.7)

torch.set_num_threads(1)


def run_script(name: str, *args, check: bool = True) -> subprocess.CompletedProcess:
    # A wide terminal, so tyro does not wrap the error messages the tests look for.
    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.run([sys.executable, str(ROOT / name), *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"{name} exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    return proc


def script_module(name: str):
    """Import ``training/<name>.py`` to call its ``main`` in-process (for quick error-path checks)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / "training" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def mixed_actions(obs: np.ndarray, rng: np.random.Generator, policy) -> np.ndarray:
    """Even lanes drive to the goal (terminations), odd lanes wander (truncations at 200 steps)."""
    act = rng.uniform(-1, 1, size=(len(obs), 3)).astype(np.float32)
    act[::2] = policy(obs[::2])
    return act


# ---- the SB3 VecEnv -------------------------------------------------------------------------
def test_vecenv_passes_sb3_checks():
    venv = ReachVecEnv(4, WEIGHTS, obs_mode="joints")
    try:  # SB3's own VecEnv checker, where the installed SB3 has it
        from stable_baselines3.common.vec_env_checker import check_vecenv
    except ImportError:
        check_vecenv = None
    if check_vecenv is not None:
        check_vecenv(venv, warn=True)
    assert isinstance(venv, VecEnv)
    single = scalarize(gym.make("AssistiveArmReach-v0", obs_mode="joints"), WEIGHTS)
    check_for_correct_spaces(venv, single.observation_space, single.action_space)
    checked = VecCheckNan(venv, raise_exception=True, check_inf=True)
    checked.seed(0)
    obs = checked.reset()
    assert obs.shape == (4, 12) and venv.observation_space.contains(obs[0])
    policy, rng = ik_policy_for(aag.ArmSpec()), np.random.default_rng(0)
    ended = {"terminated": 0, "truncated": 0}
    for _ in range(420):
        obs, rewards, dones, infos = checked.step(mixed_actions(obs, rng, policy))
        assert obs.shape == (4, 12) and rewards.shape == (4,) and rewards.dtype == np.float32
        assert dones.shape == (4,) and dones.dtype == bool and isinstance(infos, list) and len(infos) == 4
        for done, info in zip(dones, infos):
            assert isinstance(info["TimeLimit.truncated"], bool)
            assert ("terminal_observation" in info) == bool(done)
            if done:
                assert venv.observation_space.contains(info["terminal_observation"])
                ended["truncated" if info["TimeLimit.truncated"] else "terminated"] += 1
                assert info["TimeLimit.truncated"] != info["is_success"]
    assert ended["terminated"] > 0 and ended["truncated"] > 0, ended
    # SB3 takes it as is.
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, n_epochs=1, device="cpu")
    model.learn(64)
    assert model.num_timesteps == 64


@pytest.mark.parametrize("obs_mode", ["paper", "joints"])
def test_batched_vecenv_equals_dummy_vecenv(obs_mode):
    n = 6
    batched = ReachVecEnv(n, WEIGHTS, obs_mode=obs_mode)
    # (the passive checker only warns that the unwrapped env's reward is a vector, as it is by design)
    dummy = DummyVecEnv([lambda: scalarize(gym.make("AssistiveArmReach-v0", obs_mode=obs_mode, disable_env_checker=True), WEIGHTS)
                         for _ in range(n)])
    batched.seed(11)
    dummy.seed(11)
    ob, od = batched.reset(), dummy.reset()
    np.testing.assert_array_equal(ob, od)
    # The IK policy needs joint observations: in "paper" mode a "joints" twin (same seed, same actions) gives them.
    joints = ReachVecEnv(n, WEIGHTS, obs_mode="joints") if obs_mode == "paper" else None
    if joints is not None:
        joints.seed(11)
        oj = joints.reset()
    policy, rng = ik_policy_for(aag.ArmSpec()), np.random.default_rng(1)
    n_done = n_term = 0
    for _ in range(430):
        act = mixed_actions(oj if joints is not None else ob, rng, policy)
        ob, rb, db, ib = batched.step(act)
        od, rd, dd, idd = dummy.step(act)
        if joints is not None:
            oj, *_ = joints.step(act)
        np.testing.assert_array_equal(ob, od)
        np.testing.assert_array_equal(rb, rd)  # bit for bit: same float32 dot as LinearReward
        np.testing.assert_array_equal(db, dd)
        for x, y in zip(ib, idd):
            assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"] and x["is_success"] == y["is_success"]
            np.testing.assert_allclose(x["objectives"], y["objectives"], rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(x["vector_reward"], y["vector_reward"])
            assert ("terminal_observation" in x) == ("terminal_observation" in y)
            if "terminal_observation" in y:
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
                n_done += 1
                n_term += bool(y["is_success"])
    assert n_term > 0 and n_done > n_term, (n_done, n_term)


def test_vecenv_seeds_options_and_bad_input():
    a, b, c = (ReachVecEnv(3, WEIGHTS) for _ in range(3))
    a.seed(5), b.seed(5), c.seed(6)
    oa, ob, oc = a.reset(), b.reset(), c.reset()
    np.testing.assert_array_equal(oa, ob)
    assert not np.allclose(oa, oc)
    task = aag.paper_task("P1")
    a.set_options({"task": task})
    a.reset()
    np.testing.assert_allclose(a._lanes.goal.T, np.tile(task.goal, (3, 1)))
    assert a.get_attr("obs_mode") == ["paper"] * 3 and a.env_is_wrapped(gym.Wrapper) == [False] * 3

    with pytest.raises(ValueError, match="num_envs"):
        ReachVecEnv(0, WEIGHTS)
    with pytest.raises(ValueError, match="weights"):
        ReachVecEnv(2, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="observation mode"):
        ReachVecEnv(2, WEIGHTS, obs_mode="pixels")
    with pytest.raises(RuntimeError, match="reset"):
        ReachVecEnv(2, WEIGHTS).step(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        a.step(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        a.step(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="for all lanes"):
        a.set_attr("obs_mode", "joints", indices=[0])
    with pytest.raises(NotImplementedError, match="DummyVecEnv"):
        a.env_method("render")
    with pytest.raises(ValueError, match="vec env kind"):
        rl.make_vec_env("subproc", 2, WEIGHTS)


# ---- evaluating policies on tasks -----------------------------------------------------------
def test_evaluate_policies_equals_population_evaluator(moea_run):
    tasks = aag.sample_tasks(np.random.default_rng(2), 6) + [aag.paper_task("P1")]
    evolved = [aag.load_controller(p) for p in sorted((moea_run / "controllers").glob("*.safetensors"))]
    arch = evolved[0].arch
    flat = np.vstack([n.get_flat() for n in evolved] + [np.random.default_rng(3).normal(0, 1.5, size=(3, arch.n_params))])
    nets = [aag.FFNN.from_flat(w, arch) for w in flat]
    mine = rl.evaluate_policies([rl.ffnn_policy(n, f"n{i}") for i, n in enumerate(nets)], tasks)
    ref = aag.evaluate_population(flat, tasks, arch, dtype=np.float64)
    np.testing.assert_allclose(mine.per_task, ref.per_task, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(mine.success, ref.success)
    np.testing.assert_allclose(mine.constraint, ref.constraint, atol=1e-12)
    assert mine.steps == int(ref.per_task[..., 0].sum())  # steps of running lanes: Σ f_time
    assert ref.success.any() and not ref.success.all()


def test_evaluate_policies_equals_gymnasium_rollouts():
    spec = aag.ArmSpec()
    tasks = aag.sample_tasks(np.random.default_rng(4), 3)
    venv = ReachVecEnv(2, WEIGHTS, obs_mode="joints")
    model = PPO("MlpPolicy", venv, seed=0, device="cpu")
    ik = ik_policy_for(spec)
    policies = [rl.sb3_policy(model, "ppo", "joints"), rl.Policy("ik", "joints", ik)]
    ev = rl.evaluate_policies(policies, tasks, spec)
    assert ev.success[1].all() and not ev.success[0].any()
    # The float32 MLP rounds a batch of observations a little differently from one at a time,
    # so the PPO policy agrees to float32 precision; the float64 IK policy exactly.
    for p, (act, rtol) in enumerate([(lambda o: model.predict(o, deterministic=True)[0], 1e-5), (ik, 1e-12)]):
        for k, task in enumerate(tasks):
            env = gym.make("AssistiveArmReach-v0", obs_mode="joints", disable_env_checker=True)
            obs, _ = env.reset(options={"task": task})
            total, done = np.zeros(3), False
            while not done:
                obs, r, term, trunc, info = env.step(np.asarray(act(obs[None]))[0])
                total += r
                done = term or trunc
            np.testing.assert_allclose(-total, ev.per_task[p, k], rtol=1e-5, atol=1e-6)  # float32 rewards
            np.testing.assert_allclose(info["objectives"], ev.per_task[p, k], rtol=rtol, atol=rtol)
            assert info["is_success"] == ev.success[p, k]
    with pytest.raises(ValueError, match="obs_mode"):
        rl.sb3_policy(model, "ppo", "paper")
    with pytest.raises(ValueError, match="actions of shape"):
        rl.evaluate_policies([rl.Policy("bad", "paper", lambda o: np.zeros((1, 3)))], tasks)


def test_load_ppo_policy_reads_weights_only(tmp_path):
    venv = ReachVecEnv(2, WEIGHTS)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=1, device="cpu")
    model.learn(32)
    path = tmp_path / "m.zip"
    model.save(path)
    # Damage the pickled part of the zip: PPO.load would need it, the safe loader never reads it.
    broken = tmp_path / "broken.zip"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.namelist():
            dst.writestr(item, "{not json" if item == "data" else src.read(item))
    policy = rl.load_ppo_policy(broken, "paper")
    obs = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="weights do not fit"):
        rl.load_ppo_policy(path, "joints")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable SB3 model zip"):
        rl.load_ppo_policy(tmp_path / "junk.zip", "paper")
    with pytest.raises(ValueError, match="no such"):
        rl.load_ppo_policy(tmp_path / "missing.zip", "paper")


def test_train_ppo_stops_on_steps_or_budget():
    w = rl.profile_weights("balanced")
    res = rl.train_ppo(w, 96, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "timesteps" and res.env_steps == 128  # two rollouts of 4 x 16
    assert [h["env_steps"] for h in res.history] == [64, 128]
    res = rl.train_ppo(w, 10**7, budget_s=0.5, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "budget" and res.env_steps < 10**7
    with pytest.raises(ValueError, match="ppo_kwargs may not set 'n_steps'"):
        rl.train_ppo(w, 10, ppo_kwargs={"n_steps": 4})
    with pytest.raises(ValueError, match="budget_s"):
        rl.train_ppo(w, 10, budget_s=0)
    with pytest.raises(ValueError, match="unknown task profile"):
        rl.profile_weights("full_bucket")


# ---- indicators -----------------------------------------------------------------------------
def test_hypervolume_asf_and_expected_utility():
    scale, ref = np.ones(3), np.ones(3)
    assert hypervolume([[0.5, 0.5, 0.5]], scale, ref) == pytest.approx(0.125)
    assert hypervolume([[0.5, 0.5, 0.5], [1.5, 0.0, 0.0]], scale, ref) == pytest.approx(0.125)
    assert hypervolume(np.zeros((0, 3)), scale, ref) == 0.0
    assert hypervolume([[100.0, 0.5, 1.0]], [200.0, 1.0, 2.0], ref) == pytest.approx(0.125)
    F = np.array([[10.0, 0.10, 1.0], [100.0, 0.01, 1.0], [100.0, 0.10, 0.1]])  # fast / straight / smooth
    scales = rl.OBJECTIVE_SCALES
    assert [rl.asf_pick(F, w, scales) for w in ([1, 0, 0], [0, 1, 0], [0, 0, 1])] == [0, 1, 2]
    assert rl.asf_pick(F, [0.8, 0.1, 0.1], scales) == 0
    W = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    u = rl.linear_utility(F, W, scales)
    np.testing.assert_allclose(u[:, 0], [-0.1, -1.0])
    assert rl.expected_utility(F, F, W, scales) == pytest.approx((-0.1 + -0.1) / 2)
    # Choosing on other numbers than those scored: the user picks policy 0 for time, but it scores 0.5 there.
    scored = F.copy()
    scored[0, 0] = 50.0
    assert rl.expected_utility(F, scored, W, scales) == pytest.approx((-0.5 + -0.1) / 2)
    assert len(rl.weight_spread(12)) == 91 and np.allclose(rl.weight_spread(4).sum(axis=1), 1)
    with pytest.raises(ValueError, match="shape"):
        hypervolume([[1.0, 2.0]], scale, ref)
    with pytest.raises(ValueError, match="weights"):
        rl.asf_pick(F, [-1, 1, 1])


def test_budget_verdict():
    assert rl.budget_verdict(600.0, 590.0, 600.0)[0] is True
    assert "as intended" in rl.budget_verdict(600.0, 590.0, 600.0)[1]
    ok, text = rl.budget_verdict(30.0, 31.0, 600.0)
    assert ok and "not the intended" in text
    ok, text = rl.budget_verdict(30.0, 600.0, 600.0)
    assert not ok and text.startswith("NOT an equal-budget comparison")
    assert rl.budget_verdict(None, 600.0, 600.0)[0] is False


# ---- the scripts ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def moea_run(quick_moea_run):
    return quick_moea_run  # a real --quick MOEA run, shared (conftest.py)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ppo"
    proc = run_script("training/rl_baseline.py", "--quick", "--out", out, "--seed", 0, "--no-progress")
    assert "run written" in proc.stdout
    return out


def test_rl_baseline_quick_run_directory(ppo_run, moea_run):
    cfg = json.loads((ppo_run / "config.json").read_text())
    assert cfg["status"] == "finished" and cfg["config"]["quick"] and cfg["arch"]["obs_mode"] == "paper"
    assert aag.ArmSpec.from_dict(cfg["spec"]) == aag.ArmSpec()
    rows = read_csv(ppo_run / "front.csv")
    assert list(rows[0])[:6] == ["id", "f_time", "f_distance", "f_stability", "train_success", "heldout_success"]
    assert [r["profile"] for r in rows] == ["glass_of_water", "empty_bottle", "shortest_path", "balanced"]
    for r in rows:
        assert (ppo_run / "models" / f"{r['id']}.zip").is_file()
        np.testing.assert_allclose([float(r[k]) for k in ("w_time", "w_distance", "w_stability")], rl.profile_weights(r["profile"]))
        assert int(r["env_steps"]) == 512 and r["stopped_by"] == "timesteps"
    assert cfg["env_steps"] == sum(int(r["env_steps"]) for r in rows) == 4 * 512
    assert cfg["wall_clock_s"] > 0
    history = read_csv(ppo_run / "history.csv")
    assert {h["id"] for h in history} == {r["id"] for r in rows}
    assert all(int(h["env_steps"]) % 256 == 0 for h in history)
    assert any((ppo_run / "tensorboard").rglob("events.out.tfevents.*"))
    # Tasks are drawn as the MOEA draws them: same seed and counts, same tasks.
    tasks = json.loads((ppo_run / "tasks.json").read_text())
    assert (len(tasks["train"]), len(tasks["heldout"])) == (3, 20)
    assert tasks == {k: aag.tasks.tasks_to_json(v) for k, v in zip(("train", "heldout"), make_run_tasks(0, 3, 20))}
    moea_tasks = json.loads((moea_run / "tasks.json").read_text())
    moea_seed = json.loads((moea_run / "config.json").read_text())["config"]["seed"]
    train, heldout = make_run_tasks(moea_seed, len(moea_tasks["train"]), len(moea_tasks["heldout"]))
    assert moea_tasks == {"train": aag.tasks.tasks_to_json(train), "heldout": aag.tasks.tasks_to_json(heldout)}



def test_rl_baseline_refuses_to_overwrite(ppo_run, capsys):
    before = (ppo_run / "front.csv").read_text()
    assert script_module("rl_baseline").main(["--quick", "--out", str(ppo_run)]) == 2
    assert "already holds a finished run" in capsys.readouterr().err
    assert (ppo_run / "front.csv").read_text() == before


@pytest.fixture(scope="module")
def ppo_matched(tmp_path_factory, moea_run):
    """A PPO run on DummyVecEnv with the MOEA run's tasks and wall clock (--match)."""
    out = tmp_path_factory.mktemp("runs") / "ppo_dummy"
    run_script("training/rl_baseline.py", "--quick", "--out", out, "--vec", "dummy", "--profiles", "balanced", "empty_bottle",
               "--obs-mode", "joints", "--match", moea_run, "--no-progress", "--no-tensorboard")
    return out


def test_rl_baseline_dummy_vec_and_match(ppo_matched, moea_run):
    out = ppo_matched
    cfg = json.loads((out / "config.json").read_text())
    moea_cfg = json.loads((moea_run / "config.json").read_text())
    assert cfg["config"]["vec"] == "dummy" and cfg["budget_s"] == pytest.approx(moea_cfg["wall_clock_s"])
    rows = read_csv(out / "front.csv")
    assert [r["profile"] for r in rows] == ["balanced", "empty_bottle"] and {r["obs_mode"] for r in rows} == {"joints"}
    assert json.loads((out / "tasks.json").read_text()) == json.loads((moea_run / "tasks.json").read_text())
    assert not (out / "tensorboard").exists() and cfg["tensorboard"] is None


@pytest.mark.parametrize("argv, message", [
    (["--profiles", "full_bucket"], "unknown task profile"),
    (["--obs-mode", "pixels"], "observation mode"),
    (["--vec", "subproc"], "--vec must be one of"),
    (["--budget-minutes", "-1"], "--budget-minutes"),
])
def test_rl_baseline_rejects_bad_input(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.setenv("COLUMNS", "200")  # tyro wraps its error box to the terminal width
    try:
        code = script_module("rl_baseline").main(["--quick", "--out", str(tmp_path / "x"), *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_compare_quick(moea_run, ppo_run, tmp_path):
    out = tmp_path / "cmp"
    proc = run_script("training/compare.py", moea_run, ppo_run, "--quick", "--out", out)
    assert "comparison.md written" in proc.stdout
    md = (out / "comparison.md").read_text()
    for section in ("## Budgets", "## Indicators (held-out tasks)", "## Policies (held-out tasks)", "pareto.png"):
        assert section in md
    # The verdict on the budgets is said plainly. Which one depends on the two quick runs' wall
    # clocks (both a few seconds, so either may come out): the report must state exactly the
    # verdict for the times the runs recorded.
    walls = [json.loads((r / "config.json").read_text())["wall_clock_s"] for r in (moea_run, ppo_run)]
    equal, verdict = rl.budget_verdict(*walls, 10 * 60.0)
    assert verdict in md
    assert equal == (abs(walls[0] - walls[1]) <= 0.1 * max(walls))
    assert "MOEA, ASF picks at the PPO weights" in md and "HV" in md and "EU" in md
    for png in ("pareto.png", "success.png"):
        assert (out / "figures" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = read_csv(out / "comparison.csv")
    n_moea, n_ppo = len(read_csv(moea_run / "front.csv")), len(read_csv(ppo_run / "front.csv"))
    assert len(rows) == n_moea + n_ppo and sum(r["side"] == "ppo" for r in rows) == n_ppo
    assert sum(bool(r["asf_pick_for"]) for r in rows) >= 1
    # The same evaluator reproduces the MOEA's own numbers; the PPO run drew other training tasks and says so.
    errors = [float(x) for x in re.findall(r"reproduces .*? to a relative (\d\.\de[+-]\d+)", md)]
    assert len(errors) == 1 and errors[0] < 1e-9, errors
    assert "other training tasks" in md


def test_compare_matched_runs_reproduce_both_fronts(moea_run, ppo_matched, tmp_path):
    cmp = rl.compare_runs(moea_run, ppo_matched, max_heldout=5, n_partitions=3)
    errors = [float(x) for x in re.findall(r"reproduces .*? to a relative (\d\.\de[+-]\d+)", " ".join(cmp.notes))]
    assert len(errors) == 2 and max(errors) < 1e-9, cmp.notes
    assert cmp.heldout.success.shape == (len(cmp.moea.policies) + 2, 5)
    assert set(cmp.indicators) == {"moea_front", "moea_asf", "ppo"}
    assert cmp.indicators["moea_asf"]["size"] <= 2 and cmp.indicators["moea_front"]["feasible"] == len(cmp.moea.policies)
    md = rl.write_comparison(cmp, tmp_path / "c")
    assert "PPO (all policies) | 2 |" in md.read_text()


def test_compare_refuses_runs_that_do_not_compare(moea_run, ppo_run, tmp_path, capsys):
    other = tmp_path / "ppo_other_arm"
    shutil.copytree(ppo_run, other)
    cfg = json.loads((other / "config.json").read_text())
    cfg["spec"]["dt"] = 0.1
    (other / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="different arms"):
        rl.compare_runs(moea_run, other)
    with pytest.raises(ValueError, match="not a finished PPO run directory"):
        rl.compare_runs(moea_run, tmp_path / "nowhere")
    assert script_module("compare").main([str(moea_run), str(tmp_path / "nowhere")]) == 2
    assert "missing config.json" in capsys.readouterr().err
