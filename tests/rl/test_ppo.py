"""PPO training, its budget, and loading a PPO zip without unpickling it."""

from __future__ import annotations

import zipfile

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from assistive_arm_gym.profiles import profile_weights
from assistive_arm_gym.rl import load_ppo_policy, train_ppo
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


def test_train_ppo_stops_on_steps_or_budget():
    w = profile_weights("balanced")
    res = train_ppo(w, 96, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "timesteps" and res.env_steps == 128  # two rollouts of 4 x 16
    assert [h["env_steps"] for h in res.history] == [64, 128]
    res = train_ppo(w, 10**7, budget_s=0.5, n_envs=4, n_steps=16, seed=0, ppo_kwargs={"batch_size": 32, "n_epochs": 1})
    assert res.stopped_by == "budget" and res.env_steps < 10**7
    with pytest.raises(ValueError, match="ppo_kwargs may not set 'n_steps'"):
        train_ppo(w, 10, ppo_kwargs={"n_steps": 4})
    with pytest.raises(ValueError, match="budget_s"):
        train_ppo(w, 10, budget_s=0)
    with pytest.raises(ValueError, match="unknown task profile"):
        profile_weights("full_bucket")
