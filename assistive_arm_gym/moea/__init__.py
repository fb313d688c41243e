"""Multi-population NSGA-II over FFNN controller weights (the paper's section 4).

``problem`` is the vectorised pymoo problem and its worker processes; ``operators`` one island's
pymoo algorithm and operations, ``settings`` how the islands search, ``archive`` the global
front, ``push`` the CMA-ES end push, ``islands`` the search driving them all (and its
checkpoint); ``config`` a training run's settings and presets, ``run`` the run itself (run
directory, loop, report); ``ray_backend`` the islands as Ray actors, ``sweep`` one run per seed.
"""

from .archive import Archive
from .config import PRESETS, QUICK, TrainConfig, parse_train_config, preset_config
from .islands import IslandSearch
from .operators import STRATEGIES, make_island
from .problem import ControllerProblem
from .run import train
from .settings import TOPOLOGIES, SearchSettings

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
