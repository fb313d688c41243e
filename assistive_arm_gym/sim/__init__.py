"""The simulation: the arm and everything a step of it needs, for one lane or many at once.

:mod:`.arm` is the D-H arm (forward kinematics, limits, a wrist's rule), :mod:`.armfile` reads an arm
from TOML or URDF, :mod:`.ik` solves inverse kinematics, :mod:`.wrist` follows the wrist along a
motion, :mod:`.tasks` draws start/goal tasks, :mod:`.scene` holds obstacles and their distances,
:mod:`.lanes` the batched state, :mod:`.objectives` the paper's time / distance / stability,
:mod:`.actions` the action modes, :mod:`.via` the via-point safety filter and its smooth curves,
:mod:`.minimum_jerk` the minimum-jerk profile, and :mod:`.step` the one step every env, vector env
and evaluator calls. It imports only :mod:`assistive_arm_gym.util`.
"""
