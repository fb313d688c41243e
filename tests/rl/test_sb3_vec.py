"""The SB3 VecEnv over the batched core: SB3's checks, equality with DummyVecEnv, seeds, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecEnv

import assistive_arm_gym as aag
from assistive_arm_gym.rl.ppo import make_vec_env
from assistive_arm_gym.rl.sb3_vec import ReachVecEnv
from assistive_arm_gym.wrappers import scalarize
from tests.helpers import ik_policy_for, mixed_actions

WEIGHTS = (0.1, 0.2, 0.7)

torch.set_num_threads(1)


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
    dummy = DummyVecEnv(
        [
            lambda: scalarize(gym.make("AssistiveArmReach-v0", obs_mode=obs_mode, disable_env_checker=True), WEIGHTS)
            for _ in range(n)
        ]
    )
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
    np.testing.assert_allclose(a._batch.lanes.goal.T, np.tile(task.goal, (3, 1)))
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
        make_vec_env("subproc", 2, WEIGHTS)


@pytest.mark.parametrize("reach", [aag.wrappers.ReachCost(), aag.wrappers.ReachCost(terminal=2.0, progress=0.5, gamma=0.9)])
def test_reach_cost_is_the_same_batched_and_as_a_gymnasium_wrapper(reach):
    from assistive_arm_gym.wrappers import ReachShaping

    n = 4
    batched = ReachVecEnv(n, WEIGHTS, obs_mode="joints", reach=reach)
    plain = ReachVecEnv(n, WEIGHTS, obs_mode="joints")
    dummy = DummyVecEnv(
        [
            lambda: ReachShaping(
                scalarize(gym.make("AssistiveArmReach-v0", obs_mode="joints", disable_env_checker=True), WEIGHTS), reach
            )
            for _ in range(n)
        ]
    )
    for env in (batched, plain, dummy):
        env.seed(3)
    ob, _, od = batched.reset(), plain.reset(), dummy.reset()
    policy, rng = ik_policy_for(aag.ArmSpec()), np.random.default_rng(2)
    dist = np.array([i["distance"] for i in batched.reset_infos])
    reached = truncated = 0
    for _ in range(420):
        act = mixed_actions(ob, rng, policy)
        ob, rb, db, ib = batched.step(act)
        _, rp, _, _ = plain.step(act)
        od, rd, _, _ = dummy.step(act)
        np.testing.assert_array_equal(ob, od)
        np.testing.assert_allclose(rb, rd, rtol=1e-6, atol=1e-6)
        after = np.array([i["distance"] for i in ib])
        won = np.array([i["is_success"] for i in ib])
        tr = np.array([i["TimeLimit.truncated"] for i in ib])
        expected = -(reach.distance * after + reach.terminal * after * tr) + reach.success_bonus * won
        expected += reach.progress * (reach.gamma * np.where(won, 0.0, -after) + dist)
        np.testing.assert_allclose(rb - rp, expected, rtol=1e-5, atol=1e-5)  # float32 rewards
        reached += won.sum()
        truncated += tr.sum()
        # after a reset the next step's "before" is the new episode's start distance
        dist = np.where(db, [batched.reset_infos[i]["distance"] for i in range(n)], after)
    assert reached > 0 and truncated > 0


def test_reach_cost_lagrangian_update_and_validation():
    from assistive_arm_gym.wrappers import ReachCost

    cost = ReachCost(lagrangian=True, target_failure=0.05, lagrange_lr=2.0, lagrange_max=3.0)
    assert cost.update(1.0, 0.55) == pytest.approx(2.0)  # fails too often: the reach cost weighs more
    assert cost.update(1.0, 0.0) == pytest.approx(0.9) and cost.update(0.05, 0.0) == 0.0  # never below 0
    assert cost.update(2.9, 1.0) == 3.0 and cost.update(1.0, float("nan")) == 1.0
    assert ReachCost().update(1.0, 0.9) == 1.0  # fixed: λ stays 1
    with pytest.raises(ValueError, match="distance must be a finite number >= 0"):
        ReachCost(distance=-1.0)
    with pytest.raises(ValueError, match="gamma"):
        ReachCost(gamma=1.5)
