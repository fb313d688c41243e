"""The real arm: servo boards over serial, calibration, trajectory playback and board emulators.

The path from a joint trajectory to bytes on the wire::

    Trajectory (t, q)  --plan_motion-->  MotionPlan (one pose per 1/rate_hz: settle, approach,
        trajectory, return)  --validate_plan-->  problems (none, or nothing is sent)
        --Calibration.pulses-->  {channel: µs}  --Board.move-->  SSC-32 / Maestro bytes

``assistive-arm deploy`` is :func:`run_real_arm` behind a CLI; ``assistive-arm emulator`` runs a
:class:`BoardEmulator` on a pseudo-terminal.
"""
