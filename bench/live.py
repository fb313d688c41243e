"""Live control against the simulation: the SO-101's gentle glass-of-water pick run on the measured
state of emulated Feetech servos (``deploy --live``), on tasks the search never saw.

    python bench/live.py --seeds 0 1 2 --tasks 50 [--quick] [--docs docs/results/live.md]

Per seed: a gentle-preset run for ``examples/arms/so101.toml`` (``--quick``: its quick settings),
its glass-of-water pick, ``--tasks`` tasks drawn from the arm's workspace with a seed apart from
the run's. Each task is rolled out in the simulator (success: the rollout reaches the goal within
1 cm) and played live on an emulator started at the task's start (success: deploy exits 0, every
joint within its goal tolerance, and the measured hand within 1.2 cm of the goal: the 1 cm goal
tolerance and the encoders' resolution). Prints per seed
and over the seeds the two success rates with 95 % Wilson intervals and the worst measured hand
error, and last ``sim_success=<f> live_success=<f> worst_live_hand_error_mm=<f>``. The emulated
servos follow at their speed limit: the lag they add is what live control has to live with.
"""

from __future__ import annotations

import contextlib
import datetime
import io
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym.commands.deploy import main as deploy
from assistive_arm_gym.commands.select import main as select
from assistive_arm_gym.commands.train import main as train
from assistive_arm_gym.evaluation.evaluator import rollout
from assistive_arm_gym.evaluation.indicators import wilson_interval
from assistive_arm_gym.hardware.calibration import load_calibration
from assistive_arm_gym.hardware.closed_loop import servo_angles
from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.policies.controller import load_controller
from assistive_arm_gym.report.sweep import commit_of, machine_line
from assistive_arm_gym.rundir.contents import read_config
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.sim.arm import ArmSpec, forward_kinematics
from assistive_arm_gym.sim.tasks import Workspace, sample_tasks
from assistive_arm_gym.util.cli_help import optional

ARMS = Path(assistive_arm_gym.__file__).parent / "examples" / "arms"
LIVE_TOLERANCE = 0.012
"""A live play succeeds with the measured hand this close to the goal, m: the simulation's 1 cm goal
tolerance and 2 mm for the encoders (a count is 1.5 mrad, 0.6 mm at 40 cm, per joint)."""


@dataclass(frozen=True)
class LiveBench:
    """The SO-101 gentle pick, live on emulated servos against its simulated rollouts."""

    seeds: tuple[int, ...] = (0, 1, 2)
    """One gentle-preset run per seed."""
    tasks: int = 50
    """Tasks per seed, from the arm's workspace (a seed apart from the run's)."""
    quick: bool = False
    """The runs' quick settings (a smoke test of the bench)."""
    out: str = "runs/bench_live"
    """Where the runs go."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also write the table as this docs page."""


def play(cal_path: Path, arm_path: Path, glass: Path, task, log: Path) -> tuple[bool, float]:
    """Deploy --live on an emulator resting at the task's start: (exit 0, measured hand error m)."""
    spec, cal = ArmSpec.from_file(arm_path), load_calibration(cal_path)
    start = np.asarray(task.start_q, dtype=np.float64)
    counts = cal.servo_counts(servo_angles(start, spec, cal))
    with make_emulator(
        cal.board, ids=[j.channel for j in cal.servos], positions=dict(zip([j.channel for j in cal.servos], counts))
    ) as emu:
        argv = ["--calibration", cal_path, "--arm", arm_path, "--controller", glass, "--goal", *task.goal, "--start-q", *start]
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            rc = deploy([str(a) for a in (*argv, "--live", "--port", emu.port, "--log", log)])
    rows = log.with_suffix(".measured.csv").read_text().splitlines()[1:]
    last = np.array([float(v) for v in rows[-1].split(",")[6:9]]) if rows else start
    return rc == 0, float(np.linalg.norm(forward_kinematics(last, spec) - np.asarray(task.goal)))


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(LiveBench, args=argv, description=__doc__)
    arm, cal = ARMS / "so101.toml", ARMS / "so101.calibration.toml"
    spec = ArmSpec.from_file(arm)
    out = Path(cfg.out)
    lines, sims, lives, worst, machines = [], [], [], 0.0, []
    for seed in cfg.seeds:
        run = out / f"seed{seed}"
        quick = ["--quick"] if cfg.quick else []
        train(
            [
                "--preset",
                "gentle",
                "--arm",
                str(arm),
                "--seed",
                str(seed),
                *quick,
                "--no-figures",
                "--no-progress",
                "--overwrite",
                "--out",
                str(run),
            ]
        )
        glass = run / "glass.safetensors"
        select([str(run), "--profile", "glass_of_water", "--out", str(glass)])
        machines.append(read_config(run).get("machine", {}))
        net = load_controller(glass)
        tasks = sample_tasks(np.random.default_rng(10_000 + seed), cfg.tasks, spec, Workspace.for_arm(spec))
        sim_ok, live_ok, errs = [], [], []
        with tempfile.TemporaryDirectory() as tmp:
            for k, task in enumerate(tasks):
                ev, _, _ = rollout(net, task, spec)
                sim_ok.append(bool(ev.success[0, 0]))
                ok, err = play(cal, arm, glass, task, Path(tmp) / f"t{k}.log")
                live_ok.append(ok and err < LIVE_TOLERANCE)
                errs.append(err)
        sims.append(sum(sim_ok)), lives.append(sum(live_ok))
        worst = max(worst, max(errs))
        lo_s, hi_s = wilson_interval(sum(sim_ok), len(tasks))
        lo_l, hi_l = wilson_interval(sum(live_ok), len(tasks))
        line = (
            f"| {seed} | {sum(sim_ok)}/{len(tasks)} ({float(lo_s) * 100:.0f}-{float(hi_s) * 100:.0f} %) | "
            f"{sum(live_ok)}/{len(tasks)} ({float(lo_l) * 100:.0f}-{float(hi_l) * 100:.0f} %) | {np.median(errs) * 1000:.1f} | "
            f"{max(errs) * 1000:.1f} |"
        )
        print(line, flush=True)
        lines.append(line)
    n = cfg.tasks * len(cfg.seeds)
    lo_s, hi_s = wilson_interval(sum(sims), n)
    lo_l, hi_l = wilson_interval(sum(lives), n)
    total = (
        f"| all | {sum(sims)}/{n} ({float(lo_s) * 100:.1f}-{float(hi_s) * 100:.1f} %) | "
        f"{sum(lives)}/{n} ({float(lo_l) * 100:.1f}-{float(hi_l) * 100:.1f} %) | | {worst * 1000:.1f} |"
    )
    page = [
        "# Live control on emulated servos",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, "
        f"machine: {machine_line(machines)}. Regenerate: `python bench/live.py --seeds {' '.join(map(str, cfg.seeds))} "
        f"--tasks {cfg.tasks}{' --quick' if cfg.quick else ''}{f' --docs {cfg.docs}' if cfg.docs else ''}`.",
        "",
        "The SO-101's gentle glass-of-water pick per seed on tasks from its workspace the search never saw: rolled out in the "
        "simulator, and run live (`deploy --live`) on emulated Feetech servos that follow at their speed limit. Success with "
        "95 % Wilson intervals; the measured hand's distance to the goal at the end (mm).",
        "",
        "| seed | simulation | live | median hand error | worst hand error |",
        "|---|---|---|---|---|",
        *lines,
        total,
    ]
    print(total)
    if cfg.docs:
        write_text(cfg.docs, "\n".join(page) + "\n")
    print(f"sim_success={sum(sims) / n:.4f} live_success={sum(lives) / n:.4f} worst_live_hand_error_mm={worst * 1000:.1f}")


if __name__ == "__main__":
    main()
