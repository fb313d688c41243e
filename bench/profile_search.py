"""Where the main job's main process spends its time, function by function (cProfile).

    python bench/profile_search.py --preset paper --out bench/profiles/paper.txt
    python bench/profile_search.py --preset paper --engine pymoo --out bench/profiles/paper_pymoo.txt
    python bench/profile_search.py --preset best --out bench/profiles/best.txt
    python bench/profile_search.py --preset scene --generations 10 --out bench/profiles/scene.txt

Runs ``assistive-arm train --preset P`` (its defaults, figures off) in this process under cProfile
and writes the functions with the most own time (``tottime``), then those with the most time below
them (``cumtime``). The workers are forked processes and are not profiled: in the main process
their evaluation shows as waiting (``concurrent.futures`` and ``threading`` locks). cProfile slows
Python-heavy code more than numpy, so read shares, not seconds. Prints last
``profiled_s=<float> top=<function>``.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro

from assistive_arm_gym.moea.run import train
from assistive_arm_gym.moea.train_config import parse_train_config
from assistive_arm_gym.util.cli_help import optional


@dataclass(frozen=True)
class ProfileBench:
    preset: str = "paper"
    engine: str = "arrays"
    """The islands' engine (``--engine`` of the trainer)."""
    generations: Annotated[int | None, optional("N")] = None
    """Island generations (default: the preset's)."""
    quick: bool = False
    """The trainer's ``--quick`` (for the tests)."""
    rows: int = 25
    """Functions per table."""
    out: Annotated[str | None, optional("FILE.txt")] = None
    """Also write the tables to this file."""


def main(argv: list[str] | None = None) -> None:
    cfg = tyro.cli(ProfileBench, args=argv, description=__doc__)
    with tempfile.TemporaryDirectory() as tmp:
        args = ["--preset", cfg.preset, "--engine", cfg.engine, "--out", f"{tmp}/run", "--no-progress", "--no-figures"]
        args += (["--generations", str(cfg.generations)] if cfg.generations else []) + (["--quick"] if cfg.quick else [])
        run = parse_train_config(args)
        profile = cProfile.Profile()
        t0 = time.perf_counter()
        profile.runcall(train, run)
        wall = time.perf_counter() - t0
    text = io.StringIO()
    stats = pstats.Stats(profile, stream=text)
    text.write(f"assistive-arm train {' '.join(a for a in args if not a.startswith(tmp))}: {wall:.1f} s under cProfile\n\n")
    stats.sort_stats("tottime").print_stats(cfg.rows)
    stats.sort_stats("cumulative").print_stats(cfg.rows)
    report = "\n".join(line.replace(tmp, "<tmp>").rstrip() for line in text.getvalue().splitlines()) + "\n"
    print(report)
    if cfg.out:
        Path(cfg.out).parent.mkdir(parents=True, exist_ok=True)
        Path(cfg.out).write_text(report)
    top = max(stats.stats.items(), key=lambda kv: kv[1][2])[0]  # type: ignore[attr-defined]
    print(f"profiled_s={wall:.1f} top={top[2]}")


if __name__ == "__main__":
    main()
