"""``assistive-arm``: one command for the project's jobs, each a subcommand with its own options.

    assistive-arm train [--preset paper] [--quick] [--out runs/paper]   # the main job
    assistive-arm select RUN_DIR --profile glass_of_water --out glass.safetensors
    assistive-arm report RUN_DIR
    assistive-arm sweep --seeds 0 1 2 3 --preset best [--backend ray]
    assistive-arm rl --out runs/ppo
    assistive-arm compare MOEA_RUN RL_RUN
    assistive-arm deploy --calibration arm.toml --trajectory motion.csv --dry-run
    assistive-arm emulator --board ssc32
    assistive-arm urdf --out assistive_arm.urdf
    assistive-arm gui runs/paper

``assistive-arm COMMAND --help`` lists a command's options (``python -m assistive_arm_gym.commands``
is the same). Every command is a module of this package, thin: tyro parses its config dataclass,
the library does the work, the module turns the outcome into an exit code. A command's module is
imported only when it runs, so deploy and the emulator start without torch.
"""

from __future__ import annotations

import importlib
import sys

__all__ = ["COMMANDS", "ALIASES", "main"]

COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("train", "evolve controllers with multi-population NSGA-II (the main job)"),
    "select": ("select", "pick a run's controller for a task profile"),
    "report": ("report", "draw the paper's figures for a run or a controller"),
    "sweep": ("sweep", "one training run per seed, summarised over the seeds"),
    "rl": ("rl", "train the RL baseline (PPO, or the CAPQL peer with --algo capql)"),
    "compare": ("compare", "compare a MOEA run with an RL run on held-out tasks"),
    "deploy": ("deploy", "play a trajectory or a controller on the real arm"),
    "emulator": ("emulator", "emulate a servo board on a pseudo-terminal"),
    "calibrate": ("calibrate", "write a bus-servo arm's calibration from its servos (or a LeRobot file)"),
    "urdf": ("urdf", "write the arm as URDF"),
    "gui": ("gui", "the simulator GUI in the browser (the [gui] extra)"),
}
"""Subcommand -> (module of this package whose ``main(argv) -> int`` runs it, one line of help)."""
ALIASES = {"ppo": "rl"}
"""Older names that still work."""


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
    name, rest = ALIASES.get(argv[0], argv[0]), argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(f"{__name__}.{COMMANDS[name][0]}")
    return int(module.main(rest))


if __name__ == "__main__":
    sys.exit(main())
