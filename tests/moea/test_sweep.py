"""training/sweep.py on the local backend: one run per seed, sweep.md over seeds, finished runs reused."""

from __future__ import annotations

import json

import numpy as np
from scipy import stats

from assistive_arm_gym.commands.sweep import main as sweep_main
from assistive_arm_gym.evaluation.indicators import hypervolume
from assistive_arm_gym.report.data import collect_run_data
from tests.helpers import read_csv, run_script


def test_sweep_writes_one_run_per_seed_and_the_table(tmp_path):
    out = tmp_path / "sweep"
    proc = run_script("training/sweep.py", "--seeds", "0", "1", "--quick", "--out", out, "--no-figures")
    assert "sweep.md written (2 runs" in proc.stdout and "[2/2] seed 1" in proc.stderr
    rows = json.loads((out / "sweep.json").read_text())["rows"]
    assert [r["seed"] for r in rows] == [0, 1]
    for r in rows:  # every figure comes from the seed's own run directory
        run = out / f"seed{r['seed']}"
        cfg = json.loads((run / "config.json").read_text())
        assert cfg["config"]["seed"] == r["seed"] and cfg["config"]["preset"] == "best"
        front = read_csv(run / "front.csv")
        F = np.array([[float(x[k]) for k in ("f_time", "f_distance", "f_stability")] for x in front])
        assert r["front"] == len(front) and np.isclose(r["hv"], hypervolume(F))
        selected = json.loads((run / "selected.json").read_text())
        assert r["picks"] == {k: v["heldout_success"] for k, v in selected.items()}
    md = (out / "sweep.md").read_text()
    hv = np.array([r["hv"] for r in rows])
    half = stats.t.ppf(0.975, len(hv) - 1) * hv.std(ddof=1) / np.sqrt(len(hv))  # the 95 % t-interval over seeds
    low, high = max(hv.mean() - half, 0.0), min(hv.mean() + half, 1.0)  # a hypervolume lies in [0, 1]
    line = f"| hypervolume, training tasks | {hv.mean():.4f} [{low:.4f}, {high:.4f}] | {hv.min():.4f} |"
    assert line in md and "\n| 1 | " in md and "seeds [0, 1]" in md and "commit `" in md
    reach = [r["balanced_p1_p2"] for r in rows if r["balanced_p1_p2"] is not None]
    if reach:
        assert f"| balanced pick reaches P1 and P2 | {sum(reach)} of {len(reach)} seeds |" in md
    assert (out / "figures" / "hypervolume.png").read_bytes()[:4] == b"\x89PNG"
    # run again: the finished runs are reused, not trained again
    before = {s: (out / f"seed{s}" / "front.csv").stat().st_mtime_ns for s in (0, 1)}
    page = tmp_path / "docs" / "results" / "sweep_quick.md"
    argv = ["--seeds", "0", "1", "--quick", "--out", str(out), "--no-figures", "--no-progress", "--docs", str(page)]
    assert sweep_main(argv) == 0
    assert before == {s: (out / f"seed{s}" / "front.csv").stat().st_mtime_ns for s in (0, 1)}
    # published as a docs page: the same table, its figure beside it, the command that makes it named on it
    text = page.read_text()
    assert line in text and "(sweep_quick.png)" in text and page.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert f"Regenerate: `assistive-arm sweep --seeds 0 1 --quick --out {out} --no-figures --docs {page}`" in text


def test_sweep_resumes_an_interrupted_seed(tmp_path):
    out = tmp_path / "sweep"
    args = ("--quick", "--seed", "2", "--preset", "best", "--no-progress")
    stopped = run_script("training/moea_ffnn.py", *args, "--out", out / "seed2", "--stop-after", "3", check=False)
    assert stopped.returncode == 130, stopped.stderr
    assert not (out / "seed2" / "front.csv").exists()
    proc = run_script("training/sweep.py", "--seeds", "2", "--quick", "--out", out, "--no-figures")
    assert "seed 2: interrupted" in proc.stderr and (out / "seed2" / "front.csv").is_file()
    whole = tmp_path / "whole"
    run_script("training/moea_ffnn.py", *args, "--out", whole, "--no-figures")
    assert (out / "seed2" / "front.csv").read_bytes() == (whole / "front.csv").read_bytes()
    # the best preset's islands rank on pairs: the summary and the figures' island labels say so
    assert "ranking on ['td', 'ds', 'ts']" in (whole / "summary.md").read_text()
    assert collect_run_data(whole).strategies == ["sbx_pm1, ranks on td", "sbx_pm1, ranks on ds", "sbx_pm1, ranks on ts"]


def test_sweep_bad_input(tmp_path, capsys):
    assert sweep_main(["--seeds", "0", "0", "--quick", "--out", str(tmp_path)]) == 2
    assert "repeats a seed" in capsys.readouterr().err
    assert sweep_main(["--seeds", "0", "--quick", "--out", str(tmp_path), "--seed", "3"]) == 2
    assert "--seed is the sweep's to set" in capsys.readouterr().err
    assert sweep_main(["--seeds", "0", "--out", str(tmp_path), "--ray-address", "auto"]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err


def test_ray_backend_without_ray_says_how_to_install(tmp_path, capsys, monkeypatch):
    import sys

    from assistive_arm_gym.commands.train import main as train_main

    monkeypatch.setitem(sys.modules, "ray", None)  # as if the [distributed] extra were not installed
    out = tmp_path / "r"
    assert train_main(["--quick", "--out", str(out), "--backend", "ray", "--no-progress"]) == 2
    assert "pip install -e '.[distributed]'" in capsys.readouterr().err
    assert not (out / "config.json").exists() and not (out / "checkpoint.pkl").exists()  # nothing written
    assert sweep_main(["--seeds", "0", "--quick", "--out", str(tmp_path / "s"), "--backend", "ray"]) == 2
    assert "pip install -e '.[distributed]'" in capsys.readouterr().err


def test_a_sweep_passes_the_scene_to_every_seed(tmp_path):
    from assistive_arm_gym.moea.sweep import sweep_configs

    table = "examples/scenes/table.toml"
    cfgs = sweep_configs([0, 1], "paper", tmp_path, True, ["--scene", table])
    assert [(c.seed, c.scene, c.out) for c in cfgs] == [(0, table, str(tmp_path / "seed0")), (1, table, str(tmp_path / "seed1"))]
    scene = sweep_configs([3], "scene", tmp_path, False, [])[0]
    assert scene.scene.endswith("examples/scenes/table.toml") and scene.line_collides_share == 0.5
