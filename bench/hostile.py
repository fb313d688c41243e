"""The hostile inputs of the second hostile-input round, replayed through the real command line: each
case's exit code, how many lines it printed, whether a traceback was among them, its wall clock and
its message.

    python bench/hostile.py [--quick] [--docs docs/results/hostile.md]

Every case runs in a fresh interpreter (``python -m assistive_arm_gym.commands ...`` or ``python -c``),
so its seconds include that interpreter's start-up (0.2-0.3 s here, 1.5 s with the GUI's viser). The GUI's cases load a run
trained first with ``train --quick`` and then damaged. ``--quick`` runs three cases. Prints one row
per case and last ``cases=<n> one_line_exit_2=<n> tracebacks=<n> max_seconds=<f>``.
"""

from __future__ import annotations

import datetime
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

import assistive_arm_gym
from assistive_arm_gym.report.sweep import commit_of, machine_line
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.util.cli_help import optional
from assistive_arm_gym.util.machine import machine_info

ROOT = Path(assistive_arm_gym.__file__).parent
ARMS = ROOT / "examples" / "arms"
CLI = [sys.executable, "-m", "assistive_arm_gym.commands"]
LOOP = (
    '<robot name="loop"><link name="base"/><link name="l1"/><link name="l2"/>'
    + "".join(f'<joint name="{j}" type="fixed"><parent link="{p}"/><child link="{c}"/></joint>' for j, p, c in
              [("j0", "base", "l1"), ("j1", "l1", "l2"), ("j2", "l2", "l1")])
    + "</robot>"
)  # fmt: skip


@dataclass(frozen=True)
class HostileBench:
    quick: bool = False
    """Three cases only (for the test suite)."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also write the table as this docs page."""


def _arm(d: Path, name: str, old: str, new: str) -> Path:
    path = d / name
    path.write_text((ARMS / "desktop.toml").read_text().replace(old, new, 1))
    return path


def _cases(d: Path, run: Path | None) -> dict[str, list[str]]:
    """{case: command line} for the issue's defects (``run``: a finished quick run to damage, or None)."""
    (d / "loop.urdf").write_text(LOOP)
    cal = d / "cal.toml"
    shutil.copy(ROOT.parent / "deploy" / "calibration.example.toml", cal)
    motion = d / "m.csv"
    motion.write_text("t,q1,q2,q3\n0,0,0,0\n0.5,0.1,0.1,0.1\n")
    os.mkfifo(d / "fifo.csv")
    big = d / "big.toml"
    with big.open("wb") as f:
        f.truncate(30 << 20)
    (d / "cell.csv").write_text("t,q1,q2,q3\n0," + "1" * 200_000 + ",0,0\n")
    deploy = [*CLI, "deploy", "--dry-run"]
    cases = {
        "a URDF whose chain loops": [*CLI, "urdf", "--from-urdf", str(d / "loop.urdf"), "--out", str(d / "loop.toml")],
        "dt = 1e-12 in an arm file (train)": [
            *CLI, "train", "--quick", "--no-progress", "--arm", str(_arm(d, "dt.toml", "dt = 0.05", "dt = 1e-12")),
            "--out", str(d / "dt_run"),
        ],
        "a 400-digit number in an arm file": [*CLI, "urdf", "--arm", str(_arm(d, "int.toml", "dt = 0.05", "dt = " + "9" * 400))],
        "a trajectory that is /dev/zero": [*deploy, "--calibration", str(cal), "--trajectory", "/dev/zero"],
        "a calibration that is /dev/urandom": [*deploy, "--calibration", "/dev/urandom", "--trajectory", str(motion)],
        "a trajectory that is a FIFO": [*deploy, "--calibration", str(cal), "--trajectory", str(d / "fifo.csv")],
        "a 30 MB calibration": [*deploy, "--calibration", str(big), "--trajectory", str(motion)],
        "a CSV cell of 200,000 characters": [*deploy, "--calibration", str(cal), "--trajectory", str(d / "cell.csv")],
        "--log /dev/full": [*deploy, "--calibration", str(cal), "--trajectory", str(motion), "--log", "/dev/full"],
        "urdf --out its own --arm": [*CLI, "urdf", "--arm", str(d / "same.toml"), "--out", str(d / "same.toml")],
        'a joint name with " and <': [*CLI, "urdf", "--arm", str(_arm(d, "q.toml", 'name = "shoulder"', 'name = "a\\"b<c"'))],
        "a link length of 1e308": [*CLI, "urdf", "--arm", str(_arm(d, "len.toml", "a = 0.12", "a = 1e308"))],
        "make_vec(num_envs=10**9)": [
            sys.executable, "-c",
            "import gymnasium as g, assistive_arm_gym; g.make_vec('AssistiveArmReach-v0', num_envs=10**9)",
        ],
        "reset(options=[1, 2])": [
            sys.executable, "-c",
            "import gymnasium as g, assistive_arm_gym; g.make('AssistiveArmReach-v0').reset(options=[1, 2])",
        ],
    }  # fmt: skip
    shutil.copy(ARMS / "desktop.toml", d / "same.toml")
    if run is not None:
        for case, damage in {
            "front.csv: f_time = nan": lambda f: f.replace(f.splitlines()[1].split(",")[1], "nan", 1),
            "front.csv: an id ../../x": lambda f: f.replace(f.splitlines()[1].split(",")[0], "../../x", 1),
            "front.csv: 1,000,000 rows": lambda f: f + "".join(f"x{i},1,0.1,1\n" for i in range(1_000_000)),
        }.items():
            damaged = d / f"run_{len(cases)}"
            shutil.copytree(run, damaged)
            front = damaged / "front.csv"
            front.write_text(damage(front.read_text()))
            cases[f"GUI: {case}"] = [*CLI, "gui", str(damaged), "--port", "0"]
    return cases


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(HostileBench, args=argv)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        run = None
        if not cfg.quick:
            run = d / "run"
            subprocess.run(
                [*CLI, "train", "--quick", "--no-progress", "--no-figures", "--out", str(run)], check=True, capture_output=True
            )
        cases = _cases(d, run)
        if cfg.quick:
            cases = dict(list(cases.items())[:3])
        rows = []
        for case, cmd in cases.items():
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
            seconds = time.perf_counter() - t0
            lines = proc.stderr.strip().splitlines()
            message = (lines[-1] if lines else "").replace(str(d), "TMP")  # the case's folder, not this machine's path
            rows.append((case, proc.returncode, len(lines), "Traceback" in proc.stderr, seconds, message))
    page = [
        "# Hostile input, replayed",
        "",
        f"`python bench/hostile.py{' --quick' if cfg.quick else ''}`, {datetime.date.today().isoformat()}, commit "
        f"`{commit_of(ROOT)}`, machine: {machine_line([machine_info()])}.",
        "Each case is a fresh interpreter: its seconds include its start-up (0.2-0.3 s, about 1.5 s with the GUI's viser). "
        "`TMP` is the folder the bench writes the hostile files into.",
        "",
        "| case | exit | lines | traceback | s | message |",
        "|---|---|---|---|---|---|",
    ]
    for case, rc, n, tb, s, msg in rows:
        shown = msg.replace("|", "\\|")
        shown = shown if len(shown) <= 150 else shown[:140] + " …"
        page.append(f"| {case} | {rc} | {n} | {'yes' if tb else 'no'} | {s:.2f} | {shown} |")
    print("\n".join(page))
    if cfg.docs:
        write_text(cfg.docs, "\n".join(page) + "\n")
    ok = sum(rc == 2 and n == 1 and not tb for _, rc, n, tb, _, _ in rows)
    exceptions = [r for r in rows if r[0].startswith(("make_vec", "reset"))]  # the API raises: a traceback by design
    print(
        f"cases={len(rows)} one_line_exit_2={ok} api_value_errors={len(exceptions)} "
        f"tracebacks={sum(r[3] for r in rows if r not in exceptions)} max_seconds={max(r[4] for r in rows):.2f}"
    )


if __name__ == "__main__":
    main()
