"""The paper's figures (Figs. 7-13) and ``summary.md``, for a training run or one controller.

    assistive-arm report runs/paper                       # a run: writes runs/paper/figures/
    assistive-arm report --controller glass.safetensors --task P1 P2 --out figs/

:mod:`.data` returns the plotted arrays (from the evaluator's float64 rollouts and the run
files), :mod:`.figures` draws them (Agg, no pyplot), :mod:`.files` writes every figure of a
run, :mod:`.summary` writes ``summary.md``; the command line is :mod:`assistive_arm_gym.commands.report`.
"""

from .data import ReportError, RunData, animation_frames, collect_run_data, front_data, history_data, trajectory_data
from .figures import (
    hand_xyz_figure,
    history_figure,
    joint_angles_figure,
    motion_figure,
    new_figure,
    pareto_front_figure,
    pareto_projections_figure,
    save_figure,
    speed_accel_figure,
    write_animation,
)
from .files import FIGURE_NAMES, embed_in_summary, figures_section, write_controller_figures, write_figures

# The package's public names: the submodules' own __all__ lists, repeated here on purpose so that
# `from assistive_arm_gym.<package> import X` works and every re-export is explicit (not a star import).
__all__ = [
    "ReportError",
    "RunData",
    "trajectory_data",
    "front_data",
    "history_data",
    "animation_frames",
    "collect_run_data",
    "new_figure",
    "pareto_front_figure",
    "pareto_projections_figure",
    "motion_figure",
    "joint_angles_figure",
    "hand_xyz_figure",
    "speed_accel_figure",
    "history_figure",
    "save_figure",
    "write_animation",
    "FIGURE_NAMES",
    "write_figures",
    "write_controller_figures",
    "embed_in_summary",
    "figures_section",
]
