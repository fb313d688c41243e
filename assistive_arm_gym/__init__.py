"""assistive_arm_gym: the paper's assistive arm as a multi-objective Gymnasium environment."""

from gymnasium.envs.registration import register, registry

from .arm import ArmSpec, DHJoint, IKResult, forward_kinematics, inverse_kinematics, joint_frames
from .core import OBJECTIVE_NAMES, ObjectiveConfig
from .network import FFNNArch
from .evaluator import MAX_EPISODE_STEPS, Evaluation, evaluate_population, rollout
from .tasks import Task, Workspace, paper_task, sample_tasks

__all__ = [
    "ArmSpec",
    "DHJoint",
    "IKResult",
    "forward_kinematics",
    "inverse_kinematics",
    "joint_frames",
    "ObjectiveConfig",
    "OBJECTIVE_NAMES",
    "Task",
    "Workspace",
    "paper_task",
    "sample_tasks",
    "FFNN",
    "FFNNArch",
    "load_controller",
    "save_controller",
    "evaluate_population",
    "rollout",
    "Evaluation",
    "MAX_EPISODE_STEPS",
]

__version__ = "0.1.0"

_TORCH_PARTS = {"FFNN", "load_controller", "save_controller", "ControllerFileError"}


def __getattr__(name):
    # The torch controller loads on first use, so the env, the evaluator and the deploy
    # tools start without importing torch (about 1.5 s).
    if name in _TORCH_PARTS:
        from . import controller

        return getattr(controller, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

if "AssistiveArmReach-v0" not in registry:
    register(
        id="AssistiveArmReach-v0",
        entry_point="assistive_arm_gym.envs.reach_env:AssistiveArmReachEnv",
        vector_entry_point="assistive_arm_gym.envs.reach_env:AssistiveArmReachVectorEnv",
        max_episode_steps=MAX_EPISODE_STEPS,
        # Gymnasium's passive checker warns on every vector reward (as for MO-Gymnasium's
        # envs); the full check_env runs in the tests instead.
        disable_env_checker=True,
    )
