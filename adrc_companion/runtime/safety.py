"""The companion's watchdogs and its safe command.

* ``Watchdog``: stale telemetry. No fresh sample (newer data time) for ``stale_s``
  seconds of wall clock (``time.monotonic``) -> a fault.
* ``check_command``: NaN/Inf anywhere in the controller's output or the encoded setpoint,
  or an encoded value beyond ``ENVELOPE_FACTOR`` x full scale / a commanded tilt beyond
  ``tilt_envelope`` -> a fault. Saturation inside the envelope is clipped and reported
  (``saturated``), not a fault.
* ``FaultLatch``: while a fault lasts the loop sends ``safe_command`` (level, hover
  thrust) instead of the controller's output; a fault that lasts ``hold_after_s``
  asks the autopilot to hold position (PX4 AUTO.LOITER, ArduCopter BRAKE) and the
  companion stops commanding.
* Someone else changing the mode or disarming is not a fault the companion handles: it
  stops commanding at once (``runtime.phases``).

Nothing here touches sockets: the loop acts on what these return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: PX4's COM_OBL_RC_ACT, what it does when offboard setpoints stop for COM_OF_LOSS_T s.
PX4_OFFBOARD_LOSS = {0: "Position mode", 1: "Altitude mode", 2: "Manual", 3: "Return",
                     4: "Land", 5: "Hold", 6: "Terminate", 7: "Disarm"}  # fmt: skip
#: The actions that hand the vehicle to a pilot's sticks: with no RC it is nobody's (on PX4
#: SIH it hit the ground 2 s after the failsafe, 4.3 m away).
PX4_LOSS_NEEDS_RC = (0, 1, 2)
#: ``fly --offboard-loss`` choices -> COM_OBL_RC_ACT.
OFFBOARD_LOSS_CHOICES = {"land": 4, "hold": 5, "return": 3}


def offboard_loss_warning(action: float | None) -> str | None:
    """A warning when PX4's offboard-loss action needs RC (None: no advice needed)."""
    if action is None or int(action) not in PX4_LOSS_NEEDS_RC:
        return None
    what = PX4_OFFBOARD_LOSS[int(action)]
    return (
        f"PX4's offboard-loss action is COM_OBL_RC_ACT = {int(action)} ({what}), which needs "
        "a pilot on RC: if this companion dies without one the vehicle is nobody's. Pass "
        "--offboard-loss land|hold|return to set it, or set it in the ground station"
    )


#: Gains of the safe command's level-attitude PD for the actuator output (1/s^2, 1/s).
SAFE_KP, SAFE_KD = 16.0, 8.0


class Watchdog:
    """Stale-telemetry detector on the wall clock."""

    def __init__(self, stale_s: float) -> None:
        self.stale_s = stale_s
        self.last_fresh: float | None = None
        self.stale = False

    def fresh(self, now: float) -> bool:
        """A fresh sample arrived at ``now``; True if it ends a stale period."""
        self.last_fresh = now
        was, self.stale = self.stale, False
        return was

    def check(self, now: float) -> bool:
        """True when no fresh sample has arrived for ``stale_s`` (sets ``stale``)."""
        if self.last_fresh is not None and now - self.last_fresh > self.stale_s:
            self.stale = True
        return self.stale

    def silent_for(self, now: float) -> float:
        return 0.0 if self.last_fresh is None else now - self.last_fresh


@dataclass
class FaultLatch:
    """Tracks how long a fault has lasted (wall clock)."""

    hold_after_s: float
    since: float | None = None
    reason: str = ""
    count: int = 0

    def update(self, fault: str | None, now: float) -> bool:
        """Record the current fault (None: healthy). True once it has persisted."""
        if fault is None:
            self.since, self.reason = None, ""
            return False
        if self.since is None:
            self.since, self.reason = now, fault
            self.count += 1
        return now - self.since >= self.hold_after_s


def check_command(wrench: np.ndarray, encoded: np.ndarray, in_envelope: bool,
                  tilt: float | None = None, tilt_envelope: float = math.radians(45.0),
                  ) -> str | None:  # fmt: skip
    """Why a command must not be sent (None: it may)."""
    if not all(map(math.isfinite, wrench.tolist())):
        return "non-finite controller output"
    if not all(map(math.isfinite, encoded.tolist())):
        return "non-finite setpoint"
    if not in_envelope:
        return "setpoint out of the envelope"
    if tilt is not None and abs(tilt) > tilt_envelope:
        return (
            f"commanded tilt {math.degrees(tilt):.0f} deg beyond {math.degrees(tilt_envelope):.0f}"
        )
    return None


def safe_wrench(state: np.ndarray | None, mass: float, gravity: float,
                inertia: tuple[float, float, float], torque_max: tuple[float, float, float],
                thrust_max: float) -> np.ndarray:  # fmt: skip
    """Level the vehicle at hover thrust, for the actuator output (paper frames).

    A PD on roll and pitch to zero and a damper on the yaw rate; thrust ``m g`` divided by
    the tilt cosine (bounded). Without a usable state: hover thrust, zero torque.
    """
    if state is None or not np.all(np.isfinite(state)):
        return np.array([mass * gravity, 0.0, 0.0, 0.0])
    phi, theta = float(state[6]), float(state[7])
    tilt_cos = max(math.cos(phi) * math.cos(theta), 0.5)
    tau = np.array(
        [
            inertia[0] * (-SAFE_KP * phi - SAFE_KD * state[9]),
            inertia[1] * (-SAFE_KP * theta - SAFE_KD * state[10]),
            inertia[2] * (-SAFE_KD * state[11]),
        ]
    )
    tau = np.clip(tau, -np.array(torque_max), np.array(torque_max))
    return np.array([min(mass * gravity / tilt_cos, thrust_max), *tau])
