"""Every benchmark runs with a tiny budget and ends with its machine-readable line (figures are
printed, never asserted)."""

from __future__ import annotations

import importlib.util
import os
import pickle
import re
import shutil
import subprocess
import sys

import pytest

from tests.helpers import run_script


@pytest.mark.parametrize(
    "script, args, last",
    [
        (
            "bench/rollout.py",
            [
                "--P",
                "20",
                "--K",
                "2",
                "--steps",
                "20",
                "--repeats",
                "1",
                "--naive-seconds",
                "0.2",
                "--scene",
                "examples/scenes/table.toml",
                "--docs",
                "{tmp}/performance.md",
            ],
            r"batched_steps_per_s=\S+ naive_steps_per_s=\S+ ratio=\S+",
        ),
        (
            "bench/hostile.py",
            ["--quick", "--docs", "{tmp}/hostile.md"],
            r"cases=3 one_line_exit_2=3 api_value_errors=0 tracebacks=0 max_seconds=\d+\.\d+",
        ),
        pytest.param(
            "bench/gui_speed.py",
            ["--members", "50", "--repeats", "1", "--docs", "{tmp}/gui_speed.md"],
            r"members=50 first_draw_s=\d+\.\d+ redraw_s=\d+\.\d+ frames_shown=\d+/\d+ frame_ms_median=\S+ frame_ms_p95=\S+",
            marks=[
                pytest.mark.skipif(
                    shutil.which("chromium") is None or importlib.util.find_spec("viser") is None,
                    reason="needs chromium and [gui]",
                ),
                pytest.mark.slow,  # 27 s; the GUI's own tests drive the same page in chromium by default
            ],
        ),
        ("bench/render.py", ["--quick"], r"first_frame_ms=\d+\.\d frame_ms=\d+\.\d frames_per_s=\d+\.\d"),
        (
            "bench/ppo_sampling.py",
            ["--n-envs", "4", "--timesteps", "256"],
            r"batched_samples_per_s=\S+ dummy_samples_per_s=\S+ ratio=\S+",
        ),
        (
            "bench/search.py",
            ["--quick", "--only", "paper", "best", "best_push", "nsga2_100", "--seeds", "0", "1", "--out", "{tmp}"],
            r"best_hv=0\.\d+ paper_hv=0\.\d+ strongest_single_hv=0\.\d+ best_minus_single=-?0\.\d+",
        ),
        (
            "bench/search.py",
            ["--quick", "--overhead"],
            r"overhead 'best preset, 0\.05 min': workers_idle=-?\d\.\d+ main_cpu_share=\d\.\d+ wall_s=\d+\.\d",
        ),
        (
            "bench/profile_search.py",
            ["--quick", "--rows", "5"],
            r"profiled_s=\d+\.\d top=.+",
        ),
        (
            "bench/search_loop.py",  # this checkout against itself: the same search, so the same front
            ["--quick", "--presets", "paper", "--seeds", "0", "--old", ".", "--docs", "{tmp}/loop.md"],
            r"paper_wall_ratio=\d+\.\d+ paper_waiting_share=0\.\d+ best_wall_ratio=nan fronts_identical=1/1",
        ),
        (
            "bench/moea_vs_rl.py",
            ["--quick", "--seeds", "0", "--out", "{tmp}", "--docs", "{tmp}/page.md"],
            r"moea_picks_hv=0\.\d+ rl_hv=0\.\d+ reference_hv=0\.\d+ seeds=1",
        ),
        (
            "bench/live.py",
            ["--quick", "--seeds", "0", "--tasks", "2", "--out", "{tmp}", "--docs", "{tmp}/live.md"],
            r"sim_success=[01]\.\d+ live_success=[01]\.\d+ worst_live_hand_error_mm=\d+\.\d",
        ),
        pytest.param(
            "bench/ray_scaling.py",
            ["--quick"],
            r"local_island_gens_per_s=\S+ ray1_island_gens_per_s=\S+ ray2_island_gens_per_s=\S+ ray_migration_ms=\S+",
            marks=[
                pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="the [distributed] extra is not installed"),
                pytest.mark.xdist_group("ray"),  # with the other tests that start a Ray runtime
                pytest.mark.slow,  # 31 s on the Ray tests' one worker; tests/moea/test_ray.py runs Ray by default
            ],
        ),
    ],
)
def test_bench_smoke(script, args, last, tmp_path):
    out = run_script(script, *(a.format(tmp=tmp_path) for a in args)).stdout.strip().splitlines()
    assert re.fullmatch(last, out[-1]), out[-1]
    if script == "bench/rollout.py":  # the scene's clearance, timed beside the step without it, and the page
        assert re.fullmatch(r"scene_clearance_share=-?\d+(\.\d+)?(e-?\d+)?", out[-3]), out[-3]
        page = (tmp_path / "performance.md").read_text()
        assert "Regenerate: `python bench/rollout.py --P 20" in page and "| the clearance in scene `table`" in page
    if script == "bench/moea_vs_rl.py":  # the page and its learning-curve figure beside it
        assert (tmp_path / "page.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "](page.png)" in (tmp_path / "page.md").read_text()
    if script == "bench/search.py" and "--overhead" not in args:  # two seeds: each method paired with best
        md = (tmp_path / "search.md").read_text()
        paired = r"[+-]0\.\d{4} / [+-]0\.\d{4} \| [+-]0\.\d{4} \[[+-]\d\.\d{4}, [+-]\d\.\d{4}\]"
        assert re.search(rf"\| nsga2_100 \| {paired} \| {paired} \|", md), md  # final HV, then held-out HV
        assert "| best_push | " in md and "then CMA-ES end push 11/31/11 x 32" in md, md
        # each search's result was kept as it ended: the same command again runs none and writes the same table
        again = run_script(script, *(a.format(tmp=tmp_path) for a in args)).stdout
        assert again.count("kept from an earlier bench") == 8, again
        md_again = (tmp_path / "search.md").read_text()
        assert md_again.startswith(md) and "Taken from an earlier bench with the same code" in md_again
        kept = sorted((tmp_path / "runs").glob("best-seed1-*.pkl"))
        assert len(kept) == 1, kept
        before = kept[0].stat().st_mtime_ns
        rerun = run_script(script, *(a.format(tmp=tmp_path) for a in args), "--only", "best", "--rerun").stdout
        assert "kept" not in rerun and "best         seed 1: HV" in rerun, rerun
        assert kept[0].stat().st_mtime_ns > before  # --rerun kept the new result


def test_quality_bench_judges_a_gentle_run_beside_the_paper_preset(moea_run, ppo_run, tmp_path):
    gentle = tmp_path / "gentle"
    run_script("training/moea_ffnn.py", "--preset", "gentle", "--quick", "--out", gentle, "--no-progress", "--no-figures")
    out = tmp_path / "q"
    args = ("bench/quality.py", gentle, "--paper", moea_run, "--ppo", ppo_run, "--heldout", 30, "--out", out)
    lines = run_script(*args).stdout.strip().splitlines()
    m = re.fullmatch(
        r"min_pick_success=(\S+) front_hv=(\S+) reference_hv=(\S+) glass_peak_accel_ratio=(\S+) glass_arrival_speed=(\S+)",
        lines[-1],
    )
    assert m, lines[-1]
    success, front_hv, ref_hv, ratio, arrival = map(float, m.groups())
    assert 0 <= success <= 1 and 0 <= front_hv <= 1 and 0 < ref_hv <= 1 and ratio > 0 and arrival >= 0
    md = (out / "quality.md").read_text()
    assert md.count("| reference: ") == 2 and "(gentle)" in md  # the gentle run, the paper run, each one's reference
    assert (out / "quality.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_validation_floor_bench_remakes_the_picks_and_stamps_its_page(moea_run, tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "seed0").symlink_to(moea_run, target_is_directory=True)
    page = tmp_path / "floor.md"
    run_script("bench/validation_floor.py", sweep, "--docs", page)
    md = page.read_text()
    assert "the runs' machine: " in md and "unknown" not in md.splitlines()[2] and f"--docs {page}`" in md
    assert re.search(r"## `sweep`: preset `\w+`, seeds \[\d+\]", md) and md.count(" of 4 |") == 9  # 9 floors, 4 picks each
    empty = run_script("bench/validation_floor.py", tmp_path / "none", check=False)
    assert empty.returncode != 0 and "holds no finished run" in empty.stderr


def test_a_kept_search_result_is_taken_only_for_the_same_search(tmp_path, capsys):
    from bench.search import keep, kept_result, methods, search_key

    best = methods(4000)["best"]
    key = search_key(best, 0, 2, 20)
    assert key == search_key(best, 0, 2, 20)  # the same search, the same key
    assert len({key, search_key(best, 1, 2, 20), search_key(best, 0, 16, 20), search_key(methods(8000)["best"], 0, 2, 20)}) == 4

    path = tmp_path / "best-seed0.pkl"
    assert kept_result(path, "k") is None  # nothing kept yet
    keep(path, "k", {"hv": [0.5]})
    assert kept_result(path, "k") == {"hv": [0.5]}
    assert kept_result(path, "other settings") is None
    path.write_bytes(pickle.dumps({"key": "k"}))  # the key but no result
    assert kept_result(path, "k") is None
    path.write_bytes(b"not a pickle")
    assert kept_result(path, "k") is None
    assert "not a kept result" in capsys.readouterr().out


HELP_DRIVER = """
import contextlib, io, runpy, sys
for script in sys.argv[1:]:
    sys.argv = [script, "--help"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        runpy.run_path(script, run_name="__main__")
    print(f"=== {script}\\n{out.getvalue()}")
"""


def test_every_bench_has_help_without_none_placeholders():
    from tests.helpers import ROOT

    scripts = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "bench").glob("*.py"))
    proc = subprocess.run(
        [sys.executable, "-c", HELP_DRIVER, *scripts],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "COLUMNS": "200"},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    pages = dict(part.split("\n", 1) for part in proc.stdout.split("=== ")[1:])
    assert sorted(pages) == scripts
    for script, text in pages.items():
        assert "usage:" in text and "--help" in text, script
        assert "{None}" not in text, f"{script} --help shows tyro's {{None}}|... for an optional value"
