"""Shared helpers for the arm, env, core and controller tests."""

from __future__ import annotations

import numpy as np
import pytest

from assistive_arm_gym import ArmSpec, inverse_kinematics


def ik_policy_for(spec: ArmSpec, obs_scale: float = 0.1):
    """A policy for ``obs_mode="joints"`` that drives the joints straight at the goal's IK solution.

    It reaches any reachable goal in a few dozen steps and lands exactly on it, which is the
    case that exercises termination, autoreset and rounding at the goal.
    """

    def policy(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        q = np.arctan2(obs[..., 3:6], obs[..., 6:9])
        hand = obs[..., 9:12] * obs_scale
        goal = hand + obs[..., 0:3] * obs_scale
        target = inverse_kinematics(goal, spec).q
        return np.clip((target - q) / spec.max_step, -1.0, 1.0)

    return policy


@pytest.fixture
def spec() -> ArmSpec:
    return ArmSpec()


@pytest.fixture
def ik_policy(spec):
    return ik_policy_for(spec)
