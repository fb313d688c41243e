"""``assistive-arm``: one command for the project's jobs, each a subcommand with its own options.

    assistive-arm train [--preset paper] [--quick] [--out runs/paper]   # the main job
    assistive-arm select RUN_DIR --profile glass_of_water --out glass.safetensors
    assistive-arm report RUN_DIR
    assistive-arm sweep --seeds 0 1 2 3 --preset best [--backend ray]
    assistive-arm ppo --out runs/ppo
    assistive-arm compare MOEA_RUN PPO_RUN
    assistive-arm deploy --calibration arm.toml --trajectory motion.csv --dry-run
    assistive-arm emulator --board ssc32
    assistive-arm urdf --out assistive_arm.urdf
    assistive-arm gui runs/paper

``assistive-arm COMMAND --help`` lists a command's options. Each command is parsed by tyro
from its config dataclass; its module is imported only when it runs (deploy and the
emulator start without torch).
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["COMMANDS", "main"]

COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("assistive_arm_gym.moea.run", "evolve controllers with multi-population NSGA-II (the main job)"),
    "select": ("assistive_arm_gym.profiles", "pick a run's controller for a task profile"),
    "report": ("assistive_arm_gym.report.cli", "draw the paper's figures for a run or a controller"),
    "sweep": ("assistive_arm_gym.moea.sweep", "one training run per seed, summarised over the seeds"),
    "ppo": ("assistive_arm_gym.rl.baseline", "train the RL baseline (PPO, or the CAPQL peer with --algo capql)"),
    "compare": ("assistive_arm_gym.compare", "compare a MOEA run with an RL run on held-out tasks"),
    "deploy": ("assistive_arm_gym.hardware.session", "play a trajectory or a controller on the real arm"),
    "emulator": ("assistive_arm_gym.hardware.emulator", "emulate a servo board on a pseudo-terminal"),
    "urdf": ("assistive_arm_gym.urdf", "write the arm as URDF"),
    "gui": ("assistive_arm_gym.gui", "the simulator GUI in the browser (the [gui] extra)"),
}
"""Subcommand -> (module whose ``main(argv) -> int`` runs it, one line of help)."""


def _usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: assistive-arm COMMAND [OPTIONS]", "", "commands:"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "assistive-arm COMMAND --help shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return int(module.main(rest))


if __name__ == "__main__":
    sys.exit(main())
