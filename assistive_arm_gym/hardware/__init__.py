"""The real arm: servo boards over serial, calibration, trajectory playback and board emulators.

The path from a joint trajectory to bytes on the wire::

    Trajectory (t, q)  --plan_motion-->  MotionPlan (one pose per 1/rate_hz: settle, approach,
        trajectory, return)  --validate_plan-->  problems (none, or nothing is sent)
        --Calibration.pulses-->  {channel: µs}  --Board.move-->  SSC-32 / Maestro bytes

``assistive-arm deploy`` is :func:`run_real_arm` behind a CLI; ``assistive-arm emulator`` runs a
:class:`BoardEmulator` on a pseudo-terminal.
"""

from .board import PORT_ERRORS, Board, BoardError, BoardGarbage, BoardReportedError, BoardTimeout, UnsafeCommand
from .boards import BOARDS, SSC32, Maestro, board_class
from .calibration import (
    JOINT_NAMES,
    Calibration,
    CalibrationError,
    GripperCalibration,
    JointCalibration,
    load_calibration,
    parse_calibration,
)
from .emulator import EMULATORS, BoardEmulator, MaestroEmulator, SSC32Emulator, make_emulator
from .player import (
    EXIT_BOARD,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_REJECTED,
    CommandLog,
    PlayResult,
    RecordingPort,
    encode_commands,
    plan_commands,
    play,
)
from .session import RealArmConfig, default_log_path, run_real_arm, trajectory_from_controller
from .trajectory import (
    TRAJECTORY_HEADER,
    MotionPlan,
    Trajectory,
    TrajectoryError,
    minimum_jerk,
    plan_motion,
    read_trajectory_csv,
    validate_plan,
    wire_time_problems,
    write_trajectory_csv,
)

# The package's public names: the submodules' own __all__ lists, repeated here on purpose so that
# `from assistive_arm_gym.<package> import X` works and every re-export is explicit (not a star import).
__all__ = [
    "PORT_ERRORS",
    "Board",
    "SSC32",
    "Maestro",
    "BOARDS",
    "board_class",
    "BoardError",
    "BoardTimeout",
    "BoardGarbage",
    "BoardReportedError",
    "UnsafeCommand",
    "JOINT_NAMES",
    "Calibration",
    "CalibrationError",
    "JointCalibration",
    "GripperCalibration",
    "load_calibration",
    "parse_calibration",
    "BoardEmulator",
    "SSC32Emulator",
    "MaestroEmulator",
    "EMULATORS",
    "make_emulator",
    "CommandLog",
    "PlayResult",
    "RecordingPort",
    "encode_commands",
    "plan_commands",
    "play",
    "EXIT_OK",
    "EXIT_REJECTED",
    "EXIT_BOARD",
    "EXIT_INTERRUPTED",
    "RealArmConfig",
    "run_real_arm",
    "trajectory_from_controller",
    "default_log_path",
    "TRAJECTORY_HEADER",
    "Trajectory",
    "TrajectoryError",
    "MotionPlan",
    "minimum_jerk",
    "plan_motion",
    "read_trajectory_csv",
    "write_trajectory_csv",
    "validate_plan",
    "wire_time_problems",
]
