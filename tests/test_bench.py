"""Every benchmark runs with a tiny budget and ends with its machine-readable line (figures are
printed, never asserted)."""

from __future__ import annotations

import re

import pytest

from tests.helpers import run_script


@pytest.mark.parametrize(
    "script, args, last",
    [
        (
            "bench/rollout.py",
            ["--P", "20", "--K", "2", "--steps", "20", "--repeats", "1", "--naive-seconds", "0.2"],
            r"batched_steps_per_s=\S+ naive_steps_per_s=\S+ ratio=\S+",
        ),
        (
            "bench/ppo_sampling.py",
            ["--n-envs", "4", "--timesteps", "256"],
            r"batched_samples_per_s=\S+ dummy_samples_per_s=\S+ ratio=\S+",
        ),
        (
            "bench/search.py",
            ["--quick", "--only", "paper", "best", "nsga2_100", "--out", "{tmp}"],
            r"best_hv=0\.\d+ paper_hv=0\.\d+ strongest_single_hv=0\.\d+ best_minus_single=-?0\.\d+",
        ),
    ],
)
def test_bench_smoke(script, args, last, tmp_path):
    out = run_script(script, *(a.format(tmp=tmp_path) for a in args)).stdout.strip().splitlines()
    assert re.fullmatch(last, out[-1]), out[-1]
