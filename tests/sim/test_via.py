"""The "joint_via" action mode (a joint-space motion through a via point the network chooses) and tasks drawn with
a share of straight lines that collide: what the scene preset is built from."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import assistive_arm_gym  # noqa: F401  (registers the env)
from assistive_arm_gym.evaluation.evaluator import evaluate_policies
from assistive_arm_gym.sim import step as core
from assistive_arm_gym.sim import via
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.ik import inverse_kinematics
from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.tasks import make_run_tasks, paper_task, sample_tasks, straight_line_collides
from tests.helpers import ROOT

TABLE = Scene.from_file(ROOT / "examples" / "scenes" / "table.toml")


def _run(spec, tasks, first, later=None, steps=core.MAX_EPISODE_STEPS, tolerance=1e-6):
    lanes = Lanes.start(spec, np.array([t.start_q for t in tasks]), np.array([t.goal for t in tasks]))
    qs = [lanes.q.T.copy()]
    rng = np.random.default_rng(0)
    for k in range(steps):
        a = first if k == 0 else (later if later is not None else rng.uniform(-1, 1, size=first.shape))
        core.step(lanes, a, spec, ObjectiveConfig(goal_tolerance=tolerance), action_mode="joint_via")
        qs.append(lanes.q.T.copy())
    return lanes, np.array(qs)


def test_a_via_motion_passes_its_via_point_within_the_speed_share_and_ends_on_the_goals_ik():
    spec = ArmSpec()
    tasks = sample_tasks(np.random.default_rng(1), 40, spec)
    u = np.random.default_rng(2).uniform(-0.5, 0.5, size=(40, 3))
    lanes, qs = _run(spec, tasks, u)
    q0, qg = np.array([t.start_q for t in tasks]), inverse_kinematics(np.array([t.goal for t in tasks]), spec).q
    via_q = np.clip((q0 + qg) / 2 + u * via.VIA_RANGE, spec.qlim[:, 0], spec.qlim[:, 1])
    duration = lanes.timing[0]
    assert lanes.reached.all()
    # ends on the goal's elbow-down IK; later (random) actions change nothing: the first one chose the motion
    for i in range(40):
        n = int(lanes.steps[i])
        assert np.linalg.norm(qs[n, i] - qg[i]) < 1e-5 and n <= int(np.ceil(duration[i] / spec.dt - 1e-9))
        half = duration[i] / 2 / spec.dt  # s(1/2) = 1/2: the Bezier's middle, its via point, at half the duration
        k = int(np.floor(half))
        if k + 1 <= n:
            w = half - k
            np.testing.assert_allclose((1 - w) * qs[k, i] + w * qs[k + 1, i], via_q[i], atol=0.02)
    speed = np.abs(np.diff(qs, axis=0)) / spec.dt
    # the timing samples the profile at 33 points: within 2 % of the share, and always within the limit itself
    assert speed.max() <= via.VIA_SPEED_SHARE * spec.joint_speeds.max() * 1.02
    _, again = _run(spec, tasks, u, later=np.zeros((40, 3)))
    np.testing.assert_array_equal(again, qs)


def test_u_zero_is_the_straight_line_in_joint_space():
    spec = ArmSpec()
    task = paper_task("P2", spec)
    lanes, qs = _run(spec, [task], np.zeros((1, 3)))
    q0, qg = np.array(task.start_q), inverse_kinematics(np.array(task.goal), spec).q
    n = int(lanes.steps[0])
    chord = (qs[: n + 1, 0] - q0) @ (qg - q0) / np.dot(qg - q0, qg - q0)
    off = qs[: n + 1, 0] - q0 - chord[:, None] * (qg - q0)
    assert np.abs(off).max() < 1e-9 and np.all(np.diff(chord) >= -1e-12)


class _Via:
    obs_mode, action_mode = "paper", "joint_via"

    def __init__(self, u):
        self.u, self.name = np.asarray(u, float), f"via {u}"

    def act(self, obs):
        return np.broadcast_to(self.u, np.asarray(obs).shape[:-1] + (3,))


def test_a_via_point_goes_around_the_table_where_the_joint_space_line_does_not():
    spec = ArmSpec()
    p1 = paper_task("P1", spec)
    ev = evaluate_policies([_Via((0, 0, 0)), _Via((0, 0.65, 0.6))], [p1], spec, scene=TABLE)
    assert ev.collision[0, 0] and not ev.success[0, 0]
    assert ev.success[1, 0] and not ev.collision[1, 0]


@pytest.mark.filterwarnings(r"ignore:.*The reward returned by .step\(\). must be a float")
def test_the_env_takes_the_via_mode():
    env = gym.make("AssistiveArmReach-v0", action_mode="joint_via", obs_mode="joints", scene=TABLE)
    check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.array([0.0, 0.5, 0.5], np.float32))
    assert "clearance" in info and not (terminated or truncated)
    env.close()


@pytest.mark.parametrize("share", [0.3, 0.5])
def test_tasks_drawn_with_a_share_of_colliding_straight_lines(share):
    spec = ArmSpec()
    tasks = sample_tasks(np.random.default_rng(3), 60, spec, scene=TABLE, line_collides_share=share)
    assert len(tasks) == 60 and straight_line_collides(tasks, spec, TABLE).sum() == int(np.ceil(share * 60))
    assert tasks == sample_tasks(np.random.default_rng(3), 60, spec, scene=TABLE, line_collides_share=share)
    train, heldout = make_run_tasks(0, 9, 40, spec=spec, cover=True, scene=TABLE, line_collides_share=share)
    assert train[0] == paper_task("P1", spec)  # P1 is clear of the table at start and goal; its line is not
    assert straight_line_collides(train[1:], spec, TABLE).sum() == int(np.ceil(share * 8))
    assert straight_line_collides(heldout, spec, TABLE).sum() == int(np.ceil(share * 40))
    with pytest.raises(ValueError, match="in \\(0, 1\\]"):
        sample_tasks(np.random.default_rng(3), 5, spec, scene=TABLE, line_collides_share=1.5)


def test_the_line_observation_says_where_the_joint_space_line_meets_the_table():
    spec = ArmSpec()
    p1, p2 = paper_task("P1", spec), paper_task("P2", spec)
    from assistive_arm_gym.sim.lanes import line_features

    f = line_features(np.array([p1.start_q, p2.start_q]), np.array([p1.goal, p2.goal]), spec, TABLE)
    # P1's joint-space line goes through the table (the least clearance negative), and the hand there is at its edge
    assert f[0, 0] < 0 and 0 < f[1, 0] < 1
    assert abs(f[3, 0] - 0.15) < 0.1 and f[4, 0] < -0.42 + 0.04  # the near edge (y = 15 cm), below the top's level
    env = gym.make("AssistiveArmReach-v0", obs_mode="joints_line", action_mode="joint_via", scene=TABLE)
    obs, _ = env.reset(options={"task": p1})
    np.testing.assert_allclose(obs[12:], [max(f[0, 0] / 0.01, -1.0), f[1, 0], *(f[2:, 0] / 0.1)], rtol=1e-9)
    assert env.observation_space.contains(obs)
    # without a scene the line meets nothing: clearance reads 1 (>= 1 cm), at its start
    free = gym.make("AssistiveArmReach-v0", obs_mode="joints_line")
    obs, _ = free.reset(options={"task": p1})
    assert obs[12] == 1.0 and obs[13] == 0.0
    # the evaluator gives a policy the same observation as the env
    seen = []

    class Recorder(_Via):
        obs_mode = "joints_line"

        def act(self, obs):
            seen.append(np.array(obs[0]))
            return super().act(obs)

    ev = evaluate_policies([Recorder((0, 0.65, 0.6))], [p1], spec, scene=TABLE)
    assert ev.success[0, 0]
    env_obs, _ = env.reset(options={"task": p1})
    np.testing.assert_allclose(seen[0], env_obs, rtol=1e-12)
