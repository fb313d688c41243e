"""The simulation: the arm and everything a step of it needs, for one lane or many at once.

[`arm`][] is the D-H arm (forward kinematics, limits, a wrist's rule), [`armfile`][] reads an arm
from TOML or URDF, [`ik`][] solves inverse kinematics, [`wrist`][] follows the wrist along a
motion, [`tasks`][] draws start/goal tasks, [`scene`][] holds obstacles and their distances
([`box_distance`][] the compiled distance to a box, [`field`][] the precomputed clearance),
[`lanes`][] the batched state, [`objectives`][] the paper's time / distance / stability,
[`actions`][] the action modes, [`via`][] the via-point safety filter and its smooth curves,
[`minimum_jerk`][] the minimum-jerk profile, and [`step`][] the one step every env, vector env
and evaluator calls. It imports only [`assistive_arm_gym.util`][].
"""
