"""PPO training, its budget, and loading a PPO zip without unpickling it."""

from __future__ import annotations

import tempfile
import zipfile

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from assistive_arm_gym.evaluation.profiles import profile_weights
from assistive_arm_gym.loading.rl_models import load_ppo_policy
from assistive_arm_gym.rl.ppo import train_ppo
from assistive_arm_gym.rl.sb3_vec import ReachVecEnv

WEIGHTS = (0.1, 0.2, 0.7)

torch.set_num_threads(1)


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
    policy = load_ppo_policy(broken)
    assert policy.obs_mode == "paper" and policy.name == "broken"  # the mode the weights' input size says
    obs = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_array_equal(policy.act(obs), model.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="weights do not fit"):
        load_ppo_policy(path, "joints")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable SB3 model zip"):
        load_ppo_policy(tmp_path / "junk.zip", "paper")
    with pytest.raises(ValueError, match="no such"):
        load_ppo_policy(tmp_path / "missing.zip", "paper")


def test_train_ppo_stops_on_steps_or_budget(tmp_path, monkeypatch):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where SB3's default logger would make SB3-<time>/
    w = profile_weights("balanced")
    res = train_ppo(w, 96, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "timesteps" and res.env_steps == 128  # two rollouts of 4 x 16
    assert not list(tmp_path.glob("SB3-*"))  # no log directory left behind without tensorboard
    assert [h["env_steps"] for h in res.history] == [64, 128]
    res = train_ppo(w, 10**7, budget_s=0.5, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "budget" and res.env_steps < 10**7
    with pytest.raises(ValueError, match="ppo_kwargs may not set 'n_steps'"):
        train_ppo(w, 10, ppo_kwargs={"n_steps": 4})
    with pytest.raises(ValueError, match="budget_s"):
        train_ppo(w, 10, budget_s=0)
    with pytest.raises(ValueError, match="unknown task profile"):
        profile_weights("full_bucket")


def test_normalised_constrained_run_saves_what_load_ppo_policy_needs(tmp_path):
    import json

    from assistive_arm_gym.rl.ppo import write_model
    from assistive_arm_gym.sim.tasks import make_run_tasks
    from assistive_arm_gym.wrappers import ReachCost

    _, heldout = make_run_tasks(0, 1, 6)
    res = train_ppo(
        profile_weights("balanced"), 256, n_envs=4, n_steps=16, seed=0,
        ppo_kwargs={"batch_size": 32, "n_epochs": 1, "gamma": 0.98, "policy_kwargs": {"log_std_init": -1.0, "net_arch": [32]}},
        env_kwargs={"obs_mode": "motion"}, reach=ReachCost(lagrangian=True), normalize=True, curve_tasks=heldout, curve_every=2,
    )  # fmt: skip
    assert res.obs_norm is not None and len(res.obs_norm.mean) == 9 and res.obs_mode == "motion"
    curve = [h for h in res.history if "heldout_success" in h]
    assert [h["env_steps"] for h in curve] == [128, 256] and all(0 <= h["heldout_success"] <= 1 for h in curve)
    assert all(np.isfinite(h["multiplier"]) for h in res.history[:4])
    path = write_model(res, tmp_path / "m.zip", {"profile": "balanced"})
    meta = json.loads((tmp_path / "m.json").read_text())
    assert meta["obs_mode"] == "motion" and meta["log_std_init"] == -1.0 and meta["profile"] == "balanced"
    policy = load_ppo_policy(path)
    assert policy.obs_mode == "motion"
    obs = np.random.default_rng(0).normal(size=(20, 9)).astype(np.float32)
    normed = np.clip((obs - np.array(res.obs_norm.mean)) / np.sqrt(np.array(res.obs_norm.var) + 1e-8), -10, 10)
    np.testing.assert_allclose(policy.act(obs), res.model.predict(normed.astype(np.float32), deterministic=True)[0], atol=1e-6)
    # ... and in gymnasium.make's env with the model's obs_mode, one raw observation at a time
    import gymnasium as gym

    env = gym.make("AssistiveArmReach-v0", obs_mode=policy.obs_mode)
    o, _ = env.reset(seed=0)
    a = policy.act(o)
    assert np.shape(a) == (3,) and env.action_space.contains(np.asarray(a, dtype=np.float32))
    np.testing.assert_allclose(a, policy.act(o[None])[0])
    env.step(a)
    meta["obs_norm"]["var"] = [-1.0] * 9
    (tmp_path / "m.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="observation statistics"):
        load_ppo_policy(path)


def test_hyperparams_file_in_rl_zoo_format(tmp_path):
    from assistive_arm_gym.rl.config import parse_baseline_config
    from assistive_arm_gym.rl.hyperparams import load_hyperparams, parse_kwargs

    hp = load_hyperparams()
    assert hp["policy"] == "MlpPolicy" and hp["normalize"] is True and hp["policy_kwargs"]["log_std_init"] == -1.0
    cfg = parse_baseline_config(["--out", str(tmp_path)])
    assert (cfg.n_envs, cfg.batch_size, cfg.gamma, cfg.obs_mode, cfg.normalize) == (32, 1024, 0.98, "joints", True)
    assert parse_baseline_config(["--gamma", "0.95"]).gamma == 0.95  # flags win over the file
    assert parse_kwargs("dict(activation_fn=nn.ReLU, net_arch=[8, 8])") == {"activation_fn": "ReLU", "net_arch": [8, 8]}
    with pytest.raises(ValueError, match="only literals"):
        parse_kwargs("dict(x=__import__('os').system('true'))")
    bad = tmp_path / "bad.yml"
    bad.write_text("AssistiveArmReach-v0:\n  n_envs: 4\n  frame_stack: 4\n")
    with pytest.raises(ValueError, match="unknown keys"):
        load_hyperparams(bad)
    with pytest.raises(ValueError, match="no 'Pendulum-v1' section"):
        load_hyperparams(bad, key="Pendulum-v1")
