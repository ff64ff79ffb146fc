"""What ``adrc-companion fly`` is asked to do, and how a flight ends (exit codes)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_TAKEN, EXIT_FAULT, EXIT_INTERNAL = 0, 1, 2, 3, 4, 5


@dataclass
class FlyOptions:
    """What ``adrc-companion fly`` was asked to do."""

    connect: str
    trajectory: str = "helix"
    duration: float | None = None
    rate_hz: float = 500.0
    output: str = "auto"  # auto | actuator | attitude | rates
    autopilot: str = "auto"  # auto | px4 | ardupilot
    lockstep: bool = False
    frame: str = "relative"  # relative (to the take-off point) | absolute (the EKF's frame)
    log_dir: Path | None = None
    controller: str = "Proposed"
    takeoff_s: float | None = None
    stale_s: float = 0.25
    gap_s: float = 0.05  # a longer hole between samples restarts the observers
    hold_after_s: float = 1.0
    heartbeat_timeout_s: float = 15.0
    offboard_loss: str = "keep"  # keep | land | hold | return (PX4's COM_OBL_RC_ACT)
    ready_timeout_s: float = 120.0  # wait this long for pre-arm checks and an estimate
    land_timeout_s: float = 60.0
    rt_priority: int = 0  # SCHED_FIFO priority of the loop (0: the normal scheduler)
    busy_poll: bool = False  # wait for telemetry spinning, not asleep (one CPU busy)
    gcs_failsafe: str | None = None  # ArduPilot: FS_GCS_ENABLE action on our HEARTBEAT's loss
    gcs_failsafe_timeout_s: float = 3.0
    inject_nan_at: float | None = None  # test hook: NaN torque from this flight time (s)
    inject_error_at: float | None = None  # test hook: an exception in the loop at this time (s)
    quiet: bool = False


class FlightError(Exception):
    """Ends the flight with ``code`` and a one-line message (no traceback)."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code
