"""Shared helpers for the arm, env, core and controller tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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


QUICK_SEED = 3


@pytest.fixture(scope="session")
def quick_moea_run(tmp_path_factory) -> Path:
    """One ``--quick`` training run (figures included) shared by the training, report and RL tests."""
    root = Path(__file__).resolve().parents[1]
    out = tmp_path_factory.mktemp("runs") / "quick"
    cmd = [sys.executable, str(root / "training" / "moea_ffnn.py"), "--quick", "--out", str(out),
           "--seed", str(QUICK_SEED), "--no-progress"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=root, timeout=300)
    if proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    return out
