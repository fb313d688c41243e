"""The classical reference (IK + minimum-jerk planners) and the run's statistics helpers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from assistive_arm_gym import ArmSpec, ObjectiveConfig, sample_tasks
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.evaluation.indicators import mean_interval, wilson_interval
from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner, minimum_jerk_profile, reference_family
from assistive_arm_gym.sim.tasks import covering_tasks, make_run_tasks, paper_task

SPEC = ArmSpec()


def test_minimum_jerk_profile_starts_and_ends_at_rest():
    s = minimum_jerk_profile(40)
    assert s[0] == 0 and s[-1] == pytest.approx(1) and np.all(np.diff(s) > 0)
    v = np.diff(s)
    assert v[0] < 1e-3 and v[-1] < 1e-3 and v.argmax() in (19, 20)  # symmetric bell, peak mid-way


@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_planner_reaches_every_task_within_the_joint_speed(space):
    tasks = sample_tasks(np.random.default_rng(0), 60, SPEC)
    planner = MinimumJerkPlanner(space, steps=4, spec=SPEC)  # asks for more than the joints can give
    plan = planner.plan(np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks]))
    assert np.all(np.abs(np.diff(plan, axis=1)) <= SPEC.max_step * (1 + 1e-9))  # stretched in time, not clipped
    assert plan.shape[1] - 1 > 4
    ev = evaluate_policies([planner, MinimumJerkPlanner(space, steps=40, spec=SPEC)], tasks, SPEC)
    assert ev.success_rate.tolist() == [1.0, 1.0]
    assert ev.objectives[0, 0] < ev.objectives[1, 0]  # the shorter plan is faster...
    assert ev.objectives[0, 2] > ev.objectives[1, 2]  # ...and less stable


def test_planner_in_the_env_equals_the_batched_evaluator():
    tasks = [paper_task("P1", SPEC), paper_task("P2", SPEC), *sample_tasks(np.random.default_rng(1), 3, SPEC)]
    planner = MinimumJerkPlanner("cartesian", steps=30, spec=SPEC)
    ev = evaluate_policies([planner], tasks, SPEC)
    env = gym.make("AssistiveArmReach-v0", obs_mode="joints", disable_env_checker=True)
    for i, task in enumerate(tasks):
        obs, _ = env.reset(options={"task": task})
        planner.reset()
        total, done = np.zeros(3), False
        while not done:
            obs, r, terminated, truncated, _ = env.step(planner.act(obs))
            total -= r
            done = terminated or truncated
        assert terminated
        # the env's planner plans from the float32 observation, the evaluator's from the task itself
        np.testing.assert_allclose(total, ev.per_task[0, i], rtol=1e-6, atol=1e-9)
    env.close()
    with pytest.raises(ValueError, match="obs_mode='joints'"):
        planner.act(np.zeros(3))
    with pytest.raises(ValueError, match="space must be one of"):
        MinimumJerkPlanner("polar")


def test_reference_family_front_is_the_non_dominated_sweep():
    train, _ = make_run_tasks(0, 4, 1)
    fam = reference_family(train, steps=(6, 20, 60), cfg=ObjectiveConfig())
    assert fam.F.shape == (6, 3) and fam.names[0] == "joint_minjerk_6"
    front = fam.F[fam.front]
    assert len(front) >= 2 and np.all(fam.evaluation.success_rate == 1)
    for f in fam.F:  # every sweep member is dominated by, or is, a front member
        assert any(np.all(g <= f) for g in front)


def test_mean_interval():
    mean, lo, hi = mean_interval([1.0, 2.0, 3.0])  # sd 1, t(0.975, 2) = 4.3027
    assert mean == 2.0 and (lo, hi) == pytest.approx((2 - 4.302653 / 3**0.5, 2 + 4.302653 / 3**0.5), rel=1e-6)
    assert mean_interval([1.0, 2.0, 3.0], 0.5)[2] < hi  # a lower level, a narrower interval
    assert np.isnan(mean_interval([0.5])[1])
    with pytest.raises(ValueError):
        mean_interval([1.0, float("nan")])


def test_wilson_interval():
    lo, hi = wilson_interval(500, 500)
    assert hi == 1.0 and lo == pytest.approx(0.99237, abs=1e-5)
    lo, hi = wilson_interval(np.array([0, 5]), 10)
    assert lo[0] == 0 and 0 < hi[0] < 0.35 and lo[1] < 0.5 < hi[1]
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_covering_tasks_spread_wider_than_random_draws():
    def min_gap(tasks):
        from assistive_arm_gym import forward_kinematics

        X = np.hstack([forward_kinematics(np.array([t.start_q for t in tasks]), SPEC), np.array([t.goal for t in tasks])])
        d = np.linalg.norm(X[:, None] - X[None], axis=2)
        return d[np.triu_indices(len(X), 1)].min()

    cover = covering_tasks(np.random.default_rng(3), 12, SPEC)
    drawn = sample_tasks(np.random.default_rng(3), 12, SPEC)
    assert len(cover) == 12 and min_gap(cover) > 1.5 * min_gap(drawn)
    a, _ = make_run_tasks(3, 6, 2, cover=True)
    b, _ = make_run_tasks(3, 6, 2, cover=True)
    assert [t.goal for t in a] == [t.goal for t in b] and a[0].name == "P1"
