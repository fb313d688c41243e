"""Where the commands write: never over an input or a special file, and a full disk (made real with
``RLIMIT_FSIZE``, so every write past a few bytes fails with ``EFBIG``) is exit 2, one line, and nothing
half-written left behind."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from assistive_arm_gym.util import limits
from tests.hardware.helpers import FAST, known_motion, make_emulator, run_cli, write_calibration, write_csv
from tests.helpers import ROOT

ARMS = ROOT / "assistive_arm_gym" / "examples" / "arms"

FULL_DISK = r"""
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG, as on a full disk
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from assistive_arm_gym.commands import main
sys.exit(main(sys.argv[2:]))
"""


def _on_a_full_disk(limit: int, *argv, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", FULL_DISK, str(limit), *map(str, argv)], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def _leftovers(d: Path) -> list[str]:
    return sorted(p.name for p in d.rglob("*") if p.name.endswith(".tmp"))


@pytest.mark.timeout(300)
def test_a_full_disk_is_exit_2_in_one_line_with_nothing_half_written(tmp_path, quick_moea_run):
    lerobot, so101 = ARMS / "so101.lerobot.json", ARMS / "so101.toml"
    (tmp_path / "old.urdf").write_text("the old file\n")
    cases = {
        "urdf": (500, ["urdf", "--out", "old.urdf"], "old.urdf"),
        "calibrate": (200, ["calibrate", "--lerobot", lerobot, "--arm", so101, "--out", "cal.toml"], "cal.toml"),
        "select": (300, ["select", quick_moea_run, "--out", "pick.safetensors"], "pick.safetensors"),
        "train": (2000, ["train", "--quick", "--out", "run", "--no-progress", "--no-figures"], "run/front.csv"),
    }
    for name, (limit, argv, written) in cases.items():
        before = (tmp_path / written).read_bytes() if (tmp_path / written).is_file() else None
        proc = _on_a_full_disk(limit, *argv, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, (name, proc.stderr)
        assert "too large" in lines[0].lower() or "space" in lines[0].lower(), (name, lines)
        after = (tmp_path / written).read_bytes() if (tmp_path / written).is_file() else None
        assert after == before, f"{name}: {written} was changed"
        assert _leftovers(tmp_path) == [], name


@pytest.mark.timeout(60)
@pytest.mark.parametrize("command", ["urdf", "calibrate", "select"])
def test_an_output_that_is_a_fifo_is_refused_at_once_and_stays_a_fifo(tmp_path, quick_moea_run, command):
    fifo = tmp_path / ("out.safetensors" if command == "select" else "out")
    os.mkfifo(fifo)
    argv = {
        "urdf": ["urdf", "--out", fifo],
        "calibrate": [
            "calibrate",
            "--lerobot",
            ARMS / "so101.lerobot.json",
            "--arm",
            ARMS / "so101.toml",
            "--out",
            fifo,
            "--overwrite",
        ],
        "select": ["select", quick_moea_run, "--out", fifo],
    }[command]
    proc = subprocess.run(
        [sys.executable, "-m", "assistive_arm_gym.commands", *map(str, argv)], capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 2 and "a FIFO, not a file" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, (
        proc.stderr
    )
    assert fifo.is_fifo()


@pytest.mark.timeout(60)
def test_deploy_refuses_a_log_on_dev_full_and_sends_nothing(tmp_path):
    cal, motion = write_calibration(tmp_path / "cal.toml", "ssc32"), write_csv(tmp_path / "m.csv", *known_motion())
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--trajectory", motion, "--port", emu.port, "--log", "/dev/full", *FAST])
        raw, _ = emu.snapshot()
    assert rc == 2 and raw == b""
    assert Path("/dev/full").is_char_device()


def test_a_run_whose_files_would_replace_its_arm_file_is_refused(tmp_path):
    from assistive_arm_gym.commands.train import main as train_main

    arm = tmp_path / "run" / "controllers" / "arm.toml"  # --overwrite would delete controllers/
    arm.parent.mkdir(parents=True)
    arm.write_text((ARMS / "desktop.toml").read_text())
    assert train_main(["--quick", "--arm", str(arm), "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    assert arm.read_text() == (ARMS / "desktop.toml").read_text()


def test_the_ceilings_in_the_docs_are_the_ceilings_in_the_code():
    """docs/faults.md states every ceiling of util.limits with its value."""
    text = (ROOT / "docs" / "faults.md").read_text()
    for name in limits.__all__:
        if not name.startswith("MAX_"):
            continue
        row = re.search(rf"^\s*\| `{name}` \| ([^|]+) \|", text, re.M)
        assert row is not None, f"docs/faults.md has no row for {name}"
        stated = row.group(1).strip()
        value = getattr(limits, name)
        assert stated in (f"{value:,}", f"{value / 2**30:g} GiB"), (name, stated, value)
