"""An SB3 ``VecEnv`` over the batched simulation core: N reaching arms in one numpy step.

Stable-Baselines3 does not take Gymnasium's vector envs, and its ``DummyVecEnv`` steps one
Python env per lane. :class:`ReachVecEnv` is the same thing as
``DummyVecEnv([lambda: scalarize(gymnasium.make("AssistiveArmReach-v0", **kw), weights)] * N)``
-- same observations, scalar rewards, dones, infos and random draws (lane ``i`` seeded
with ``seed + i``) -- but all lanes advance in one call of :func:`assistive_arm_gym.core.step`.

SB3 semantics, as ``DummyVecEnv``: a lane that terminates (hand within ``goal_tolerance``)
or is truncated (``max_episode_steps``) is reset within the same step; its last
observation is ``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]``
says whether it ended on the time limit only.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from . import core
from .arm import ArmSpec
from .envs.reach_env import configure, resolve_reset
from .evaluator import MAX_EPISODE_STEPS
from .tasks import Workspace
from .wrappers import OBJECTIVE_SCALES, scalar_weights

__all__ = ["ReachVecEnv"]


class ReachVecEnv(VecEnv):
    """``num_envs`` lanes of ``AssistiveArmReach-v0`` with a scalarised reward, for SB3.

    ``reward = Σ_i (weights_i / scales_i) · r_i`` with ``r`` the env's float32 vector reward
    (the weights of :func:`assistive_arm_gym.wrappers.scalar_weights`), so a profile's
    weights mean the same here as in :func:`~assistive_arm_gym.wrappers.scalarize`.
    The keyword arguments after ``max_episode_steps`` are those of ``AssistiveArmReachEnv``.

    Per-lane infos: ``is_success``, ``distance`` (m), ``objectives`` (running sums of
    f_time, f_distance, f_stability, so at an episode's end that episode's objectives),
    ``vector_reward`` (float32 (3,)), ``TimeLimit.truncated`` and, when the lane's episode
    ended, ``terminal_observation``.

    There are no per-lane env objects: ``get_attr`` returns this object's attribute for
    every lane, ``set_attr`` only sets it for all lanes at once and ``env_method`` is not
    supported. It does not render.
    """

    def __init__(
        self,
        num_envs: int = 16,
        weights: Sequence[float] = (1 / 3, 1 / 3, 1 / 3),
        max_episode_steps: int = MAX_EPISODE_STEPS,
        obs_mode: str = "paper",
        goal_tolerance: float = 0.01,
        w_end: float = 1.0,
        w_vc: float = 0.02,
        obs_scale: float = 0.1,
        spec: ArmSpec | None = None,
        workspace: Workspace | None = None,
        scales: Sequence[float] = tuple(OBJECTIVE_SCALES),
    ):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        if not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be a positive int, got {max_episode_steps!r}")
        self.max_episode_steps = int(max_episode_steps)
        self.weights = np.asarray(weights, dtype=np.float64)
        # float32 like MO-Gymnasium's LinearReward, so rewards equal DummyVecEnv's bit for bit.
        self.reward_weights = scalar_weights(self.weights, scales).astype(np.float32)
        obs_space, act_space, _ = configure(self, obs_mode, goal_tolerance, w_end, w_vc, obs_scale, spec, workspace)
        self.render_mode = None  # read by VecEnv.__init__ through get_attr
        super().__init__(int(num_envs), obs_space, act_space)
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._lanes: core.Lanes | None = None
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._actions: np.ndarray | None = None

    # ---- VecEnv API ------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        for i, seed in enumerate(self._seeds):
            if seed is not None:
                self._rngs[i] = seeding.np_random(seed)[0]
        if self._lanes is None:
            zeros = np.zeros((self.num_envs, 3))
            self._lanes = core.Lanes.start(self.spec_arm, zeros, zeros)
        self._reset_lanes(np.arange(self.num_envs), self._options)
        self._reset_seeds()
        self._reset_options()
        self._actions = None
        self.reset_infos = self._infos(np.arange(self.num_envs))
        return self._observe()

    def step_async(self, actions: np.ndarray) -> None:
        if self._lanes is None:
            raise RuntimeError("call reset() before step()")
        act = np.asarray(actions, dtype=np.float64)
        if act.shape != (self.num_envs, 3):
            raise ValueError(f"actions must have shape ({self.num_envs}, 3), got {act.shape}")
        if not np.all(np.isfinite(act)):
            raise ValueError("actions must be finite")
        self._actions = act

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() without a pending step_async()")
        lanes, act = self._lanes, self._actions
        self._actions = None
        vector_reward = np.ascontiguousarray(core.step(lanes, act, self.spec_arm, self.cfg).T, dtype=np.float32)
        # vecdot runs np.dot's kernel per row: the same float32 sum as LinearReward's np.dot.
        rewards = np.vecdot(vector_reward, self.reward_weights)
        terminated = lanes.done.copy()
        self._elapsed += 1
        truncated = (self._elapsed >= self.max_episode_steps) & ~terminated
        dones = terminated | truncated
        obs = self._observe()
        infos = self._infos(np.arange(self.num_envs))
        for info, vr, tr in zip(infos, vector_reward, truncated.tolist()):
            info["vector_reward"] = vr
            info["TimeLimit.truncated"] = tr
        ended = np.flatnonzero(dones)
        if len(ended):
            for i in ended:
                infos[i]["terminal_observation"] = obs[i].copy()
            self._reset_lanes(ended, [None] * len(ended))
            obs[ended] = self._observe()[ended]
            fresh = self._infos(ended)
            for j, i in enumerate(ended):
                self.reset_infos[i] = fresh[j]
        return obs, rewards, dones, infos

    def close(self) -> None:
        self._lanes = None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if len(list(self._get_indices(indices))) != self.num_envs:
            raise ValueError(f"the lanes of ReachVecEnv share their attributes; set {attr_name!r} for all lanes (indices=None)")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise NotImplementedError(
            f"ReachVecEnv has no per-lane env objects to call {method_name!r} on; "
            "use DummyVecEnv of gymnasium.make('AssistiveArmReach-v0') envs for that"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

    # ---- helpers ---------------------------------------------------------------------------
    def _reset_lanes(self, idx: np.ndarray, options: list[dict | None]) -> None:
        starts = [resolve_reset(self._rngs[i], opt, self.spec_arm, self.workspace, self.cfg.goal_tolerance)
                  for i, opt in zip(idx, options)]
        qs, goals = zip(*starts)
        self._lanes.put(idx, core.Lanes.start(self.spec_arm, np.array(qs), np.array(goals)))
        self._elapsed[idx] = 0

    def _observe(self) -> np.ndarray:
        return np.ascontiguousarray(core.observe(self._lanes, self.obs_mode, self.cfg))

    def _infos(self, idx: np.ndarray) -> list[dict]:
        lanes = self._lanes
        # tolist() converts to Python bools and floats in one call per field (the hot path).
        return [
            {"is_success": done, "distance": dist, "objectives": tuple(objectives)}
            for done, dist, objectives in zip(lanes.done[idx].tolist(), lanes.dist[idx].tolist(),
                                              lanes.objectives[:, idx].T.tolist())
        ]
