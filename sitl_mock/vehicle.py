"""Arming, flight modes, offboard rules and failsafes: the vehicle's state machine.

Pure: every call takes the simulated time ``t`` (s) and what the vehicle
knows of itself (``Nav``); nothing here touches sockets or clocks. Results
are MAV_RESULT values, chosen as PX4's commander answers (a refused arm or
mode change is TEMPORARILY_REJECTED) or, in the ArduPilot flavour, as
ArduCopter answers (a refused disarm is FAILED). The rules were checked against
PX4 1.15.4 and ArduCopter 4.5.7 by tests/integration/test_conformance.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from .modes import Mode
from .onboard import PositionSetpoint
from .params import ParamTable
from .setpoints import ActuatorSetpoint, AttitudeSetpoint, Setpoint

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED

#: A gap longer than this (s) restarts the setpoint stream (PX4's 2 Hz minimum).
STREAM_GAP_S = 0.5
#: COMMAND_LONG param2 value that forces arming/disarming (PX4 and ArduPilot).
FORCE_MAGIC = 21196
#: Within this distance (m) of its target altitude a takeoff is complete.
TAKEOFF_TOLERANCE_M = 0.15
#: RTL starts descending within this horizontal distance (m) of home.
RTL_ARRIVE_M = 0.5

#: COM_OBL_RC_ACT values -> the mode taken (None: disarm). Manual needs RC, so it lands.
OFFBOARD_LOSS_ACTION = {
    0: Mode.POSCTL,
    1: Mode.ALTCTL,
    2: Mode.LAND,
    3: Mode.RTL,
    4: Mode.LAND,
    5: Mode.HOLD,
    6: None,
    7: None,
}
#: Modes that hold position when there is nothing else to do.
HOLD_MODES = (Mode.HOLD, Mode.POSCTL, Mode.ALTCTL, Mode.LOITER)
#: Modes that need a pilot's sticks, which the mock has none of (PX4 refuses them without
#: RC; ArduCopter SITL, which always has an RC input, takes STABILIZE, its boot mode).
RC_MODES = (Mode.MANUAL, Mode.STABILIZED, Mode.ACRO)
ARDUPILOT_RC_MODES = (Mode.MANUAL, Mode.ACRO)
#: Modes PX4 leaves at a disarm for the mode the user chose before them (its
#: UserModeIntention): after a landing PX4 is back in, e.g., OFFBOARD.
TRANSIENT_MODES = (Mode.LAND, Mode.RTL, Mode.TAKEOFF)


@dataclass(frozen=True)
class Nav:
    """The vehicle's view of itself: NED position (m), velocity (m/s), yaw and tilt (rad)."""

    position: np.ndarray
    velocity: np.ndarray
    yaw: float
    tilt: float
    landed: bool

    @property
    def finite(self) -> bool:
        """True when the state is usable (a diverged plant refuses to arm)."""
        return bool(np.all(np.isfinite(self.position)) and np.all(np.isfinite(self.velocity)))


class Vehicle:
    """The commander: armed flag, mode, setpoint bookkeeping and failsafes.

    ``flavour`` ``"px4"`` follows PX4 (OFFBOARD warm-up and loss failsafe);
    ``"ardupilot"`` treats OFFBOARD as GUIDED (no warm-up; a stale setpoint
    holds position after GUID_TIMEOUT).
    """

    def __init__(self, params: ParamTable, flavour: str = "px4", boot_s: float = 0.0) -> None:
        self.params = params
        self.flavour = flavour
        self.boot_s = boot_s  # simulated s before the pre-arm checks pass (EKF alignment)
        self.armed = False
        # ArduCopter boots in STABILIZE, PX4 in AUTO.LOITER (Hold).
        self.mode = Mode.STABILIZED if flavour == "ardupilot" else Mode.HOLD
        self._after_disarm = self.mode  # the mode PX4 goes back to after a LAND / RTL
        self.has_flown = False
        self.home = np.zeros(3)
        self.events: list[str] = []
        self._armed_at = 0.0
        self._landed_since: float | None = None
        self._setpoint: Setpoint | None = None
        self._last_sp_t: float | None = None
        self._stream_start = 0.0
        self._hold: PositionSetpoint | None = None
        self._rtl_descending = False

    # ------------------------------------------------------------------ setpoints

    def setpoint(self, sp: Setpoint, t: float) -> None:
        """Record an external setpoint received at ``t`` (s)."""
        if self._last_sp_t is None or t - self._last_sp_t > STREAM_GAP_S:
            self._stream_start = t
        self._last_sp_t = t
        self._setpoint = sp

    def _setpoint_age(self, t: float) -> float:
        return math.inf if self._last_sp_t is None else t - self._last_sp_t

    def offboard_ready(self, t: float) -> bool:
        """True when the offboard signal is present: a setpoint within COM_OF_LOSS_T (PX4's
        offboard check; no warm-up: 0.3 s of a 20 Hz stream is enough for a real PX4)."""
        return self._setpoint_age(t) <= self.params["COM_OF_LOSS_T"]

    @property
    def rc_modes(self) -> tuple[Mode, ...]:
        return ARDUPILOT_RC_MODES if self.flavour == "ardupilot" else RC_MODES

    # ------------------------------------------------------------------ commands

    def arm(self, t: float, nav: Nav, force: bool = False) -> int:
        """COMPONENT_ARM_DISARM(1): refused when it would be unsafe, as PX4 does."""
        if self.armed:
            return ACCEPTED
        if not nav.finite:
            return REJECTED
        if not force:
            refusal = self.arming_refusal(t, nav)
            if refusal:
                self.events.append(f"Arming denied: {refusal}")
                return REJECTED
        self.armed, self._armed_at, self.has_flown = True, t, False
        self._landed_since = t if nav.landed else None
        self._enter(self.mode, nav)
        self.events.append("Armed")
        return ACCEPTED

    def arming_refusal(self, t: float, nav: Nav) -> str | None:
        """Why arming would be refused now (None: it would be accepted)."""
        if t < self.boot_s:
            return "estimator not aligned yet"
        if not nav.landed:
            return "vehicle is not landed"
        if math.degrees(nav.tilt) > self.params["COM_ARM_MAX_TILT"]:
            return "tilt too large"
        if self.mode in (Mode.LAND, Mode.RTL) or self.mode in self.rc_modes:
            return f"mode {self.mode.value} not suitable"
        if self.mode is Mode.OFFBOARD and self.flavour == "px4" and not self.offboard_ready(t):
            return "no offboard setpoints"
        if self.flavour == "px4" and self.mode in (Mode.POSCTL, Mode.ALTCTL):
            # PX4 takes these modes disarmed but arms in them only with a manual control input.
            return f"mode {self.mode.value} needs RC"
        return None

    def disarm(self, t: float, nav: Nav, force: bool = False) -> int:
        """COMPONENT_ARM_DISARM(0): refused in the air unless forced (PX4:
        TEMPORARILY_REJECTED; ArduCopter, before land-complete: FAILED)."""
        if not self.armed:
            return ACCEPTED
        if not nav.landed and not force:
            self.events.append("Disarming denied: not landed")
            return FAILED if self.flavour == "ardupilot" else REJECTED
        self._disarm("Disarmed")
        return ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.events.append(why)
        # ArduCopter stays in LAND / RTL; PX4 returns to the mode the user chose last.
        if self.flavour == "px4" and self.mode in TRANSIENT_MODES:
            self.mode = self._after_disarm

    def set_mode(self, mode: Mode, t: float, nav: Nav) -> int:
        """DO_SET_MODE / SET_MODE: RC modes are refused; OFFBOARD armed without a fresh
        setpoint is refused (disarmed, PX4 takes it and checks the signal at arming)."""
        if mode in self.rc_modes:
            self.events.append(f"Mode {mode.value} needs RC")
            return REJECTED
        if (
            mode is Mode.OFFBOARD
            and self.flavour == "px4"
            and self.armed
            and not self.offboard_ready(t)
        ):
            self.events.append("Offboard rejected: no setpoint stream")
            return REJECTED
        if mode not in TRANSIENT_MODES:
            self._after_disarm = mode
        if mode is Mode.TAKEOFF:
            return self.takeoff(t, nav, None)
        self._enter(mode, nav)
        return ACCEPTED

    def takeoff(self, t: float, nav: Nav, altitude: float | None) -> int:
        """NAV_TAKEOFF to ``altitude`` m above home (None: MIS_TAKEOFF_ALT)."""
        if altitude is not None and not (math.isfinite(altitude) and 0.0 < altitude < 1e3):
            return DENIED
        alt = self.params["MIS_TAKEOFF_ALT"] if altitude is None else altitude
        self.mode = Mode.TAKEOFF
        self._hold = PositionSetpoint(
            position=np.array([nav.position[0], nav.position[1], self.home[2] - alt]),
            yaw=nav.yaw,
        )
        return ACCEPTED

    def _enter(self, mode: Mode, nav: Nav) -> None:
        self.mode = mode
        self._rtl_descending = False
        if mode is Mode.TAKEOFF and self._hold is not None:
            return
        self._hold = PositionSetpoint(position=nav.position.copy(), yaw=nav.yaw)

    # ------------------------------------------------------------------ the loop

    def update(self, t: float, nav: Nav) -> Setpoint | None:
        """Advance failsafes and auto modes; the setpoint to track now (None: motors off)."""
        self._land_detector(t, nav)
        if not self.armed:
            return None
        if self.mode is Mode.OFFBOARD:
            return self._offboard(t, nav)
        if self.mode is Mode.TAKEOFF:
            return self._takeoff(nav)
        if self.mode is Mode.RTL:
            return self._rtl(nav)
        if nav.landed and self.mode in (*HOLD_MODES, Mode.LAND, Mode.STABILIZED):
            return None
        if self.mode is Mode.LAND:
            return self._land_setpoint()
        return self._hold

    def _land_detector(self, t: float, nav: Nav) -> None:
        if not self.armed:
            self._landed_since = None
            return
        if not nav.landed:
            self.has_flown, self._landed_since = True, None
            return
        if self._landed_since is None:
            self._landed_since = t
        delay = self.params["COM_DISARM_LAND"]
        prflt = self.params["COM_DISARM_PRFLT"]
        if self.has_flown and delay >= 0.0 and t - self._landed_since >= delay:
            self._disarm("Landing detected, disarmed")
        elif not self.has_flown and prflt > 0.0 and t - self._armed_at >= prflt:
            self._disarm("Disarmed: no takeoff")

    def _offboard(self, t: float, nav: Nav) -> Setpoint | None:
        if self.flavour == "ardupilot":
            if self._setpoint_age(t) <= self.params["GUID_TIMEOUT"]:
                return self._setpoint
            return None if nav.landed else self._hold
        if self._setpoint_age(t) <= self.params["COM_OF_LOSS_T"]:
            return self._setpoint
        action = OFFBOARD_LOSS_ACTION[int(self.params["COM_OBL_RC_ACT"])]
        self.events.append("Failsafe: offboard lost")
        if action is None:
            self._disarm("Failsafe: disarmed")
            return None
        self._enter(action, nav)
        return self.update(t, nav)

    def _takeoff(self, nav: Nav) -> PositionSetpoint:
        assert self._hold is not None
        if abs(nav.position[2] - self._hold.position[2]) < TAKEOFF_TOLERANCE_M:
            if self.flavour == "ardupilot":
                # ArduCopter hovers in GUIDED after a takeoff; drop older setpoints.
                self.mode, self._last_sp_t = Mode.OFFBOARD, None
            else:
                self.mode = Mode.HOLD
        return self._hold

    def _land_setpoint(self) -> PositionSetpoint:
        assert self._hold is not None
        land = self.params["MPC_LAND_SPEED"]
        pos = np.array([self._hold.position[0], self._hold.position[1], np.nan])
        vel = np.array([0.0, 0.0, land])
        return PositionSetpoint(position=pos, velocity=vel, yaw=self._hold.yaw)

    def _rtl(self, nav: Nav) -> Setpoint | None:
        assert self._hold is not None
        if not self._rtl_descending:
            self._hold.position[:2] = self.home[:2]
            if math.hypot(*(nav.position[:2] - self.home[:2])) < RTL_ARRIVE_M:
                self._rtl_descending = True
            return self._hold
        return None if nav.landed else self._land_setpoint()


__all__ = ["ActuatorSetpoint", "AttitudeSetpoint", "Nav", "Vehicle"]
