"""Shared helpers for the arm, env, core and controller tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from assistive_arm_gym import ArmSpec
from tests.helpers import ik_policy_for, run_script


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
    out = tmp_path_factory.mktemp("runs") / "quick"
    run_script("training/moea_ffnn.py", "--quick", "--out", out, "--seed", QUICK_SEED, "--no-progress")
    return out


@pytest.fixture(scope="session")
def moea_run(quick_moea_run):
    return quick_moea_run


@pytest.fixture(scope="session")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ppo"
    proc = run_script("training/rl_baseline.py", "--quick", "--out", out, "--seed", 0, "--no-progress")
    assert "run written" in proc.stdout
    return out


@pytest.fixture(scope="session")
def ppo_matched(tmp_path_factory, quick_moea_run):
    """A PPO run on DummyVecEnv with the MOEA run's tasks and wall clock (--match)."""
    out = tmp_path_factory.mktemp("runs") / "ppo_dummy"
    run_script(
        "training/rl_baseline.py",
        "--quick",
        "--out",
        out,
        "--vec",
        "dummy",
        "--profiles",
        "balanced",
        "empty_bottle",
        "--obs-mode",
        "joints",
        "--match",
        quick_moea_run,
        "--no-progress",
        "--no-tensorboard",
    )
    return out
