"""The simulation core and the population evaluator: objectives, frozen lanes, env replay."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from assistive_arm_gym import (
    FFNN,
    FFNNArch,
    ObjectiveConfig,
    evaluate_population,
    forward_kinematics,
    inverse_kinematics,
    paper_task,
    rollout,
    sample_tasks,
)
from assistive_arm_gym import core
from assistive_arm_gym.envs.reach_env import AssistiveArmReachEnv

ENV_ID = "AssistiveArmReach-v0"
pytestmark = pytest.mark.filterwarnings(r"ignore:.*reward returned by .step\(\). must be a float")


def _lanes(spec, n, seed=0):
    tasks = sample_tasks(np.random.default_rng(seed), n, spec)
    start_q = np.array([t.start_q for t in tasks])
    goal = np.array([t.goal for t in tasks])
    return core.Lanes.start(spec, start_q, goal), goal


def _mixed_actions(spec, goal, n_steps, seed):
    """Even lanes drive at the goal's IK solution (they terminate); odd lanes wave about."""
    rng = np.random.default_rng(seed)
    target = inverse_kinematics(goal, spec).q
    freq = rng.uniform(0.02, 0.3, size=(len(goal), 3))
    phase = rng.uniform(0, 2 * np.pi, size=(len(goal), 3))

    def action(lanes, t):
        a = np.sin(freq * t + phase) * 1.2
        a[::2] = np.clip((target[::2] - lanes.q.T[::2]) / spec.max_step, -1, 1)
        return a

    return action


def reference_objectives(hands, goal, n, cfg, dt):
    """eq. 5-7 from a hand path ``hands[0..n]`` alone, written independently of core.step."""
    p = hands[: n + 1]
    delta = np.diff(p, axis=0)                       # δ_1..δ_n
    step_len = np.linalg.norm(delta, axis=1)
    f_time = n
    f_distance = step_len.sum() - np.linalg.norm(goal - p[0]) + np.linalg.norm(goal - p[n])
    prev = np.vstack([np.zeros(3), delta[:-1]])      # δ_0 = 0: starts at rest
    accel = np.linalg.norm(delta - prev, axis=1) / dt * dt  # |a_t| dt, a_t = (δ_t - δ_{t-1}) / dt²
    speed = np.concatenate([[0.0], step_len / dt])
    dv = np.diff(speed)
    trend = np.where(dv > cfg.speed_eps, 1, np.where(dv < -cfg.speed_eps, -1, 0))
    trend = trend[trend != 0]
    n_vc = int(np.count_nonzero(trend[1:] != trend[:-1]))
    f_stability = accel.sum() / dt + cfg.w_end * speed[n] + cfg.w_vc * n_vc
    return np.array([f_time, f_distance, f_stability]), n_vc


@pytest.mark.parametrize("cfg", [ObjectiveConfig(), ObjectiveConfig(w_end=0.5, w_vc=0.1, speed_eps=0.01)],
                         ids=["default", "other_weights"])
def test_objectives_are_eq5_to_eq7(spec, cfg):
    lanes, goal = _lanes(spec, 40, seed=1)
    action = _mixed_actions(spec, goal, 200, seed=1)
    qs = [lanes.q.T.copy()]
    rewards = []
    for t in range(200):
        rewards.append(core.step(lanes, action(lanes, t), spec, cfg))
        qs.append(lanes.q.T.copy())
    hands = forward_kinematics(np.array(qs), spec)  # (T+1, N, 3)
    rewards = np.array(rewards)
    assert lanes.done[::2].all() and not lanes.done[1::2].any()
    total_vc = 0
    for i in range(len(lanes)):
        n = int(lanes.steps[i])
        expected, n_vc = reference_objectives(hands[:, i], goal[i], n, cfg, spec.dt)
        total_vc += n_vc
        np.testing.assert_allclose(lanes.objectives[:, i], expected, rtol=1e-9, atol=1e-12, err_msg=f"lane {i}")
        np.testing.assert_allclose(-rewards[:, :, i].sum(axis=0), lanes.objectives[:, i], rtol=1e-12, atol=1e-12)
        assert np.all(rewards[n:, :, i] == 0)  # nothing after the end
    assert total_vc > 50  # the waving lanes do change speed, so n_vc is exercised


def test_finished_lanes_stop_changing(spec):
    lanes, goal = _lanes(spec, 60, seed=2)
    action = _mixed_actions(spec, goal, 200, seed=2)
    rng = np.random.default_rng(2)
    frozen: dict[int, dict] = {}
    for t in range(150):
        if t > 60:  # once they are done, the reaching lanes get random actions too
            a = rng.uniform(-1, 1, size=(len(lanes), 3))
        else:
            a = action(lanes, t)
        reward = core.step(lanes, a, spec)
        for i in np.flatnonzero(lanes.done):
            state = {k: np.array(getattr(lanes, k)[..., i]) for k in core.Lanes.__slots__}
            if i not in frozen:
                frozen[i] = state
                continue
            np.testing.assert_array_equal(reward[:, i], 0.0)
            for k, v in state.items():
                np.testing.assert_array_equal(v, frozen[i][k], err_msg=f"lane {i} {k} changed after the end")
    assert len(frozen) == 30
    assert not lanes.done[1::2].any() and np.all(lanes.steps[1::2] == 150)


def test_evaluator_freezes_finished_lanes(spec):
    """Objectives at termination do not depend on how long the rollout would have gone on."""
    arch = FFNNArch()
    weights, tasks = _search_reaching(arch, n=1500)
    short = evaluate_population(weights, tasks, arch, dtype=np.float64, max_steps=200, record=True)
    long = evaluate_population(weights, tasks, arch, dtype=np.float64, max_steps=300)
    assert short.success.sum() >= 3
    s = short.success
    np.testing.assert_array_equal(long.per_task[s], short.per_task[s])
    np.testing.assert_array_equal(long.final_distance[s], short.final_distance[s])
    # the recorded trajectory stands still after the last step
    traj = short.trajectories
    for p, k in zip(*np.nonzero(s)):
        n = traj.steps[p, k]
        assert n == short.per_task[p, k, 0] < 200
        assert np.all(traj.q[p, k, n:] == traj.q[p, k, n])
        assert not np.array_equal(traj.q[p, k, n - 1], traj.q[p, k, n])


def test_distance_terms_never_negative_and_rewards_in_reward_space(spec):
    """Landing exactly on the goal made the distance term -1e-17 by rounding (reward +1e-17,
    outside ``reward_space``); thousands of lanes driven at their goal's IK solution."""
    space = AssistiveArmReachEnv().reward_space
    lanes, goal = _lanes(spec, 5000, seed=3)
    target = inverse_kinematics(goal, spec).q
    for _ in range(200):
        reward = core.step(lanes, np.clip((target - lanes.q.T) / spec.max_step, -1, 1), spec)
        assert np.all(reward[1] <= 0.0)
        r32 = reward.T.astype(np.float32)
        assert np.all((r32 >= space.low) & (r32 <= space.high))
        if lanes.done.all():
            break
    assert lanes.done.all()
    np.testing.assert_array_less(lanes.dist, 0.01 + 1e-12)


def test_step_and_lanes_validation(spec):
    lanes, _ = _lanes(spec, 3)
    with pytest.raises(ValueError, match="shape"):
        core.step(lanes, np.zeros((2, 3)), spec)
    with pytest.raises(ValueError, match="shape"):
        core.step(lanes, np.zeros(3), spec)
    with pytest.raises(ValueError, match="same number of lanes"):
        core.Lanes.start(spec, np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="observation mode"):
        core.observe(lanes, "pixels")
    with pytest.raises(ValueError, match="observation mode"):
        core.obs_dim("pixels")
    assert core.observe(lanes, "paper").shape == (3, core.obs_dim("paper"))
    assert core.observe(lanes, "joints").shape == (3, core.obs_dim("joints"))
    with pytest.raises(ValueError):
        ObjectiveConfig(goal_tolerance=0)
    with pytest.raises(ValueError):
        ObjectiveConfig(w_vc=-1)
    cfg = ObjectiveConfig(w_end=0.5)
    assert ObjectiveConfig.from_dict(dict(cfg.to_dict(), unknown=1)) == cfg


def test_take_and_put_round_trip(spec):
    lanes, _ = _lanes(spec, 6)
    core.step(lanes, np.full((6, 3), 0.5), spec)
    idx = np.array([4, 1])
    part = lanes.take(idx)
    assert len(part) == 2
    np.testing.assert_array_equal(part.q, lanes.q[:, idx])
    core.step(part, np.full((2, 3), -1.0), spec)
    lanes.put(idx, part)
    np.testing.assert_array_equal(lanes.q[:, idx], part.q)
    np.testing.assert_array_equal(lanes.objectives[:, idx], part.objectives)
    np.testing.assert_array_equal(lanes.steps, [1, 2, 1, 1, 2, 1])


# --- the evaluator ------------------------------------------------------------------------------------


def _tasks(k_sampled=3, seed=5):
    return [paper_task("P1"), paper_task("P2")] + sample_tasks(np.random.default_rng(seed), k_sampled)


def _search_reaching(arch, n=3000, seed=0):
    """Random search: the controllers that reach at least one task, and those tasks."""
    tasks = _tasks()
    weights = np.random.default_rng(seed).normal(0.0, 2.0, size=(n, arch.n_params))
    ev = evaluate_population(weights, tasks, arch, dtype=np.float64)
    return weights[ev.success.any(axis=1)], tasks


def test_evaluation_fields(spec):
    arch = FFNNArch()
    weights, tasks = _search_reaching(arch, n=1000)
    weights = np.vstack([weights, np.random.default_rng(1).normal(size=(5, arch.n_params))])
    ev = evaluate_population(weights, tasks, arch, dtype=np.float64, record=True)
    P, K = len(weights), len(tasks)
    assert ev.per_task.shape == (P, K, 3) and ev.objectives.shape == (P, 3)
    assert ev.success.shape == ev.final_distance.shape == (P, K) and ev.constraint.shape == (P,)
    np.testing.assert_allclose(ev.objectives, ev.per_task.mean(axis=1))
    np.testing.assert_array_equal(ev.success, ev.final_distance <= 0.01)
    np.testing.assert_allclose(ev.constraint, np.where(ev.success, 0.0, ev.final_distance - 0.01).mean(axis=1))
    assert ev.success.any() and not ev.success.all()
    np.testing.assert_array_equal(ev.per_task[..., 0], ev.trajectories.steps)
    assert ev.steps == P * K * 200  # recording steps every lane to the end (finished ones masked)
    np.testing.assert_allclose(ev.success_rate, ev.success.mean(axis=1))
    # compacting finished lanes (record=False) and masking them (record=True) agree
    fast = evaluate_population(weights, tasks, arch, dtype=np.float64)
    np.testing.assert_allclose(fast.per_task, ev.per_task, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(fast.success, ev.success)
    # compaction drops finished lanes in batches, so it simulates at least the episodes' steps
    assert ev.trajectories.steps.sum() <= fast.steps <= ev.steps
    # lanes are independent: one controller alone gets what it got in the population
    for p in (0, P - 1):
        alone = evaluate_population(weights[p:p + 1], tasks, arch, dtype=np.float64)
        np.testing.assert_allclose(alone.per_task[0], ev.per_task[p], rtol=1e-12, atol=1e-14)


def test_evaluator_rejects_bad_input():
    arch = FFNNArch()
    tasks = _tasks(0)
    with pytest.raises(ValueError, match="shape"):
        evaluate_population(np.zeros((2, arch.n_params + 1)), tasks, arch)
    with pytest.raises(ValueError, match="shape"):
        evaluate_population(np.zeros(arch.n_params), tasks, arch)
    bad = np.zeros((2, arch.n_params))
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        evaluate_population(bad, tasks, arch)
    with pytest.raises(ValueError, match="task"):
        evaluate_population(np.zeros((2, arch.n_params)), [], arch)


# --- replay: the env and the evaluator agree ----------------------------------------------------------


def _replay(net, task, obs_mode):
    env = gym.make(ENV_ID, obs_mode=obs_mode)
    obs, info = env.reset(options={"task": task})
    hands = [info["hand"]]
    while True:
        obs, _, terminated, truncated, info = env.step(net.act(obs))
        hands.append(info["hand"])
        if terminated or truncated:
            return np.array(info["objectives"]), info["is_success"], info["distance"], np.array(hands)


@pytest.fixture(scope="module", params=[FFNNArch("paper", 8), FFNNArch("joints", 5)], ids=["paper", "joints"])
def replay_case(request):
    """Five random controllers and up to three that reach, on P1, P2 and three sampled tasks."""
    arch = request.param
    reaching, tasks = _search_reaching(arch)
    random = np.random.default_rng(42).normal(0.0, 1.0, size=(5, arch.n_params))
    weights = np.vstack([random, reaching[:3]])
    ev64 = evaluate_population(weights, tasks, arch, dtype=np.float64)
    return arch, weights, tasks, ev64


def test_replay_through_gymnasium_make_equals_evaluator(replay_case):
    """``net.act`` through ``gymnasium.make`` step by step == ``evaluate_population(float64)``.

    Both run the same core; the only difference is the network's summation order (torch's
    matmul vs the evaluator's lane loop), 1e-16 per step. Measured: the random controllers
    agree to 1.3e-14 relative; the searched, near bang-bang ones to 9e-8 on the tasks they
    miss (200 steps chattering along a switching surface amplify rounding). Bound: 1e-6.
    """
    arch, weights, tasks, ev = replay_case
    assert ev.success[5:].any(axis=1).all() and ev.success.sum() >= 3  # the reaching ones do reach
    for p, w in enumerate(weights):
        net = FFNN.from_flat(w, arch)
        for k, task in enumerate(tasks):
            objectives, success, distance, _ = _replay(net, task, arch.obs_mode)
            assert success == ev.success[p, k], (p, k)
            np.testing.assert_allclose(objectives, ev.per_task[p, k], rtol=1e-6, atol=1e-12, err_msg=f"controller {p} task {k}")
            assert distance == pytest.approx(ev.final_distance[p, k], rel=1e-6, abs=1e-12)
            rel = np.abs(objectives - ev.per_task[p, k]) / np.abs(ev.per_task[p, k]).clip(1e-12)
            if p < 5:  # smooth random controllers: the only difference is summation order
                assert rel.max() < 1e-12


def test_rollout_trajectory_equals_env(replay_case):
    arch, weights, tasks, ev = replay_case
    p = 5  # the first reaching controller
    k = int(np.flatnonzero(ev.success[p])[0])
    net = FFNN.from_flat(weights[p], arch)
    result, q, hand = rollout(net, tasks[k])
    _, _, _, env_hands = _replay(net, tasks[k], arch.obs_mode)
    assert len(hand) == len(env_hands) == result.per_task[0, 0, 0] + 1
    np.testing.assert_allclose(hand, env_hands, atol=1e-12)
    np.testing.assert_allclose(forward_kinematics(q), hand, atol=1e-12)


def test_float32_fast_path_agrees_within_measured_tolerance(replay_case):
    """The float32 path (what the search uses) against float64 (== the env, test above).

    float32 rounds the kinematics to ~1e-7 per step and closed-loop control amplifies it.
    Measured on these cases (paper 8-hidden and joints 5-hidden nets, 5 tasks):

    * the five N(0, 1) random controllers: every objective within 3e-5 relative;
    * lanes that reach the goal: same success and step count, other objectives within
      2.2e-3 relative (most within 1.4e-5; the outlier is a near bang-bang net whose action
      flips sign on a 1e-7 difference at one step, leaving the hand 0.3 mm off course);
    * median over all objectives 4e-7;
    * but the searched controllers are near bang-bang: on tasks they do not reach they
      chatter along a switching surface for 200 steps, which amplifies rounding ~1e8 (float64
      with another summation order differs by 1e-7 there), so float32 ends up on another path
      (up to 44% apart). No bound is asserted for those lanes.

    The assertions below are those figures with margin (x3-x5).
    """
    arch, weights, tasks, ev64 = replay_case
    ev32 = evaluate_population(weights, tasks, arch, dtype=np.float32)
    np.testing.assert_array_equal(ev32.success, ev64.success)
    np.testing.assert_array_equal(ev32.per_task[..., 0], ev64.per_task[..., 0])
    rel = np.abs(ev32.per_task - ev64.per_task) / np.abs(ev64.per_task).clip(1e-6)
    assert rel[:5].max() < 1e-4, rel[:5].max()
    reached = ev64.success
    assert rel[reached].max() < 1e-2, rel[reached].max()
    assert np.median(rel[..., 1:]) < 5e-6
    np.testing.assert_allclose(ev32.final_distance[:5], ev64.final_distance[:5], atol=1e-5)
    np.testing.assert_allclose(ev32.final_distance[reached], ev64.final_distance[reached], atol=1e-4)
