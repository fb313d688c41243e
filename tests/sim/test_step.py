"""The simulation core and the population evaluator: objectives, frozen lanes, env replay."""

from __future__ import annotations

import numpy as np
import pytest

from assistive_arm_gym import ObjectiveConfig, forward_kinematics, inverse_kinematics, sample_tasks
from assistive_arm_gym.envs.reach_env import AssistiveArmReachEnv
from assistive_arm_gym.sim import actions
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim.lanes import Lanes

ENV_ID = "AssistiveArmReach-v0"
pytestmark = pytest.mark.filterwarnings(r"ignore:.*reward returned by .step\(\). must be a float")


def _lanes(spec, n, seed=0):
    tasks = sample_tasks(np.random.default_rng(seed), n, spec)
    start_q = np.array([t.start_q for t in tasks])
    goal = np.array([t.goal for t in tasks])
    return Lanes.start(spec, start_q, goal), goal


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
    delta = np.diff(p, axis=0)  # δ_1..δ_n
    step_len = np.linalg.norm(delta, axis=1)
    f_time = n
    f_distance = step_len.sum() - np.linalg.norm(goal - p[0]) + np.linalg.norm(goal - p[n])
    prev = np.vstack([np.zeros(3), delta[:-1]])  # δ_0 = 0: starts at rest
    accel = np.linalg.norm(delta - prev, axis=1) / dt * dt  # |a_t| dt, a_t = (δ_t - δ_{t-1}) / dt²
    speed = np.concatenate([[0.0], step_len / dt])
    dv = np.diff(speed)
    trend = np.where(dv > cfg.speed_eps, 1, np.where(dv < -cfg.speed_eps, -1, 0))
    trend = trend[trend != 0]
    n_vc = int(np.count_nonzero(trend[1:] != trend[:-1]))
    f_stability = accel.sum() / dt + cfg.w_end * speed[n] + cfg.w_vc * n_vc
    return np.array([f_time, f_distance, f_stability]), n_vc


@pytest.mark.parametrize(
    "cfg", [ObjectiveConfig(), ObjectiveConfig(w_end=0.5, w_vc=0.1, speed_eps=0.01)], ids=["default", "other_weights"]
)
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
            state = {k: np.array(getattr(lanes, k)[..., i]) for k in Lanes.__slots__}
            if i not in frozen:
                frozen[i] = state
                continue
            np.testing.assert_array_equal(reward[:, i], 0.0)
            for k, v in state.items():
                np.testing.assert_array_equal(v, frozen[i][k], err_msg=f"lane {i} {k} changed after the end")
    assert len(frozen) == 30
    assert not lanes.done[1::2].any() and np.all(lanes.steps[1::2] == 150)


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
        Lanes.start(spec, np.zeros((2, 3)), np.zeros((3, 3)))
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


def smooth_reference(hands, n, cfg, dt):
    """The smooth stability measure from a hand path alone: sqrt(Σ|j|² dt), max|a|, arrival speed."""
    p = hands[: n + 1]
    vel = np.vstack([np.zeros(3), np.diff(p, axis=0) / dt])  # v_0 = 0
    acc = np.vstack([np.zeros(3), np.diff(vel, axis=0) / dt])  # a_0 = 0: starts at rest
    jerk = np.diff(acc, axis=0) / dt
    return (
        cfg.w_jerk * np.sqrt((np.square(jerk).sum(axis=1) * dt).sum())
        + cfg.w_peak * np.linalg.norm(acc, axis=1).max()
        + cfg.w_end * np.linalg.norm(vel[n])
    )


@pytest.mark.parametrize("action_mode", ["joint", "hand_velocity", "hand_acceleration"])
def test_smooth_stability_is_jerk_peak_and_arrival(spec, action_mode):
    cfg = ObjectiveConfig(stability="smooth")
    lanes, goal = _lanes(spec, 30, seed=4)
    rng = np.random.default_rng(4)
    qs, rewards = [lanes.q.T.copy()], []
    for _ in range(120):
        toward = np.clip((goal - lanes.hand.T) * 8.0, -1, 1)  # a proportional reach in Cartesian terms
        a = toward if action_mode != "joint" else np.clip((inverse_kinematics(goal, spec).q - lanes.q.T) * 4, -1, 1)
        a[1::3] = rng.uniform(-1, 1, size=a[1::3].shape)  # some lanes jolt about
        rewards.append(core.step(lanes, a, spec, cfg, action_mode))
        qs.append(lanes.q.T.copy())
    hands = forward_kinematics(np.array(qs), spec)
    rewards = np.array(rewards)
    assert lanes.done.any()
    for i in range(len(lanes)):
        n = int(lanes.steps[i])
        np.testing.assert_allclose(lanes.objectives[2, i], smooth_reference(hands[:, i], n, cfg, spec.dt), rtol=1e-9)
        np.testing.assert_allclose(-rewards[:, :, i].sum(axis=0), lanes.objectives[:, i], rtol=1e-12, atol=1e-12)
    # a smooth reach scores far better than jolting about
    assert np.median(lanes.objectives[2, 0::3]) < np.median(lanes.objectives[2, 1::3])


def test_hand_velocity_mode_moves_the_hand_as_commanded(spec):
    lanes, _ = _lanes(spec, 200, seed=5)
    command = np.random.default_rng(5).uniform(-0.3, 0.3, size=(200, 3))  # 0.15 m/s per axis at most
    before = lanes.hand.copy()
    core.step(lanes, command, spec, action_mode="hand_velocity")
    moved = (lanes.hand - before).T
    expected = command * actions.HAND_SPEED_MAX * spec.dt
    within = np.all(np.abs(lanes.q.T - spec.qlim[:, 0]) > 1e-6, axis=1) & np.all(
        np.abs(lanes.q.T - spec.qlim[:, 1]) > 1e-6, axis=1
    )
    err = np.linalg.norm(moved - expected, axis=1)[within]
    # damped least squares and the arc of a rotation: a few per cent of a 7.5 mm step, away from singularities
    assert np.median(err) < 2e-4 and np.quantile(err, 0.9) < 1e-3


@pytest.mark.parametrize("action_mode", actions.ACTION_MODES)
def test_every_action_mode_respects_joint_speed_and_limits(spec, action_mode):
    lanes, _ = _lanes(spec, 300, seed=6)
    rng = np.random.default_rng(6)
    for _ in range(60):
        q0 = lanes.q.copy()
        core.step(lanes, rng.uniform(-3, 3, size=(300, 3)), spec, action_mode=action_mode)
        assert np.all(np.abs(lanes.q - q0) <= spec.max_step[:, None] * (1 + 1e-9))
        assert np.all(lanes.q >= spec.qlim[:, :1] - 1e-12) and np.all(lanes.q <= spec.qlim[:, 1:] + 1e-12)
        if action_mode == "hand_acceleration":
            # the cap is on the command; the arc of the real motion adds a little
            assert np.all(lanes.speed <= actions.HAND_SPEED_MAX * 1.03)


def test_motion_observation_holds_velocity_and_previous_action(spec):
    lanes, goal = _lanes(spec, 4, seed=7)
    a = np.array([[0.5, -0.2, 0.1]] * 4)
    core.step(lanes, a, spec)
    obs = core.observe(lanes, "motion_joints", spec)
    assert obs.shape == (4, 15)
    np.testing.assert_allclose(obs[:, :3], (goal - lanes.hand.T) / core.OBS_SCALE)
    np.testing.assert_allclose(obs[:, 3:6], lanes.delta.T / spec.dt / core.VEL_SCALE)
    np.testing.assert_allclose(obs[:, 6:9], a)
    np.testing.assert_allclose(obs[:, 9:12], np.sin(lanes.q.T))
    np.testing.assert_array_equal(core.observe(lanes, "motion", spec), obs[:, :9])
    with pytest.raises(ValueError, match="action mode"):
        core.step(lanes, a, spec, action_mode="torque")
    with pytest.raises(ValueError, match="stability"):
        ObjectiveConfig(stability="wobbly")


def test_minimum_jerk_latches_its_first_action_and_follows_a_moved_goal(spec):
    cfg = ObjectiveConfig()
    a, _ = _lanes(spec, 50, seed=8)
    b, _ = _lanes(spec, 50, seed=8)
    first = np.random.default_rng(8).uniform(-1, 1, size=(50, 3))
    first[:, 1] = np.abs(first[:, 1])  # arrive at the goal (u_1 < 0 would stop short of it)
    core.step(a, first, spec, cfg, action_mode="minimum_jerk")
    core.step(b, first, spec, cfg, action_mode="minimum_jerk")
    rng = np.random.default_rng(9)
    for _ in range(core.MAX_EPISODE_STEPS):  # later actions are ignored: the first one chose the motion
        core.step(a, rng.uniform(-1, 1, size=(50, 3)), spec, cfg, action_mode="minimum_jerk")
        core.step(b, np.zeros((50, 3)), spec, cfg, action_mode="minimum_jerk")
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.objectives, b.objectives)
    assert a.done.mean() > 0.9  # any first action reaches nearly every goal
    # A feedback generator: a goal moved after the start is still reached.
    c, _ = _lanes(spec, 50, seed=8)
    moved = np.array([t.goal for t in sample_tasks(np.random.default_rng(10), 50, spec)])
    core.step(c, np.zeros((50, 3)), spec, cfg, action_mode="minimum_jerk")
    c.goal[:] = moved.T
    c.dist[:] = np.linalg.norm(c.goal - c.hand, axis=0)
    for _ in range(core.MAX_EPISODE_STEPS):
        core.step(c, np.zeros((50, 3)), spec, cfg, action_mode="minimum_jerk")
    reached = np.linalg.norm(c.hand - moved.T, axis=0) <= cfg.goal_tolerance
    assert reached.mean() > 0.9


@pytest.mark.parametrize("u1, tolerance, reaches", [(-1.0, 0.01, True), (-1.0, 0.005, False)])
def test_minimum_jerk_can_come_to_rest_short_of_the_goal(spec, u1, tolerance, reaches):
    """u_1 < 0 ends at rest -u_1 * MJ_STOP_SHORT before the goal: inside the tolerance a gentle arrival."""
    cfg = ObjectiveConfig(stability="smooth", goal_tolerance=tolerance)
    lanes, goal = _lanes(spec, 40, seed=11)
    start = lanes.hand.copy()
    first = np.tile([1.0, u1, 1.0], (40, 1))
    speed = np.zeros(40)
    for _ in range(core.MAX_EPISODE_STEPS):
        moving = ~lanes.done
        before = lanes.hand.copy()
        core.step(lanes, first, spec, cfg, action_mode="minimum_jerk")
        speed[moving] = np.linalg.norm(lanes.hand - before, axis=0)[moving] / spec.dt
    left = np.linalg.norm(goal.T - lanes.hand, axis=0)
    short = -u1 * actions.MJ_STOP_SHORT
    if reaches:
        assert lanes.done.all() and np.all(speed < 0.02), speed.max()  # arrived, slower than 2 cm/s
    else:
        assert not lanes.done.any()
        np.testing.assert_allclose(left, short, atol=5e-4)  # at rest on the line, 9 mm before the goal
        assert np.all(speed < 1e-3)
        # on the straight line from the start
        along = (goal.T - start) / np.linalg.norm(goal.T - start, axis=0)
        np.testing.assert_allclose((goal.T - lanes.hand) / left, along, atol=0.05)


def test_joint_limits_are_the_specs_made_once_and_read_only(spec):
    """The step's joint limits and largest increments come from a cache per arm and dtype: equal to the spec's,
    the same arrays on every call, not writable, and another arm gets its own."""
    from dataclasses import replace

    qlim, step = actions.joint_limits(spec, np.float32)
    np.testing.assert_array_equal(qlim, spec.qlim.astype(np.float32))
    np.testing.assert_array_equal(step, spec.max_step.astype(np.float32)[:, None])
    assert qlim.dtype == step.dtype == np.float32 and step.shape == (3, 1)
    assert actions.joint_limits(spec, np.float32)[0] is qlim
    assert actions.joint_limits(spec, np.float64)[0].dtype == np.float64
    with pytest.raises(ValueError):
        qlim[0, 0] = 0.0
    slower = replace(spec, max_joint_speed=spec.max_joint_speed / 2)
    np.testing.assert_allclose(actions.joint_limits(slower, np.float64)[1][:, 0], spec.max_step / 2)
