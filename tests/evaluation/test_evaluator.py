"""The evaluators: population and policies on the same lanes, frozen lanes, float32 vs float64, env replay."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

import assistive_arm_gym as aag
from assistive_arm_gym import (
    FFNN,
    FFNNArch,
    evaluate_population,
    forward_kinematics,
    paper_task,
    rollout,
    sample_tasks,
)
from assistive_arm_gym.evaluation.evaluator import Policy, as_policy, evaluate_policies
from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner
from assistive_arm_gym.loading.rl_models import sb3_policy
from assistive_arm_gym.rl.sb3_vec import ReachVecEnv
from tests.helpers import ik_policy_for

WEIGHTS = (0.1, 0.2, 0.7)

ENV_ID = "AssistiveArmReach-v0"
pytestmark = pytest.mark.filterwarnings(r"ignore:.*reward returned by .step\(\). must be a float")


def _tasks(k_sampled=3, seed=5):
    return [paper_task("P1"), paper_task("P2")] + sample_tasks(np.random.default_rng(seed), k_sampled)


def _search_reaching(arch, n=3000, seed=0):
    """Random search: the controllers that reach at least one task, and those tasks."""
    tasks = _tasks()
    weights = np.random.default_rng(seed).normal(0.0, 2.0, size=(n, arch.n_params))
    ev = evaluate_population(weights, tasks, arch, dtype=np.float64)
    return weights[ev.success.any(axis=1)], tasks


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
    assert ev.steps == int(ev.per_task[..., 0].sum())  # arm-steps simulated = Σ f_time over lanes
    np.testing.assert_allclose(ev.success_rate, ev.success.mean(axis=1))
    # compacting finished lanes (record=False) and masking them (record=True) agree
    fast = evaluate_population(weights, tasks, arch, dtype=np.float64)
    np.testing.assert_allclose(fast.per_task, ev.per_task, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(fast.success, ev.success)
    # compacting or not, the steps counted are the episodes' steps
    assert fast.steps == ev.steps == ev.trajectories.steps.sum()
    # lanes are independent: one controller alone gets what it got in the population
    for p in (0, P - 1):
        alone = evaluate_population(weights[p : p + 1], tasks, arch, dtype=np.float64)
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


def test_evaluate_policies_equals_population_evaluator(quick_moea_run):
    tasks = aag.sample_tasks(np.random.default_rng(2), 6) + [aag.paper_task("P1")]
    evolved = [aag.load_controller(p) for p in sorted((quick_moea_run / "controllers").glob("*.safetensors"))]
    arch = evolved[0].arch
    flat = np.vstack([n.get_flat() for n in evolved] + [np.random.default_rng(3).normal(0, 1.5, size=(3, arch.n_params))])
    nets = [aag.FFNN.from_flat(w, arch) for w in flat]
    mine = evaluate_policies([as_policy(n, f"n{i}") for i, n in enumerate(nets)], tasks)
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
    policies = [sb3_policy(model, "ppo", "joints"), Policy("ik", "joints", ik)]
    ev = evaluate_policies(policies, tasks, spec)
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
        sb3_policy(model, "ppo", "paper")
    with pytest.raises(ValueError, match="actions of shape"):
        evaluate_policies([Policy("bad", "paper", lambda o: np.zeros((1, 3)))], tasks)


def test_the_paper_check_says_how_far_a_miss_is():
    from assistive_arm_gym.evaluation.paper_check import check_paper_tasks, miss_text

    assert miss_text("P2", 0.0103, 0.01) == "P2 not reached: 10.3 mm from the goal, tolerance 10.0 mm"
    still = Policy("still", "paper", lambda obs: np.zeros((len(obs), 3)))
    checks = check_paper_tasks(still)
    for name, c in checks.items():
        assert not c["reached"] and c["steps"] == 200
        assert c["text"] == miss_text(name, c["final_distance_m"], 0.01) and c["final_distance_m"] > 0.1
    ik = MinimumJerkPlanner("joint", 40)
    assert all(c["reached"] and c["text"] == f"{n} reached in {c['steps']} steps" for n, c in check_paper_tasks(ik).items())


def test_a_constraint_that_forgives_the_worst_tasks():
    from assistive_arm_gym.moea.train_config import TrainConfig
    from assistive_arm_gym.sim.arm import ArmSpec
    from assistive_arm_gym.sim.tasks import sample_tasks

    class Still:
        obs_mode, action_mode, name = "paper", "joint", "still"

        def act(self, obs):
            return np.zeros((len(obs), 3))

    spec = ArmSpec()
    tasks = sample_tasks(np.random.default_rng(0), 5, spec)
    ev = evaluate_policies([Still()], tasks, spec, max_steps=3)
    v = ev.violation[0]
    assert not ev.success.any() and np.all(v > 0)
    np.testing.assert_allclose(ev.constraint[0], v.mean())
    np.testing.assert_allclose(ev.allowing_misses(2).constraint[0], np.sort(v)[:3].mean())
    assert ev.allowing_misses(0) is ev
    with pytest.raises(ValueError, match="cannot forgive 5 of 5"):
        ev.allowing_misses(5)
    with pytest.raises(ValueError, match=r"--train-misses must be in 0\.\.train_tasks-1 \(15\)"):
        TrainConfig(train_misses=16)


def test_compaction_keeps_the_weights_lane_contiguous():
    """After finished lanes are dropped, each weight array still runs along the lanes: a mask on the last
    axis would have left them lane-major, every later step's reads strided (it once cost a search a quarter)."""
    from assistive_arm_gym.evaluation import evaluator

    arch, spec = FFNNArch(), aag.ArmSpec()
    weights = np.random.default_rng(2).normal(size=(50, arch.n_params))
    actor = evaluator._WeightActor(evaluator._per_lane_weights(arch, weights, 3, np.float32), arch, spec)
    keep = np.arange(150) % 4 > 0
    expected = tuple(a[..., keep] for a in actor.w)
    actor.keep(keep)
    for got, want in zip(actor.w, expected):
        assert got.flags["C_CONTIGUOUS"]
        np.testing.assert_array_equal(got, want)
