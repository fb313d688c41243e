"""``assistive-arm sweep``: one training run per seed, then a table and a figure over the seeds.

    assistive-arm sweep --seeds 0 1 2 3 --preset best                 # one run after the other
    assistive-arm sweep --seeds 0 1 2 3 --preset best --backend ray   # the runs as Ray tasks
    assistive-arm sweep --seeds 0 1 --quick --out runs/sweep_q        # tiny, for a smoke test

Any other flag goes to every run (--generations 100, --train-tasks 32, ...). Writes OUT/seed<N>/
per seed, OUT/sweep.md and OUT/figures/hypervolume.png.
"""

from __future__ import annotations

import difflib
import os
import sys
import time
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Annotated, Literal, get_type_hints

import tyro

from assistive_arm_gym.moea.ray_backend import IslandLost
from assistive_arm_gym.moea.sweep import run_sweep, sweep_configs
from assistive_arm_gym.moea.train_config import TrainConfig
from assistive_arm_gym.report.sweep import publish_sweep, summarise_sweep
from assistive_arm_gym.rundir.files import RunError
from assistive_arm_gym.util.cli_help import description, optional
from assistive_arm_gym.util.limits import MAX_SEEDS, check_count
from assistive_arm_gym.util.strict import cut

__all__ = ["SweepConfig", "main"]


@dataclass(frozen=True)
class SweepConfig:
    """One training run per seed; any flag not listed here goes to every run."""

    seeds: tuple[int, ...] = (0, 1, 2, 3)
    """One training run per seed."""
    preset: str = "best"
    """The runs' preset."""
    out: str = "runs/sweep"
    """Sweep directory: OUT/seed<N>/ per run, OUT/sweep.md."""
    backend: Literal["local", "ray"] = "local"
    """'local': one run after the other; 'ray': Ray tasks."""
    ray_address: Annotated[str | None, optional("ADDRESS")] = None
    """With --backend ray: a running cluster ('auto' or HEAD:6379)."""
    quick: bool = False
    """Tiny runs (training's --quick)."""
    progress: bool = True
    """Progress output."""
    docs: Annotated[str | None, optional("PAGE.md")] = None
    """Also publish sweep.md as this docs page (its figure beside it as <page>.png)."""


def _flags(cls: type) -> list[str]:
    """The ``--flags`` tyro makes of a config dataclass (nested dataclasses without a prefix, as TrainConfig's search)."""
    out, hints = [], get_type_hints(cls)
    for f in fields(cls):
        kind = hints[f.name]
        if is_dataclass(kind):
            out += _flags(kind)  # type: ignore[arg-type]
            continue
        flag = "--" + f.name.replace("_", "-")
        out += [flag, "--no-" + flag[2:]] if kind is bool else [flag]
    return out


_REFUSED = ("--seed", "--out", "--resume", "--backend", "--ray-address")
"""Training flags the sweep sets itself (moea.sweep.sweep_configs refuses them)."""


def _check_flags(extra: list[str]) -> None:
    """A flag neither the sweep's nor a run's: one line naming the nearest of the flags the sweep takes."""
    own, train = _flags(SweepConfig), _flags(TrainConfig)
    known = set(own) | set(train)
    runs = [f for f in train if f not in _REFUSED and f not in own]
    for a in extra:
        if not a.startswith("--"):
            continue
        flag = "--" + a[2:].split("=")[0].replace("_", "-")
        if flag in known:
            continue
        near = difflib.get_close_matches(flag, own, n=1) or difflib.get_close_matches(flag, runs, n=1)
        hint = f"did you mean {near[0]}?" if near else "see assistive-arm sweep --help"
        raise ValueError(f"unrecognized option {a.split('=')[0]} ({hint})")


def main(argv: list[str] | None = None) -> int:
    """Exit 0 written, 2 bad input or a failed run, 3 a run lost on Ray."""
    try:
        args, extra = tyro.cli(
            SweepConfig, args=argv, prog="assistive-arm sweep", description=description(__doc__), return_unknown_args=True
        )
        if args.ray_address and args.backend != "ray":
            raise ValueError("--ray-address needs --backend ray")
        _check_flags(extra)
        check_count(len(args.seeds), "the number of --seeds", MAX_SEEDS)
        out = Path(args.out)
        cfgs = sweep_configs(list(args.seeds), args.preset, out, args.quick, extra)
        out.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        runs = run_sweep(cfgs, args.backend, args.ray_address, args.progress)
        given = list(sys.argv[1:] if argv is None else argv)
        shown = [a for a in given if a not in ("--progress", "--no-progress")]  # --docs stays: the page's own command
        env = "".join(f"{k}={os.environ[k]} " for k in ("NPY_DISABLE_CPU_FEATURES",) if os.environ.get(k))
        md = summarise_sweep(out, runs, env + "assistive-arm sweep " + " ".join(shown))
        if args.docs:
            md = publish_sweep(out, Path(args.docs))
    except IslandLost as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 3
    except (RunError, ValueError, FileExistsError, FileNotFoundError, OSError) as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    print(
        f"{md} written ({len(runs)} runs, {time.perf_counter() - t0:.1f} s, backend {args.backend}, {os.cpu_count()} CPUs here)"
    )
    return 0
