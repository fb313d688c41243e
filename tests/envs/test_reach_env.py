"""AssistiveArmReach-v0: API checkers, rewards, determinism, the vector env, bad input, docs."""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from mo_gymnasium.wrappers.vector import MOSyncVectorEnv

import assistive_arm_gym
from assistive_arm_gym import ArmSpec, ObjectiveConfig, ReachConfig, Workspace, forward_kinematics, paper_task
from assistive_arm_gym.envs.reach_env import AssistiveArmReachEnv, AssistiveArmReachVectorEnv
from assistive_arm_gym.wrappers import LinearReward, MORecordEpisodeStatistics, scalarize

ENV_ID = "AssistiveArmReach-v0"

# A vector reward is the point of a multi-objective env; Gymnasium's checkers necessarily warn
# that it is not a float. That is the only warning allowed (no ':' in the pattern: pytest's
# filter syntax splits on it).
VECTOR_REWARD_WARNING = r".*reward returned by .step\(\). must be a float"
pytestmark = pytest.mark.filterwarnings(f"ignore:{VECTOR_REWARD_WARNING}")


@contextlib.contextmanager
def warnings_as_errors():
    """Every warning fails the test, except the allow-listed vector-reward one."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=VECTOR_REWARD_WARNING)
        yield


def run_episode(env, policy, **reset_kwargs):
    """Roll one episode; returns (rewards (n, 3) float32, last info, terminated, truncated)."""
    obs, info = env.reset(**reset_kwargs)
    rewards = []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        rewards.append(reward)
        if terminated or truncated:
            return np.array(rewards), info, terminated, truncated


# --- registration, checkers ---------------------------------------------------------------------


def test_registered_both_ways():
    assert ENV_ID in gym.registry
    for env_id in (ENV_ID, f"assistive_arm_gym:{ENV_ID}"):
        env = gym.make(env_id)
        assert isinstance(env.unwrapped, AssistiveArmReachEnv)
        assert env.spec.max_episode_steps == assistive_arm_gym.MAX_EPISODE_STEPS == 200
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()


def test_make_vec_gives_vector_rewards_in_every_mode_it_accepts_and_refuses_sync():
    for mode in ("vector_entry_point", "async"):
        envs = gym.make_vec(ENV_ID, 2, vectorization_mode=mode)
        envs.reset(seed=0)
        assert envs.step(envs.action_space.sample())[1].shape == (2, 3), mode
        envs.close()
    with pytest.raises(ValueError, match=r"reward is a vector .*MOSyncVectorEnv"):
        gym.make_vec(ENV_ID, 2, vectorization_mode="sync")
    envs = MOSyncVectorEnv([lambda: gym.make(ENV_ID)] * 2)  # the subclass with vector rewards is let through
    envs.reset(seed=0)
    assert envs.step(envs.action_space.sample())[1].shape == (2, 3)


def test_the_docstring_tables_name_every_observation_and_action_mode():
    from assistive_arm_gym.sim.actions import ACTION_MODES
    from assistive_arm_gym.sim.step import OBS_MODES

    doc = AssistiveArmReachEnv.__doc__ or ""
    actions = doc[doc.index("## Action Space") : doc.index("## Observation Space")]
    observations = doc[doc.index("## Observation Space") : doc.index("## Rewards")]
    arguments = doc[doc.index("## Arguments") : doc.index("## Version History")]

    def row(name: str) -> str:  # a parameter's row with its continuation lines ("|   |" in the first column)
        lines = arguments.splitlines()
        i = next(k for k, line in enumerate(lines) if line.strip().startswith(f"| `{name}`"))
        j = next((k for k in range(i + 1, len(lines)) if not re.match(r"\s*\|\s+\|", lines[k])), len(lines))
        return "\n".join(lines[i:j])

    obs_row, act_row = row("obs_mode"), row("action_mode")
    for mode in ACTION_MODES:
        assert f'| `"{mode}"`' in actions, f"the action table has no row for {mode!r}"
        assert f'`"{mode}"`' in act_row, f"the arguments table's action_mode row does not name {mode!r}"
    for mode in OBS_MODES:
        assert re.search(rf"\|[^|\n]*\b{mode}\b[^|\n]*\|", observations), f"the observation table has no row for {mode!r}"
        assert f'`"{mode}"`' in obs_row, f"the arguments table's obs_mode row does not name {mode!r}"


@pytest.mark.parametrize(
    "obs_mode, action_mode, stability",
    [
        ("paper", "joint", "paper"),
        ("joints", "joint", "paper"),
        ("motion", "hand_velocity", "smooth"),
        ("motion_joints", "hand_acceleration", "smooth"),
        ("motion", "joint", "smooth"),
    ],
)
def test_gymnasium_check_env(obs_mode, action_mode, stability):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, obs_mode=obs_mode, action_mode=action_mode, stability=stability)
    with warnings_as_errors():
        check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env_on_scalarised_env():
    from stable_baselines3.common.env_checker import check_env

    env = scalarize(gym.make(ENV_ID), weights=(1.0, 0.5, 2.0))
    with warnings_as_errors():
        check_env(env, warn=True)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert type(reward) is float
    w = np.array([1.0, 0.5, 2.0]) / assistive_arm_gym.sim.objectives.OBJECTIVE_SCALES
    assert reward == pytest.approx(float(np.dot(info["vector_reward"], w)), rel=1e-6)


def test_mo_gymnasium_wrappers_run():
    # statistics on the vector reward, scalarised on top (the order SB3 + MO logging would use)
    env = LinearReward(MORecordEpisodeStatistics(gym.make(ENV_ID), gamma=1.0), weight=np.ones(3, np.float32))
    env.reset(seed=4)
    env.action_space.seed(4)
    total, info = 0.0, {}
    while True:
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        total += float(reward)
        if terminated or truncated:
            break
    episode = info["episode"]
    # the episode's vector return is minus the objectives; the scalar is their weighted sum
    np.testing.assert_allclose(episode["r"], -np.array(info["objectives"]), rtol=1e-5)
    assert episode["l"] == info["objectives"][0]
    assert total == pytest.approx(-sum(info["objectives"]), rel=1e-5)


def test_spaces(spec):
    env = gym.make(ENV_ID).unwrapped
    assert env.reward_dim == 3
    assert env.reward_space.shape == (3,) and env.reward_space.dtype == np.float32
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert env.observation_space.shape == (3,)
    assert gym.make(ENV_ID, obs_mode="joints").observation_space.shape == (12,)
    assert env.metadata["render_fps"] == round(1 / spec.dt)


# --- rewards ----------------------------------------------------------------------------------------


def _random_policy(seed):
    rng = np.random.default_rng(seed)
    return lambda obs: rng.uniform(-1, 1, size=3).astype(np.float32)


def test_rewards_sum_to_objectives_and_stay_in_reward_space(ik_policy):
    env = gym.make(ENV_ID, obs_mode="joints")
    space = env.unwrapped.reward_space
    endings = {"terminated": 0, "truncated": 0}
    for episode in range(8):
        # the IK policy lands exactly on the goal: the case where rounding once made a
        # distance reward of +1e-17, outside reward_space
        policy = ik_policy if episode % 2 == 0 else _random_policy(episode)
        obs, info = env.reset(seed=100 + episode)
        assert info["objectives"] == (0.0, 0.0, 0.0)
        rewards = []
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            assert reward.dtype == np.float32 and reward.shape == (3,)
            assert space.contains(reward), reward
            rewards.append(reward)
            if terminated or truncated:
                break
        endings["terminated" if terminated else "truncated"] += 1
        objectives = np.array(info["objectives"])
        np.testing.assert_allclose(-np.sum(np.array(rewards, np.float64), axis=0), objectives, rtol=1e-5, atol=1e-7)
        assert objectives[0] == len(rewards)  # f_time counts steps
        assert np.all(objectives >= 0)
        assert info["is_success"] == terminated
        assert (info["distance"] <= env.unwrapped.config.objective.goal_tolerance) == terminated
    assert endings["terminated"] >= 4 and endings["truncated"] >= 1, endings


def test_truncation_at_200_steps():
    env = gym.make(ENV_ID)
    rewards, info, terminated, truncated = run_episode(env, lambda obs: np.zeros(3), seed=0)
    assert len(rewards) == 200 and truncated and not terminated
    assert info["objectives"][0] == 200.0
    # standing still: f_distance = path 0 - straight line + distance left = 0; no acceleration
    assert info["objectives"][1] == pytest.approx(0.0, abs=1e-12)
    assert info["distance"] > env.unwrapped.config.objective.goal_tolerance
    assert info["objectives"][2] == 0.0


def test_same_seed_same_episode():
    def episode(seed):
        env = gym.make(ENV_ID)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(60):
            obs, reward, _terminated, _truncated, info = env.step(env.action_space.sample())
            out += [obs, reward, np.array(info["objectives"])]
        return out

    a, b, c = episode(7), episode(7), episode(8)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_reset_without_seed_draws_new_tasks():
    env = gym.make(ENV_ID)
    env.reset(seed=3)
    goals = set()
    for _ in range(5):
        env.reset()
        goals.add(tuple(env.unwrapped.goal))
    assert len(goals) == 5


# --- the vector env ---------------------------------------------------------------------------------


def _info_array(info, key):
    return np.array(np.asarray(info[key]).tolist(), dtype=np.float64)


@pytest.mark.parametrize("obs_mode", ["joints", "paper"])
def test_vector_env_equals_single_envs(obs_mode, ik_policy):
    """make_vec's batched env == N single envs with next-step autoreset, step for step.

    The reference is MO-Gymnasium's ``MOSyncVectorEnv``: Gymnasium's ``SyncVectorEnv`` with its
    reward buffer sized for vector rewards (plain ``SyncVectorEnv`` stores scalar rewards only).
    """
    n, seed = 4, 11
    batched = gym.make_vec(ENV_ID, num_envs=n, obs_mode=obs_mode)
    assert isinstance(batched.unwrapped, AssistiveArmReachVectorEnv)
    single = MOSyncVectorEnv([lambda: gym.make(ENV_ID, obs_mode=obs_mode) for _ in range(n)])
    obs_b, info_b = batched.reset(seed=seed)
    obs_s, info_s = single.reset(seed=seed)
    np.testing.assert_array_equal(obs_b, obs_s)
    rng = np.random.default_rng(0)
    counts = np.zeros(2, dtype=int)
    for t in range(450):
        actions = rng.uniform(-1, 1, size=(n, 3))
        if obs_mode == "joints":  # lanes 0 and 2 reach their goals, so episodes end both ways
            actions[::2] = ik_policy(obs_b[::2])
        obs_b, rew_b, term_b, trunc_b, info_b = batched.step(actions)
        obs_s, rew_s, term_s, trunc_s, info_s = single.step(actions)
        np.testing.assert_array_equal(obs_b, obs_s, err_msg=f"obs at step {t}")
        np.testing.assert_array_equal(rew_b, rew_s, err_msg=f"reward at step {t}")
        np.testing.assert_array_equal(term_b, term_s, err_msg=f"terminated at step {t}")
        np.testing.assert_array_equal(trunc_b, trunc_s, err_msg=f"truncated at step {t}")
        assert rew_b.dtype == np.float32 and rew_b.shape == (n, 3)
        np.testing.assert_array_equal(info_b["is_success"], info_s["is_success"])
        np.testing.assert_array_equal(info_b["distance"], info_s["distance"])
        np.testing.assert_array_equal(info_b["objectives"], _info_array(info_s, "objectives"))
        counts += [term_b.sum(), trunc_b.sum()]
    assert counts[1] >= n  # every lane truncated at 200 at least once (steps 200 and 401)
    if obs_mode == "joints":
        assert counts[0] >= 6, counts


def test_vector_env_reset_options_and_seeds():
    env = gym.make_vec(ENV_ID, num_envs=3)
    obs, _info = env.reset(seed=[5, 6, 7], options={"task": "P1"})
    assert obs.shape == (3, 3)
    np.testing.assert_allclose(obs, np.tile(obs[0], (3, 1)))
    single = gym.make(ENV_ID)
    obs_a, _ = env.reset(seed=[5, 6, 7])
    for i, s in enumerate([5, 6, 7]):
        np.testing.assert_array_equal(obs_a[i], single.reset(seed=s)[0])
    with pytest.raises(ValueError, match="seeds"):
        env.reset(seed=[1, 2])
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((2, 3)))


# --- bad input ----------------------------------------------------------------------------------------

P1_START = [0.22, 0.02, -0.50]
P1_GOAL = [0.15, 0.38, -0.36]


@pytest.mark.parametrize(
    "options, match",
    [
        ({"goal": [1.0, 0.0, 0.0]}, "goal .* not reachable .out of reach"),
        ({"goal": [0.0, 0.0, -0.065]}, "goal .* not reachable .too close"),
        ({"goal": [-0.4, 0.0, -0.06]}, "goal .* not reachable .joint limits"),
        ({"start": [0.0, 0.0, -0.70], "goal": P1_GOAL}, "start .* not reachable"),
        ({"goal": [0.1, 0.2]}, r"goal must be 3 finite numbers \(a hand position in m\), got \[0.1, 0.2\]"),
        ({"start": [[0.22, 0.02, -0.5]], "goal": P1_GOAL}, r"start must be 3 finite numbers \(a hand position in m\)"),
        ({"start_q": [0.0, 0.0]}, r"start_q must be 3 finite numbers \(joint angles in rad\)"),
        ({"goal": [np.nan, 0.2, -0.3]}, "goal must be 3 finite numbers"),
        ({"goal": [np.inf, 0.2, -0.3]}, "goal must be 3 finite numbers"),
        ({"start": [0.2, np.nan, -0.3], "goal": P1_GOAL}, "start must be 3 finite numbers"),
        ({"start_q": [np.nan, 0.0, 0.0]}, "start_q must be 3 finite numbers"),
        ({"start_q": [0.0, -3.0, 0.0]}, "outside the joint limits"),
        ({"start_q": [2.0, -1.0, 0.0]}, "outside the joint limits"),
        ({"speed": 3}, "unknown reset option"),
        ({"start": P1_START, "start_q": [0.0, -1.0, 0.0]}, "not both"),
        ({"start": P1_GOAL, "goal": P1_GOAL}, "already within the goal tolerance"),
        ({"start": [0.15, 0.38, -0.355], "goal": P1_GOAL}, "already within the goal tolerance"),
        ({"task": "P3"}, "unknown paper task"),
        ({"task": 3}, "option 'task' must be"),
        ({"goal": [10**400, 0.2, -0.3]}, "goal must be 3 finite numbers"),
        ({"goal": "abc"}, "goal must be 3 finite numbers .*, got 'abc'"),
        ([1, 2], "reset options must be a dict with some of the keys"),
        ({"goal": [1e308, 0.2, -0.3]}, "goal must be 3 finite numbers"),
        ({"task": assistive_arm_gym.Task((0.0, -3.0, 0.0), tuple(P1_GOAL))}, "task start_q .* outside the joint limits"),
        ({"task": assistive_arm_gym.Task((0.0, -1.0, 0.0), (1.0, 0.0, 0.0))}, "task goal .* not reachable"),
    ],
)
def test_bad_reset_options_raise_value_error(options, match):
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)
    # the env is still usable after a rejected reset
    env.reset(seed=0, options={"task": "P1"})


@pytest.mark.parametrize("obs_mode", ["pixels", None, 3])
def test_bad_obs_mode(obs_mode):
    with pytest.raises(ValueError, match="observation mode"):
        gym.make(ENV_ID, obs_mode=obs_mode)
    with pytest.raises(ValueError, match="observation mode"):
        gym.make_vec(ENV_ID, num_envs=2, obs_mode=obs_mode)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(goal_tolerance=0.0), "goal_tolerance"),
        (dict(speed_eps=-1.0), "speed_eps"),
        (dict(w_vc=float("nan")), "w_vc"),
        (dict(w_end=-0.5), "w_end"),
        (dict(render_mode="ascii"), "render_mode"),
    ],
)
def test_bad_constructor_arguments(kwargs, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gym.make also warns about an unknown render_mode
        with pytest.raises(ValueError, match=match):
            gym.make(ENV_ID, **kwargs)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(2), "shape"),
        (np.zeros((1, 3)), "shape"),
        (np.array([np.nan, 0, 0]), "finite"),
        (np.array([0, np.inf, 0]), "finite"),
    ],
)
def test_bad_actions(action, match):
    env = gym.make(ENV_ID).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


_ENV_FOR_HYPOTHESIS = gym.make(ENV_ID, obs_mode="joints")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    actions=arrays(
        np.float64,
        st.tuples(st.integers(1, 120), st.just(3)),
        elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
    ),
)
def test_random_actions_respect_joint_limits(seed, actions):
    env, spec = _ENV_FOR_HYPOTHESIS, _ENV_FOR_HYPOTHESIS.unwrapped.config.spec
    lo, hi = spec.qlim[:, 0], spec.qlim[:, 1]
    obs, info = env.reset(seed=seed)
    q = info["q"]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        assert env.observation_space.contains(obs)
        assert env.unwrapped.reward_space.contains(reward)
        assert np.all((info["q"] >= lo) & (info["q"] <= hi)), info["q"]
        # a step moves each joint at most max_joint_speed * dt
        assert np.all(np.abs(info["q"] - q) <= spec.max_step * (1 + 1e-12))
        np.testing.assert_allclose(info["hand"], forward_kinematics(info["q"], spec), atol=1e-12)
        q = info["q"]
        if terminated or truncated:
            break


def test_joints_stop_at_their_limits(spec):
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, _, info = env.step(np.ones(3))
        if terminated:
            break
    assert terminated or np.allclose(info["q"], spec.qlim[:, 1])


# --- tasks, rendering, documentation ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["P1", "P2"])
def test_paper_tasks_via_options(name):
    env = gym.make(ENV_ID)
    obs, info = env.reset(options={"task": name})
    task = paper_task(name)
    np.testing.assert_allclose(info["hand"], [0.22, 0.02, -0.50], atol=1e-12)
    np.testing.assert_allclose(env.unwrapped.goal, task.goal)
    np.testing.assert_allclose(obs, (np.array(task.goal) - info["hand"]) / 0.1)
    np.testing.assert_allclose(info["distance"], np.linalg.norm(np.array(task.goal) - info["hand"]))


def test_explicit_start_and_goal_options(spec):
    env = gym.make(ENV_ID)
    _, info = env.reset(options={"start": [0.30, -0.1, -0.35], "goal": P1_GOAL})
    np.testing.assert_allclose(info["hand"], [0.30, -0.1, -0.35], atol=1e-9)
    _, info = env.reset(options={"start_q": spec.home, "goal": P1_GOAL})
    np.testing.assert_array_equal(info["q"], spec.home)
    # options with only a goal keep a sampled start, and the other way round
    _, info = env.reset(seed=1, options={"goal": P1_GOAL})
    np.testing.assert_allclose(env.unwrapped.goal, P1_GOAL)


def test_sampled_tasks_lie_in_the_workspace(spec):
    env = gym.make(ENV_ID)
    ws = Workspace()
    starts, goals = [], []
    env.reset(seed=0)
    for _ in range(300):
        _, info = env.reset()
        starts.append(info["hand"])
        goals.append(env.unwrapped.goal)
    starts, goals = np.array(starts), np.array(goals)
    for points in (starts, goals):
        assert ws.contains(points, spec).all()
        assert np.all(points[:, 0] > 0)  # in front of the body
        assert np.all(points[:, 2] <= spec.shoulder[2])  # below the shoulder
        r = np.linalg.norm(points - spec.shoulder, axis=1)
        assert np.all(r <= spec.reach - 0.02)
    distance = np.linalg.norm(goals - starts, axis=1)
    assert distance.min() >= 0.10 and distance.max() <= 0.50
    counts, _ = np.histogram(distance, bins=4, range=(0.10, 0.50))
    assert np.all(counts >= 5), counts  # spread over 10-50 cm, not bunched at one end


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(5):
        env.step(np.ones(3))
    frame = env.render()
    env.close()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.shape[0] >= 100 and frame.shape[1] >= 100
    assert frame.std() > 0 and not np.array_equal(frame, first)  # something is drawn, and it moved


def test_a_frame_redrawn_from_moved_artists_is_the_frame_drawn_afresh():
    """The renderer moves its artists from frame to frame (the arm, the hand path, the start and the goal);
    a later episode's frame must be exactly what a new renderer draws for it."""
    from assistive_arm_gym.envs.render import ArmRenderer

    spec, rng = ArmSpec(), np.random.default_rng(3)
    kept = ArmRenderer(spec)
    for _ in range(2):  # two episodes: another goal, another start, a longer path
        q, goal = rng.uniform(-0.8, 0.8, 3), rng.uniform(-0.3, 0.3, 3)
        path = np.cumsum(rng.normal(0, 0.01, (int(rng.integers(2, 30)), 3)), axis=0) + (0.3, 0.0, -0.1)
        frame = kept.draw(q, goal, path)
    assert np.array_equal(frame, ArmRenderer(spec).draw(q, goal, path))


def test_render_without_mode_warns_and_returns_none():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def _arguments_table(doc: str) -> dict:
    section = doc.split("## Arguments", 1)[1].split("##", 1)[0]
    names = {"ArmSpec": ArmSpec, "ObjectiveConfig": ObjectiveConfig, "Workspace": Workspace, "None": None}
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 4 or not cells[0].startswith("`"):
            continue
        rows[cells[0].strip("`")] = eval(cells[2].strip("`"), {"__builtins__": {}}, names)
    return rows


ENV_PAGE = Path(__file__).resolve().parents[2] / "docs" / "environment.md"


@pytest.mark.parametrize("source", ["docstring", "docs page"])
def test_arguments_tables_match_signature(source):
    """The class docstring's and the environment page's tables of arguments: names, order, defaults."""
    table = _arguments_table(AssistiveArmReachEnv.__doc__ if source == "docstring" else ENV_PAGE.read_text())
    params = {
        k: p.default
        for k, p in inspect.signature(AssistiveArmReachEnv.__init__).parameters.items()
        if k != "self" and p.kind is not p.VAR_KEYWORD
    }
    # the explicit parameters first, then every field the keyword overrides may name, with its default
    fields = {f.name: getattr(ReachConfig(), f.name) for f in dataclasses.fields(ReachConfig)}
    fields |= {f.name: getattr(ObjectiveConfig(), f.name) for f in dataclasses.fields(ObjectiveConfig)}
    assert list(table) == list(params) + list(fields)
    assert table == params | fields
    # the vector env takes the same arguments with the same defaults
    vec = inspect.signature(AssistiveArmReachVectorEnv.__init__).parameters
    for name, default in params.items():
        assert vec[name].default == default, name
    with pytest.raises(TypeError, match="did you mean 'goal_tolerance'"):
        gym.make(ENV_ID, goal_tolerence=0.02)


def test_docstring_numbers_match_the_spec(spec):
    doc = AssistiveArmReachEnv.__doc__
    for value in re.findall(r"rad \(±([0-9.]+)\)", doc):
        assert float(value) == pytest.approx(spec.max_step, abs=5e-5)
    assert f"max_episode_steps`` = {gym.spec(ENV_ID).max_episode_steps}" in doc


def test_the_environment_page_gives_every_mode_its_shape():
    from assistive_arm_gym.sim.actions import ACTION_MODES
    from assistive_arm_gym.sim.step import OBS_MODES, obs_dim

    page = ENV_PAGE.read_text()
    for mode in OBS_MODES:
        shapes = re.findall(rf'"{mode}"`[^\n]*?shape \((\d+),\)', page)
        assert shapes == [str(obs_dim(mode))], f"the page's shape of obs_mode {mode!r}: {shapes}"
        assert gym.make(ENV_ID, obs_mode=mode).observation_space.shape == (obs_dim(mode),)
    for mode in ACTION_MODES:
        assert f'`"{mode}"`' in page.split("## Action space", 1)[1].split("## Observation space", 1)[0], mode
    assert f"| Max episode steps | {gym.spec(ENV_ID).max_episode_steps} " in page


ARMS = Path(__file__).resolve().parents[2] / "examples" / "arms"


@pytest.mark.parametrize("arm", sorted(p.stem for p in ARMS.glob("*.toml")))
def test_the_drawing_axes_hold_every_example_arms_workspace(arm):
    """An arm that stands on a desk works above its shoulder: the axes must not cut its tasks off."""
    from matplotlib.figure import Figure

    from assistive_arm_gym.envs.render import setup_axes
    from assistive_arm_gym.sim.tasks import Workspace

    if arm.endswith(".calibration"):
        pytest.skip("a calibration, not an arm")
    spec = ArmSpec.from_file(ARMS / f"{arm}.toml")
    ax = Figure().add_subplot(projection="3d")
    setup_axes(ax, spec)
    ws = Workspace.for_arm(spec)
    for lim, (low, high) in zip((ax.get_xlim(), ax.get_ylim(), ax.get_zlim()), (ws.x_range, ws.y_range, ws.z_range)):
        assert lim[0] <= low and high <= lim[1], (arm, lim, (low, high))
