"""Shared helpers for the arm, env, core and controller tests."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
from filelock import FileLock
from hypothesis import settings

from assistive_arm_gym import ArmSpec
from tests.helpers import ik_policy_for, run_script


@pytest.fixture
def spec() -> ArmSpec:
    return ArmSpec()


@pytest.fixture
def ik_policy(spec):
    return ik_policy_for(spec)


# The default run draws the same hypothesis cases every time, so a red CI is a change's doing, not a new draw;
# HYPOTHESIS_PROFILE=explore draws fresh cases (and keeps the failures it finds in .hypothesis/).
settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture(scope="session", autouse=True)
def _field_cache(tmp_path_factory, worker_id) -> Path:
    """Clearance fields are cached under the session's temporary root (shared by the xdist workers and the
    commands the tests run), never in the user's ~/.cache."""
    root = tmp_path_factory.getbasetemp()
    path = (root if worker_id == "master" else root.parent) / "field-cache"
    os.environ["ASSISTIVE_ARM_CACHE"] = str(path)
    return path


QUICK_SEED = 3


def shared_run(tmp_path_factory, worker_id: str, name: str, make: Callable[[Path], object]) -> Path:
    """A run directory made once per test session, however many xdist workers ask for it: the first makes it
    (under a file lock), the others wait and read it. Tests read a shared run and write only into their own
    ``tmp_path``."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if worker_id != "master" else base  # the session's directory, shared by its workers
    out, done = root / "shared" / name, root / "shared" / f"{name}.done"
    out.parent.mkdir(exist_ok=True)
    with FileLock(str(root / "shared" / f"{name}.lock")):
        if not done.is_file():
            make(out)
            done.touch()
    return out


@pytest.fixture(scope="session")
def quick_moea_run(tmp_path_factory, worker_id) -> Path:
    """One ``--quick`` training run (figures included) shared by the training, report and RL tests."""
    return shared_run(
        tmp_path_factory,
        worker_id,
        "quick",
        lambda out: run_script("training/moea_ffnn.py", "--quick", "--out", out, "--seed", QUICK_SEED, "--no-progress"),
    )


@pytest.fixture(scope="session")
def moea_run(quick_moea_run):
    return quick_moea_run


def _ppo(out: Path) -> None:
    proc = run_script("training/rl_baseline.py", "--quick", "--out", out, "--seed", 0, "--no-progress")
    assert "run written" in proc.stdout


@pytest.fixture(scope="session")
def ppo_run(tmp_path_factory, worker_id):
    return shared_run(tmp_path_factory, worker_id, "ppo", _ppo)


@pytest.fixture(scope="session")
def ppo_matched(tmp_path_factory, worker_id, quick_moea_run):
    """A PPO run on DummyVecEnv with the MOEA run's tasks and wall clock (--match)."""
    args = ("--vec", "dummy", "--profiles", "balanced", "empty_bottle", "--obs-mode", "joints", "--match", quick_moea_run)
    return shared_run(
        tmp_path_factory,
        worker_id,
        "ppo_dummy",
        lambda out: run_script("training/rl_baseline.py", "--quick", "--out", out, *args, "--no-progress", "--no-tensorboard"),
    )
