"""``AssistiveArmReach-v0``: the paper's arm reaching a goal, with a vector reward."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from .. import core
from ..arm import ArmSpec, inverse_kinematics
from ..evaluator import MAX_EPISODE_STEPS
from ..tasks import Task, Workspace, check_reachable, paper_task, sample_tasks

__all__ = ["AssistiveArmReachEnv", "AssistiveArmReachVectorEnv", "configure", "make_spaces", "resolve_reset"]


def make_spaces(spec: ArmSpec, cfg: core.ObjectiveConfig, obs_mode: str):
    """Single-lane observation, action and reward spaces for ``obs_mode``."""
    core.obs_dim(obs_mode)  # raises on an unknown mode
    err = 2.0 * spec.reach / cfg.obs_scale
    hand = (np.linalg.norm(spec.shoulder) + spec.reach) / cfg.obs_scale
    if obs_mode == "paper":
        high = np.full(3, err)
    else:
        high = np.concatenate([np.full(3, err), np.ones(6), np.full(3, hand)])
    obs = spaces.Box(-high, high, dtype=np.float64)
    act = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    # Per-step costs: time 1; distance <= 2 |step|; stability <= 2 |step| / dt * (2 + w_end) + w_vc.
    step_max = 2.0 * spec.max_step * spec.reach
    rew_low = -np.array([1.0, 2 * step_max, 2 * step_max / spec.dt * (2 + cfg.w_end) + cfg.w_vc], dtype=np.float32) * 1.01
    rew_high = np.array([0.0, 0.0, cfg.w_end * 2 * step_max / spec.dt], dtype=np.float32) * 1.01
    rew = spaces.Box(rew_low, rew_high, dtype=np.float32)
    return obs, act, rew


def _check_start_q(start_q, spec: ArmSpec, what: str) -> np.ndarray:
    q = np.asarray(start_q, dtype=np.float64)
    if q.shape != (3,):
        raise ValueError(f"{what} must be 3 joint angles in radians, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what} must be finite, got {q}")
    lim = spec.qlim
    if np.any(q < lim[:, 0]) or np.any(q > lim[:, 1]):
        raise ValueError(f"{what} {q.tolist()} rad is outside the joint limits {lim.tolist()} rad")
    return q


def configure(target, obs_mode: str, goal_tolerance: float, w_end: float, w_vc: float, obs_scale: float,
              spec: ArmSpec | None, workspace: Workspace | None):
    """Set ``spec_arm``, ``cfg``, ``workspace``, ``obs_mode`` on an env-like ``target``; return its
    single-lane (observation, action, reward) spaces. Shared by every env over the core."""
    target.spec_arm = spec or ArmSpec()
    target.cfg = core.ObjectiveConfig(goal_tolerance=goal_tolerance, w_end=w_end, w_vc=w_vc, obs_scale=obs_scale)
    target.workspace = workspace or Workspace()
    target.obs_mode = obs_mode
    return make_spaces(target.spec_arm, target.cfg, obs_mode)


def resolve_reset(
    rng: np.random.Generator, options: dict | None, spec: ArmSpec, workspace: Workspace, tolerance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Start joint angles and goal for one reset, from ``options`` or sampled with ``rng``."""
    options = dict(options or {})
    known = {"start_q", "start", "goal", "task"}
    unknown = set(options) - known
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; known: {sorted(known)}")
    if "start_q" in options and "start" in options:
        raise ValueError("give the start either as joint angles 'start_q' or as a hand position 'start', not both")
    task = options.get("task")
    if task is not None:
        if isinstance(task, str):
            task = paper_task(task, spec)
        if not isinstance(task, Task):
            raise ValueError(f"option 'task' must be 'P1', 'P2' or a Task, got {task!r}")
    sampled = None
    if task is None and ("goal" not in options or ("start_q" not in options and "start" not in options)):
        sampled = sample_tasks(rng, 1, spec, workspace)[0]
    if "start_q" in options:
        q = _check_start_q(options["start_q"], spec, "start_q")
    elif "start" in options:
        hand = check_reachable(options["start"], spec, "start")
        q = inverse_kinematics(hand, spec).q
    elif task is not None:  # a user's Task is checked like explicit options
        q = _check_start_q(task.start_q, spec, "task start_q")
    else:
        q = np.asarray(sampled.start_q, dtype=np.float64)
    if "goal" in options:
        goal = check_reachable(options["goal"], spec, "goal")
    elif task is not None:
        goal = check_reachable(task.goal, spec, "task goal")
    else:
        goal = np.asarray(sampled.goal, dtype=np.float64)
    lanes = core.Lanes.start(spec, q[None], goal[None])
    if lanes.dist[0] <= tolerance:
        raise ValueError(f"the start is already within the goal tolerance ({tolerance} m) of the goal {goal.tolist()}")
    return q, goal


class AssistiveArmReachEnv(gym.Env):
    """
    ## Description
    The 3-DOF assistive arm of the paper (D-H Table 1, 54 cm arm) moves its hand from a
    start to a goal position. The three objectives of the paper (eq. 5-7) come back as a
    vector reward, so a multi-objective learner sees time, distance and stability apart;
    single-objective learners use :func:`assistive_arm_gym.wrappers.scalarize`.

    The arm is kinematic: an action is a joint-angle increment, applied within the joint
    limits; the simulation core (:mod:`assistive_arm_gym.core`) holds the step, the
    objectives and the termination, shared with the vector env and the population evaluator.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``; joint increment ``Δq_i = clip(a_i, -1, 1) · max_joint_speed · dt``.

    | Num | Action                        | Min | Max | Unit after scaling |
    |-----|-------------------------------|-----|-----|--------------------|
    | 0   | shoulder θ1 increment         | -1  | 1   | rad (±0.0785)      |
    | 1   | upper arm θ2 increment        | -1  | 1   | rad (±0.0785)      |
    | 2   | lower arm θ3 increment        | -1  | 1   | rad (±0.0785)      |

    ## Observation Space
    ``obs_mode="paper"`` (default): the paper's controller input, goal minus hand, divided
    by ``obs_scale`` (0.1 m, so 1.0 reads as 10 cm); ``Box`` of float64, shape (3,).
    ``obs_mode="joints"``: 12 values for RL.

    | Num | Observation                      | Mode          | Unit            |
    |-----|----------------------------------|---------------|-----------------|
    | 0-2 | (goal - hand) x, y, z            | paper, joints | m / obs_scale   |
    | 3-5 | sin θ1, sin θ2, sin θ3           | joints        | -               |
    | 6-8 | cos θ1, cos θ2, cos θ3           | joints        | -               |
    | 9-11| hand x, y, z                     | joints        | m / obs_scale   |

    ## Rewards
    A float32 vector ``r_t = -(time_t, distance_t, stability_t)`` (``reward_space``,
    ``reward_dim = 3``), with ``p_t`` the hand after the step, ``δ_t = p_t - p_{t-1}``,
    ``e_t = |goal - p_t|``, ``v_t = |δ_t| / dt``::

        time_t      = 1
        distance_t  = |δ_t| - (e_{t-1} - e_t)
        stability_t = |δ_t - δ_{t-1}| / dt + w_end · (v_t - v_{t-1}) + w_vc · [speed trend flips]

    Summed over an episode: ``-Σ r_t = (f_time, f_distance, f_stability)`` with
    ``f_time = n_steps`` (eq. 5), ``f_distance = path length - straight line + final
    distance`` (eq. 6) and ``f_stability = Σ|a| dt + w_end · arrival speed + w_vc · n_vc``
    (eq. 7). ``info["objectives"]`` holds the running sums as floats, so on the last step of
    an episode it holds that episode's objectives.

    ## Starting State
    At rest. Without options, the start and goal are drawn with ``self.np_random`` from
    :class:`assistive_arm_gym.tasks.Workspace`: hand in front of the body (x > 0), below
    the shoulder, at least 2 cm inside the reach, start-goal distance 10-50 cm. Options:
    ``start_q`` (3 joint angles, rad) or ``start`` (hand position, m, solved by IK),
    ``goal`` (hand position, m), ``task`` (``"P1"``/``"P2"`` of Table 3, or a ``Task``).

    ## Episode End
    Termination: the hand is within ``goal_tolerance`` of the goal (``info["is_success"]``).
    Truncation: ``max_episode_steps`` = 200 steps (10 s) from ``register``.

    ## Arguments

    | Parameter        | Type            | Default   | Description                                        |
    |------------------|-----------------|-----------|----------------------------------------------------|
    | `obs_mode`       | str             | `"paper"` | `"paper"` (goal - hand) or `"joints"` (12 values)  |
    | `goal_tolerance` | float           | `0.01`    | reach radius around the goal, m                    |
    | `w_end`          | float           | `1.0`     | weight of the arrival speed in f_stability         |
    | `w_vc`           | float           | `0.02`    | cost of one velocity change in f_stability, m/s    |
    | `obs_scale`      | float           | `0.1`     | positions in the observation are divided by it, m  |
    | `spec`           | ArmSpec or None | `None`    | the arm; `None` is the paper's `ArmSpec()`         |
    | `workspace`      | Workspace/None  | `None`    | where resets sample; `None` is `Workspace()`       |
    | `render_mode`    | str or None     | `None`    | `"rgb_array"` or `"human"`                         |

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        obs_mode: str = "paper",
        goal_tolerance: float = 0.01,
        w_end: float = 1.0,
        w_vc: float = 0.02,
        obs_scale: float = 0.1,
        spec: ArmSpec | None = None,
        workspace: Workspace | None = None,
        render_mode: str | None = None,
    ):
        self.observation_space, self.action_space, self.reward_space = configure(
            self, obs_mode, goal_tolerance, w_end, w_vc, obs_scale, spec, workspace)
        self.reward_dim = 3
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self.spec_arm.dt))
        self._lanes: core.Lanes | None = None
        self._path: list[np.ndarray] = []
        self._renderer = None

    def step(self, action):
        if self._lanes is None:
            raise RuntimeError("call reset() before step()")
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {act.shape}")
        if not np.all(np.isfinite(act)):
            raise ValueError(f"action must be finite, got {act}")
        reward = core.step(self._lanes, act[None], self.spec_arm, self.cfg)[:, 0].astype(np.float32)
        terminated = bool(self._lanes.done[0])
        self._path.append(self._lanes.hand[:, 0].copy())
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), reward, terminated, False, self._get_info()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        q, goal = resolve_reset(self.np_random, options, self.spec_arm, self.workspace, self.cfg.goal_tolerance)
        self._lanes = core.Lanes.start(self.spec_arm, q[None], goal[None])
        self._path = [self._lanes.hand[:, 0].copy()]
        if self.render_mode == "human":
            self.render()
        return self._get_obs(), self._get_info()

    def _get_obs(self) -> np.ndarray:
        return core.observe(self._lanes, self.obs_mode, self.cfg)[0].copy()

    def _get_info(self) -> dict:
        lanes = self._lanes
        return {
            "is_success": bool(lanes.done[0]),
            "distance": float(lanes.dist[0]),
            "objectives": tuple(float(v) for v in lanes.objectives[:, 0]),
            "q": lanes.q[:, 0].copy(),
            "hand": lanes.hand[:, 0].copy(),
        }

    @property
    def q(self) -> np.ndarray:
        """Current joint angles (rad)."""
        return self._lanes.q[:, 0].copy()

    @property
    def goal(self) -> np.ndarray:
        """Current goal (m)."""
        return self._lanes.goal[:, 0].copy()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human' to gymnasium.make")
            return None
        from ..render import ArmRenderer  # lazy: matplotlib only when drawing

        if self._renderer is None:
            self._renderer = ArmRenderer(self.spec_arm, human=self.render_mode == "human")
        return self._renderer.draw(self.q, self.goal, np.array(self._path))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class AssistiveArmReachVectorEnv(VectorEnv):
    """N lanes of :class:`AssistiveArmReachEnv` in one batched core (``gymnasium.make_vec``).

    Behaves as ``SyncVectorEnv`` of N single envs with next-step autoreset: lane i is seeded
    with ``seed + i``, rewards have shape (N, 3), ``max_episode_steps`` truncates per lane.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int = MAX_EPISODE_STEPS,
        obs_mode: str = "paper",
        goal_tolerance: float = 0.01,
        w_end: float = 1.0,
        w_vc: float = 0.02,
        obs_scale: float = 0.1,
        spec: ArmSpec | None = None,
        workspace: Workspace | None = None,
        render_mode: str | None = None,
    ):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if render_mode is not None:
            raise ValueError("the batched vector env does not render; use gymnasium.make for pictures")
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        obs, act, rew = configure(self, obs_mode, goal_tolerance, w_end, w_vc, obs_scale, spec, workspace)
        self.single_observation_space, self.single_action_space = obs, act
        self.observation_space = gym.vector.utils.batch_space(obs, num_envs)
        self.action_space = gym.vector.utils.batch_space(act, num_envs)
        self.reward_space = spaces.Box(np.tile(rew.low, (num_envs, 1)), np.tile(rew.high, (num_envs, 1)), dtype=np.float32)
        self.single_reward_space = rew
        self.reward_dim = 3
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._lanes: core.Lanes | None = None
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _reset_lanes(self, idx: np.ndarray, options: dict | None) -> None:
        qs, goals = zip(*(resolve_reset(self._rngs[i], options, self.spec_arm, self.workspace, self.cfg.goal_tolerance) for i in idx))
        fresh = core.Lanes.start(self.spec_arm, np.array(qs), np.array(goals))
        self._lanes.put(idx, fresh)
        self._elapsed[idx] = 0

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            seeds = list(seed) if isinstance(seed, (list, tuple)) else [seed + i for i in range(self.num_envs)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"expected {self.num_envs} seeds, got {len(seeds)}")
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        if self._lanes is None:
            self._lanes = core.Lanes.start(self.spec_arm, np.zeros((self.num_envs, 3)), np.zeros((self.num_envs, 3)))
        self._reset_lanes(np.arange(self.num_envs), options)
        self._autoreset[:] = False
        return self._get_obs(), self._get_info()

    def step(self, actions):
        if self._lanes is None:
            raise RuntimeError("call reset() before step()")
        act = np.asarray(actions, dtype=np.float64)
        if act.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3), got {act.shape}")
        if not np.all(np.isfinite(act)):
            raise ValueError("actions must be finite")
        restart = np.flatnonzero(self._autoreset)
        if len(restart):
            act = act.copy()
            act[restart] = 0.0
            self._lanes.done[restart] = True  # freeze them for this step, then reset below
        reward = core.step(self._lanes, act, self.spec_arm, self.cfg).T.astype(np.float32)
        terminated = self._lanes.done.copy()
        self._elapsed += 1
        truncated = self._elapsed >= self.max_episode_steps
        if len(restart):
            self._reset_lanes(restart, None)
            reward[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
        self._autoreset = terminated | truncated
        return self._get_obs(), reward, terminated, truncated, self._get_info()

    def _get_obs(self) -> np.ndarray:
        return np.ascontiguousarray(core.observe(self._lanes, self.obs_mode, self.cfg))

    def _get_info(self) -> dict:
        n = self.num_envs
        ones = np.ones(n, dtype=bool)
        lanes = self._lanes
        return {
            "is_success": lanes.done.copy(), "_is_success": ones,
            "distance": lanes.dist.copy(), "_distance": ones,
            "objectives": lanes.objectives.T.copy(), "_objectives": ones,
        }
