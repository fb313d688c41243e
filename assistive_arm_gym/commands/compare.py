"""``assistive-arm compare``: a MOEA run against an RL run on the MOEA run's held-out tasks.

    assistive-arm compare runs/paper runs/ppo                 # writes runs/ppo/comparison/
    assistive-arm compare runs/paper runs/ppo --out report/   # elsewhere

Writes comparison.md (budgets, HV, ASF-matched HV, expected utility, per-policy table),
comparison.csv (every policy) and figures/pareto.png, figures/success.png, figures/learning_curves.png.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated

import tyro

from assistive_arm_gym.report.compare import compare_runs
from assistive_arm_gym.report.compare_files import write_comparison
from assistive_arm_gym.rundir.files import RunError
from assistive_arm_gym.util.cli_help import description, optional
from assistive_arm_gym.util.limits import MAX_TASKS, check_count
from assistive_arm_gym.util.output_file import check_output_dir
from assistive_arm_gym.util.strict import cut

__all__ = ["CompareConfig", "main"]


@dataclass(frozen=True)
class CompareConfig:
    """MOEA run vs PPO run on the MOEA run's held-out tasks."""

    moea_run: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="MOEA_RUN")]
    """MOEA run directory (assistive-arm train)."""
    ppo_run: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="RL_RUN")]
    """RL run directory (assistive-arm rl: PPO, or CAPQL with --algo capql)."""
    out: Annotated[str | None, optional("DIR")] = None
    """Where to write comparison.md and figures/ (default: RL_RUN/comparison)."""
    budget_minutes: float = 10.0
    """The wall-clock budget per side the comparison is meant to be at; comparison.md says whether both runs kept it."""
    budget_tolerance: float = 0.1
    """Budgets within this fraction of each other (and of --budget-minutes) count as equal."""
    n_partitions: int = 12
    """Das-Dennis partitions of the preference simplex for the expected utility (12: 91 preferences)."""
    max_heldout: int = 0
    """Use only the first N held-out tasks (0: all)."""
    quick: bool = False
    """For tests: at most 20 held-out tasks and 4 partitions."""

    def __post_init__(self) -> None:
        if self.budget_minutes <= 0 or not 0 <= self.budget_tolerance < 1:
            raise ValueError("--budget-minutes must be > 0 and --budget-tolerance in [0, 1)")
        check_count(self.n_partitions, "--n-partitions", 100)  # (n + 2 choose 2) reference directions
        check_count(self.max_heldout, "--max-heldout", MAX_TASKS, low=0)

    def effective(self) -> CompareConfig:
        if not self.quick:
            return self
        return replace(self, max_heldout=min(self.max_heldout or 20, 20), n_partitions=min(self.n_partitions, 4))


def main(argv: list[str] | None = None) -> int:
    """Exit 0 written, 2 bad input."""
    try:
        cfg = tyro.cli(CompareConfig, args=argv, prog="assistive-arm compare", description=description(__doc__)).effective()
        runs = {"MOEA run": cfg.moea_run, "RL run": cfg.ppo_run}
        out = check_output_dir(
            cfg.out or Path(cfg.ppo_run) / "comparison", "--out", runs, ("comparison.md", "comparison.csv", "figures")
        )
        cmp = compare_runs(cfg.moea_run, cfg.ppo_run, cfg.budget_minutes, cfg.budget_tolerance, cfg.n_partitions, cfg.max_heldout)
        md = write_comparison(cmp, out)
    except (RunError, ValueError, OSError, KeyError) as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    print(f"{md} written ({cmp.budgets['verdict']})")
    return 0
