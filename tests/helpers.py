"""Helpers shared by the tests (import them as ``from tests.helpers import ...``)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from assistive_arm_gym import ArmSpec, inverse_kinematics
from assistive_arm_gym.sim.step import OBS_SCALE

ROOT = Path(__file__).resolve().parents[1]


def ik_policy_for(spec: ArmSpec, obs_scale: float = OBS_SCALE):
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


def run_script(name: str, *args, check: bool = True, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run a repository script (``training/moea_ffnn.py``, ...) as a user does, in a subprocess.

    ``timeout`` only catches a hung script: a --quick Ray run that takes seconds alone took over
    300 s beside a CPU hog on both cores."""
    # A wide terminal, so tyro does not wrap the error messages the tests look for.
    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.run(
        [sys.executable, str(ROOT / name), *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=timeout, env=env
    )
    if check and proc.returncode != 0:
        raise AssertionError(f"{name} exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}")
    return proc


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def mixed_actions(obs: np.ndarray, rng: np.random.Generator, policy) -> np.ndarray:
    """Even lanes drive to the goal (terminations), odd lanes wander (truncations at 200 steps)."""
    act = rng.uniform(-1, 1, size=(len(obs), 3)).astype(np.float32)
    act[::2] = policy(obs[::2])
    return act
