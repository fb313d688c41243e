"""Multi-population NSGA-II over FFNN controller weights (the paper's section 4).

``problem`` is the vectorised pymoo problem and its worker processes, ``islands`` the
subpopulations, migration and the archive, ``run`` a whole training run (config, presets,
run directory, checkpoints).
"""

from .islands import STRATEGIES, TOPOLOGIES, Archive, IslandSearch, SearchSettings, make_island
from .problem import ControllerProblem
from .run import PRESETS, QUICK, TrainConfig, parse_train_config, preset_config, train

__all__ = [
    "STRATEGIES",
    "TOPOLOGIES",
    "Archive",
    "IslandSearch",
    "SearchSettings",
    "make_island",
    "ControllerProblem",
    "PRESETS",
    "QUICK",
    "TrainConfig",
    "parse_train_config",
    "preset_config",
    "train",
]
