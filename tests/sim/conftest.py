"""Fixtures of the simulation tests."""

from __future__ import annotations

import pytest

from assistive_arm_gym.sim import field


@pytest.fixture
def small_fields(monkeypatch, tmp_path):
    """Small grids (fast to build) in a cache of the test's own; a new process's memory each time."""
    monkeypatch.setattr(field, "VERTICES", {0: 1, 1: 64, 2: 4096, 3: 32768})
    monkeypatch.setenv("ASSISTIVE_ARM_CACHE", str(tmp_path))
    monkeypatch.setattr(field, "_FIELDS", {})
    monkeypatch.setattr(field, "_LAST", [(None, None, None)])
    monkeypatch.setattr(field, "_LOOKED", {})
    return tmp_path
