"""One run of ``deploy/real_arm.py``: load, plan, validate everything, then play (or print)."""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np
import serial

from ..arm import ArmSpec
from .boards import board_class
from .calibration import CalibrationError, load_calibration
from .player import EXIT_BOARD, EXIT_OK, EXIT_REJECTED, CommandLog, RecordingPort, encode_commands, play, plan_commands
from .trajectory import Trajectory, TrajectoryError, plan_motion, read_trajectory_csv, validate_plan, wire_time_problems, write_trajectory_csv

__all__ = ["trajectory_from_controller", "run_real_arm", "default_log_path"]

MAX_PROBLEMS_SHOWN = 20


class _Rejected(Exception):
    """Input that cannot be played; the message says why. Nothing has been sent."""


def trajectory_from_controller(path: str | Path, goal, start_q=None) -> tuple[Trajectory, ArmSpec, str]:
    """Roll the controller out in the simulator from ``start_q`` (default: ``home``) to ``goal``.

    Hobby boards report only what they were told, not where the servo is, so the controller
    cannot be run in closed loop on the arm: its simulated joint trajectory is played instead.
    Returns the trajectory (one sample per ``spec.dt``), the controller's arm spec and a summary.
    """
    from ..controller import load_controller
    from ..evaluator import rollout
    from ..tasks import Task, check_reachable

    net = load_controller(path)
    spec = net.spec  # the arm it was trained on (load_controller always sets it)
    goal = check_reachable(np.asarray(goal, dtype=np.float64), spec, "--goal")
    if start_q is None:
        start = np.asarray(spec.home, dtype=np.float64)
    else:
        start = np.asarray(start_q, dtype=np.float64)
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise ValueError(f"--start-q must be three finite joint angles in rad, got {start_q}")
        lo, hi = spec.qlim[:, 0], spec.qlim[:, 1]
        if np.any(start < lo) or np.any(start > hi):
            raise ValueError(f"--start-q {start.tolist()} rad is outside the joint limits {spec.qlim.tolist()} rad")
    ev, q, _hand = rollout(net, Task(tuple(start.tolist()), tuple(goal.tolist())), spec)
    t = np.arange(len(q)) * spec.dt
    reached = bool(ev.success[0, 0])
    info = (f"controller {Path(path).name}: {len(q) - 1} simulated steps of {spec.dt:g} s; "
            f"{'reached the goal' if reached else 'did NOT reach the goal'} "
            f"(final distance {float(ev.final_distance[0, 0]):.3f} m)")
    return Trajectory(t, q), spec, info


def default_log_path(source: Path, stamp: str | None = None) -> Path:
    """``<source dir>/<source stem>.real_arm-<YYYYmmdd-HHMMSS>.log``, beside the file being played."""
    stamp = stamp or time.strftime("%Y%m%d-%H%M%S")
    path = source.with_name(f"{source.stem}.real_arm-{stamp}.log")
    n = 1
    while path.exists():
        n += 1
        path = source.with_name(f"{source.stem}.real_arm-{stamp}-{n}.log")
    return path


def run_real_arm(
    calibration: str | Path,
    port: str = "/dev/ttyUSB0",
    trajectory: str | Path | None = None,
    controller: str | Path | None = None,
    goal=None,
    start_q=None,
    speed_scale: float = 1.0,
    approach_speed: float = 0.25,
    settle: float = 1.0,
    home_after: bool = False,
    gripper: str | None = None,
    dry_run: bool = False,
    timeout: float = 0.5,
    log: str | Path | None = None,
    out: TextIO | None = None,
    err: TextIO | None = None,
) -> int:
    """Everything ``deploy/real_arm.py`` does; returns its exit code (0, 2, 3 or 130).

    Nothing is sent unless the calibration, the input and every planned pose pass validation.
    """
    out = out or sys.stdout
    err = err or sys.stderr

    def say(*a) -> None:
        print(*a, file=out, flush=True)

    try:
        cal = load_calibration(calibration)
        board_cls = board_class(cal.board)
        if (trajectory is None) == (controller is None):
            raise _Rejected("give exactly one of --trajectory FILE.csv or --controller FILE")
        if controller is not None:
            if goal is None:
                raise _Rejected("--controller needs --goal X Y Z (metres)")
            traj, spec, info = trajectory_from_controller(controller, goal, start_q)
            say(info)
            source = Path(controller)
        else:
            if goal is not None or start_q is not None:
                raise _Rejected("--goal and --start-q go with --controller, not --trajectory")
            traj, spec = read_trajectory_csv(trajectory), ArmSpec()
            source = Path(trajectory)
        if not timeout > 0:
            raise _Rejected(f"--timeout must be positive, got {timeout}")
        gripper_us = None
        if gripper is not None:
            if cal.gripper is None:
                raise _Rejected(f"--gripper {gripper}: the calibration {cal.source} has no [gripper] table")
            if gripper not in ("open", "closed"):
                raise _Rejected(f"--gripper must be 'open' or 'closed', got {gripper!r}")
            gripper_us = cal.gripper.open_us if gripper == "open" else cal.gripper.closed_us
        plan = plan_motion(traj, spec, cal.rate_hz, speed_scale=speed_scale, approach_speed=approach_speed,
                           settle_s=settle, home_after=home_after)
        problems = validate_plan(plan, spec, cal, board_cls.quantize, traj)
        commands = plan_commands(plan, cal, gripper_us)
        if not problems:
            encoded = encode_commands(board_cls, commands, plan.period, cal.limits)
            problems = wire_time_problems(plan, encoded, board_cls.query_bytes, cal.baud)
        if problems:
            lines = [f"refusing to play: {len(problems)} problem{'s' if len(problems) > 1 else ''}; nothing was sent"]
            lines += [f"  {p}" for p in problems[:MAX_PROBLEMS_SHOWN]]
            if len(problems) > MAX_PROBLEMS_SHOWN:
                lines.append(f"  ... and {len(problems) - MAX_PROBLEMS_SHOWN} more")
            raise _Rejected("\n".join(lines))
    except (_Rejected, CalibrationError, TrajectoryError, ValueError, OSError) as exc:
        print(f"real_arm: {exc}", file=err, flush=True)
        return EXIT_REJECTED

    counts = ", ".join(f"{plan.count(name)} {name}" for name in ("settle", "approach", "trajectory", "return") if plan.count(name))
    say(f"{cal.board} via {cal.source}: {len(commands)} commands at {cal.rate_hz:g} Hz over {plan.duration:.2f} s ({counts})")

    if dry_run:
        query = "51 0d (Q)" if cal.board == "ssc32" else "a1 (Get Errors)"
        say(f"dry run: the exact bytes of every move; nothing is sent. Not shown: the handshake, the status query "
            f"after each move ({query}) and the stop on Ctrl-C or board failure.")
        board = board_cls(RecordingPort(), limits=cal.limits)

        def show(k: int, t: float, data: bytes) -> None:
            say(f"{t:8.3f} s {plan.segment[k]:<10} {data.hex(' ')}  {data!r}")

        # Ctrl-C during a long dry run exits 130 like a real one, not 0 with half the output.
        return play(board, commands, plan.period, dry_run=True, on_command=show).exit_code

    log_path = Path(log) if log is not None else default_log_path(source)
    cmd_log = CommandLog(log_path)
    cmd_log.note(f"real_arm: board={cal.board} port={port} baud={cal.baud} rate_hz={cal.rate_hz:g} source={source}")
    if controller is not None:
        csv_path = write_trajectory_csv(log_path.with_suffix(".trajectory.csv"), traj)
        cmd_log.note(f"rolled-out trajectory: {csv_path}")
        say(f"rolled-out trajectory written to {csv_path}")
    say(f"logging every command to {log_path}")
    say("the arm should rest at home before start: the first command sends it there, then it approaches slowly")
    try:
        ser = serial.serial_for_url(port, baudrate=cal.baud, timeout=timeout, write_timeout=timeout)
    except (serial.SerialException, ValueError, OSError) as exc:
        cmd_log.note(f"cannot open {port}: {exc}")
        cmd_log.close()
        print(f"real_arm: cannot open {port}: {exc}", file=err, flush=True)
        return EXIT_BOARD
    board = board_cls(ser, log=cmd_log, limits=cal.limits)
    try:
        result = play(board, commands, plan.period, log=cmd_log)
    finally:
        cmd_log.close()
    if result.status == "done":
        say(f"done: {result.commands_sent} commands sent to {result.identification}; holding the last pose"
            + (f" ({result.late_commands} commands were late by more than a period)" if result.late_commands else ""))
        return EXIT_OK
    what = "interrupted" if result.status == "interrupted" else "board failure"
    print(f"real_arm: {what}: {result.message}; servos stopped, port closed", file=err, flush=True)
    return result.exit_code
