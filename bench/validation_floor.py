"""How the validation floor of the profile picks moves their held-out success, over a sweep's seeds.

    python bench/validation_floor.py runs/sweep_paper runs/sweep_best --docs docs/results/validation_floor.md

Reads each run of each sweep directory (``OUT/seed<N>/``: front.csv with every member's
validation and held-out success) and re-makes every profile's pick at each floor, exactly as a
run does (:func:`assistive_arm_gym.evaluation.profiles.validated_pick`). Prints, per floor, each pick's
held-out success as mean and worst seed, and how many picks fell back below the floor. The
picks never see the held-out tasks; this bench does, to choose the default floor.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

import assistive_arm_gym
from assistive_arm_gym.evaluation.profiles import PROFILES, validated_pick
from assistive_arm_gym.report.sweep import commit_of, machine_line
from assistive_arm_gym.rundir.contents import read_config, read_front
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.util.cli_help import description, optional

FLOORS = (0.0, 0.9, 0.95, 0.96, 0.97, 0.975, 0.98, 0.985, 0.99)


@dataclass(frozen=True)
class ValidationFloor:
    """The sweeps to read."""

    sweeps: Annotated[tuple[Path, ...], tyro.conf.Positional]
    """Sweep directories (``OUT/seed<N>/`` each)."""
    docs: Annotated[Path | None, optional("PAGE")] = None
    """Also write the table as this docs page."""


def main() -> None:
    args = tyro.cli(ValidationFloor, description=description(__doc__))
    if not args.sweeps:
        raise SystemExit("error: name at least one sweep directory (OUT of assistive-arm sweep)")
    runs_of = {sweep: sorted(p for p in sweep.glob("seed*") if (p / "front.csv").is_file()) for sweep in args.sweeps}
    for sweep, runs in runs_of.items():
        if not runs:
            raise SystemExit(f"error: {sweep} holds no finished run (seed*/front.csv)")
    configs = {r: read_config(r) for runs in runs_of.values() for r in runs}
    machines = [c.get("machine", {}) for c in configs.values()]
    docs = [f"--docs {args.docs}"] if args.docs else []
    command = " ".join(["python bench/validation_floor.py", *map(str, args.sweeps), *docs])
    lines = [
        "# Validation floor of the profile picks",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, "
        f"the runs' machine: {machine_line(machines)}. Regenerate: `{command}`.",
        "",
        "Each profile's pick re-made at each floor from the runs' own front.csv (validation and held-out "
        "success of every member); held-out success of the picks: mean over seeds / worst seed; "
        "'fallback' counts picks where no member reached the floor.",
    ]
    for sweep, runs in runs_of.items():
        cfg0 = configs[runs[0]]["config"]
        seeds = [configs[r]["config"]["seed"] for r in runs]
        lines += ["", f"## `{sweep.name}`: preset `{cfg0['preset']}`, seeds {seeds}", ""]
        lines += ["| floor | " + " | ".join(PROFILES) + " | fallback |", "|---|" + "---|" * (len(PROFILES) + 1)]
        fronts = []
        for run in runs:
            front = read_front(run)
            v = np.array([float(r["validation_success"]) for r in front.rows])
            h = np.array([float(r["heldout_success"]) for r in front.rows])
            fronts.append((front.F, v, h))
        for floor in FLOORS:
            cells, fallback = [], 0
            for prof in PROFILES.values():
                got = []
                for F, v, h in fronts:
                    j, ok = validated_pick(F, v, prof, floor)
                    got.append(h[j])
                    fallback += not ok
                cells.append(f"{np.mean(got):.1%} / {np.min(got):.1%}")
            lines.append(f"| {floor:.3f} | " + " | ".join(cells) + f" | {fallback} of {len(fronts) * len(PROFILES)} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.docs:
        write_text(args.docs, text)


if __name__ == "__main__":
    main()
