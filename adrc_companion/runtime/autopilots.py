"""One adapter per autopilot: what PX4 and ArduCopter each need beyond common MAVLink.

An adapter knows its autopilot's parameters, the telemetry streams to ask for, its modes
(control, hold, land) and how to set them, the failsafe for the companion's death, which
outputs it refuses and why, what SET_ATTITUDE_TARGET.thrust means there, and whether it
takes off by itself. ``configure`` runs these choices in the order the autopilot needs.

sitl-mock (found by its MOCK_THR_FS parameter) speaks the dialect of either, so it is a
flag (``mock``) on the adapter of the dialect it speaks, not a third adapter: it differs
only by what it lacks (the real firmware's loops, failsafes and refusals) and by taking
the actuator output.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..link import ardupilot as ap
from ..link import connection as conn_mod
from ..link import setpoints as sp
from ..link.connection import ARDUPILOT, PX4, Link, mode_name
from ..link.telemetry import TelemetryDecoder
from . import safety
from .options import EXIT_REFUSED, EXIT_USAGE, FlightError, FlyOptions
from .outputs import CLIMB_GAIN, BoostCompensatedThrust, ClimbRateThrust, NormalisedThrust, Thrust

#: sitl-mock's parameter, absent on real firmware: how the mock is recognised.
MOCK_PARAM = "MOCK_THR_FS"
PARAMS_MOCK = ["MOCK_TRQ_FS_R", "MOCK_TRQ_FS_P", "MOCK_TRQ_FS_Y", "MOCK_LOCKSTEP"]
#: ArduCopter's defaults (cm/s) when WPNAV_SPEED_UP/DN cannot be read.
WPNAV_SPEED_DEFAULTS = {"WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0}
#: GUID_OPTIONS bit: SET_ATTITUDE_TARGET.thrust is a thrust, not a climb rate.
GUID_THRUST = 8
#: Streams every autopilot is asked for (Hz; -1 off), after its own.
COMMON_STREAMS = {"ATTITUDE_QUATERNION": -1, "HIGHRES_IMU": -1, "GLOBAL_POSITION_INT": 5.0,
                  "EXTENDED_SYS_STATE": 10.0, "SYS_STATUS": 2.0}  # fmt: skip


class Autopilot:
    """An autopilot reached over ``link``, with the parameters read at connect."""

    name: str
    #: The mode the companion flies in, as the operator knows it.
    control_mode_label: str
    #: Read at connect; with the mock's (``PARAMS_MOCK``) when it is sitl-mock.
    PARAMS: ClassVar[list[str]]
    #: The command whose COMMAND_ACK answers the land request.
    LAND_COMMAND: int
    #: Setpoints must stream for ``WARMUP_S`` before the control mode is asked for.
    warms_up = False

    def __init__(
        self, link: Link, params: dict[str, float], opts: FlyOptions, say: Callable[[str], None]
    ) -> None:
        self.link, self.params, self.opts, self.say = link, params, opts, say
        self.mock = MOCK_PARAM in params
        self.output = opts.output
        self.behind_autopilot = False
        self.thrust_meaning: str | None = None  # ArduCopter: "climb_rate" or "thrust"
        self.angle_boost = False

    @classmethod
    def read_params(cls, link: Link) -> dict[str, float]:
        """This autopilot's parameters, and the mock's if it is sitl-mock."""
        params = link.read_params(cls.PARAMS, timeout=3.0)
        if MOCK_PARAM in params:
            params.update(link.read_params(cls.PARAMS + PARAMS_MOCK, timeout=2.0))
        return params

    def check_lockstep(self) -> None:
        """``--lockstep`` needs a vehicle whose time waits for the setpoints."""
        if self.opts.lockstep and self.params.get("MOCK_LOCKSTEP") != 1.0:
            what = "sitl-mock in real time" if self.mock else f"a real {self.name}"
            raise FlightError(
                f"--lockstep needs sitl-mock --lockstep (MOCK_LOCKSTEP = 1); this is {what}, "
                "whose time does not wait for setpoints: fly without --lockstep",
                EXIT_USAGE,
            )

    def configure(self, decoder: TelemetryDecoder, behind_apply: str) -> None:
        """Set the vehicle up and choose the output (``output``, ``behind_autopilot``,
        ``thrust_meaning``), or refuse with a ``FlightError``. ``behind_apply`` is
        ``controllers.proposed.behind_autopilot.apply`` ("never" for other controllers)."""
        raise NotImplementedError

    def _choose_output(self, behind_apply: str) -> None:
        """``auto``: the actuator output on the mock, attitude elsewhere; the actuator
        output only on the mock; the position loop behind the autopilot's inner loop."""
        if self.output == "auto":
            self.output = "actuator" if self.mock else "attitude"
        if self.output == "actuator" and not self.mock:
            raise FlightError(self._actuator_refusal(), EXIT_USAGE)
        if self.output != "actuator" and self._behind(behind_apply):
            self.behind_autopilot = True
            self.say("position loop: controllers.proposed.behind_autopilot (docs/tuning.md)")

    def _actuator_refusal(self) -> str:
        raise NotImplementedError

    def _behind(self, apply: str) -> bool:
        """Whether the position loop is tuned for this autopilot's attitude loop."""
        return apply == "always"

    def thrust(self, norm: sp.Normalisation) -> Thrust:
        """The encoder of SET_ATTITUDE_TARGET.thrust."""
        return NormalisedThrust(norm)

    def thrust_field(self) -> dict | None:
        """What SET_ATTITUDE_TARGET.thrust carried, for metrics.json (ArduCopter only)."""
        return None

    @property
    def takes_off(self) -> bool:
        """The autopilot takes off by itself once armed (the companion waits in silence)."""
        return False

    def streams(self, rate_hz: float) -> dict[str, float]:
        """Telemetry to ask for: message name -> Hz (-1 off, 0 the default rate)."""
        raise NotImplementedError

    def mode_name(self, custom_mode: int) -> str:
        return mode_name(self.name, custom_mode)

    def is_control_mode(self, custom_mode: int) -> bool:
        raise NotImplementedError

    def is_hold_mode(self, custom_mode: int) -> bool:
        raise NotImplementedError

    def set_control_mode(self) -> None:
        raise NotImplementedError

    def set_hold_mode(self) -> None:
        raise NotImplementedError

    def set_mode(self, custom_mode: int) -> None:
        """Back to a mode of before (``custom_mode`` as its HEARTBEAT showed it)."""
        raise NotImplementedError

    def land(self) -> None:
        raise NotImplementedError

    def take_off(self, height: float) -> None:
        """MAV_CMD_NAV_TAKEOFF to ``height`` (m above the EKF origin)."""
        self.link.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, height)


class Px4(Autopilot):
    """PX4 in OFFBOARD (main mode 6), which drops SET_ACTUATOR_CONTROL_TARGET."""

    name = PX4
    control_mode_label = "OFFBOARD"
    PARAMS: ClassVar[list[str]] = ["MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", MOCK_PARAM]
    LAND_COMMAND = mavlink.MAV_CMD_NAV_LAND
    warms_up = True
    HOLD = (4, 3)  # AUTO.LOITER

    def configure(self, decoder: TelemetryDecoder, behind_apply: str) -> None:
        self._choose_output(behind_apply)
        self._offboard_loss()

    def _actuator_refusal(self) -> str:
        ver = self._version()
        vtext = "" if ver is None else f" {ver[0]}.{ver[1]}"
        return (
            f"PX4{vtext} decodes and ignores SET_ACTUATOR_CONTROL_TARGET (since 1.14; "
            "no MOCK_THR_FS parameter, so this is not sitl-mock): refusing to fly "
            "blind. Use --output attitude (or rates)."
        )

    def _version(self) -> tuple[int, int] | None:
        v = self.link.autopilot_version
        if v is None or not v.flight_sw_version:
            return None
        return (v.flight_sw_version >> 24 & 0xFF, v.flight_sw_version >> 16 & 0xFF)

    def _behind(self, apply: str) -> bool:
        # Measured behind a real PX4's attitude loop only (docs/tuning.md).
        return super()._behind(apply) or (apply == "px4" and not self.mock)

    def _offboard_loss(self) -> None:
        """PX4's failsafe for a companion that dies: set it (``--offboard-loss``) or warn
        when it needs RC."""
        want = self.opts.offboard_loss
        timeout = self.params.get("COM_OF_LOSS_T", math.nan)
        if want == "keep":
            warning = safety.offboard_loss_warning(self.params.get("COM_OBL_RC_ACT"))
            if warning is not None:
                self.say(warning)
            return
        value = safety.OFFBOARD_LOSS_CHOICES[want]
        if self.params.get("COM_OBL_RC_ACT") != value:
            if not self.link.set_param("COM_OBL_RC_ACT", value, integer=True):
                raise FlightError(f"could not set COM_OBL_RC_ACT = {value}", EXIT_REFUSED)
            self.params["COM_OBL_RC_ACT"] = float(value)
        self.say(
            f"offboard-loss failsafe: {safety.PX4_OFFBOARD_LOSS[value]} (COM_OBL_RC_ACT = "
            f"{value}) {timeout:g} s after the last setpoint (COM_OF_LOSS_T)"
        )

    def streams(self, rate_hz: float) -> dict[str, float]:
        if self.opts.lockstep:  # the mock answers each setpoint with one ODOMETRY
            plan = {"ATTITUDE": -1, "LOCAL_POSITION_NED": -1, "ODOMETRY": 0}
        else:
            plan = {"ODOMETRY": rate_hz, "ATTITUDE": 10.0, "LOCAL_POSITION_NED": 10.0}
        return {**plan, **COMMON_STREAMS}

    def is_control_mode(self, custom_mode: int) -> bool:
        return (custom_mode >> 16) & 0xFF == conn_mod.PX4_OFFBOARD_MAIN

    def is_hold_mode(self, custom_mode: int) -> bool:
        return ((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF) == self.HOLD

    def set_control_mode(self) -> None:
        self.link.set_px4_mode(conn_mod.PX4_OFFBOARD_MAIN)

    def set_hold_mode(self) -> None:
        self.link.set_px4_mode(*self.HOLD)

    def set_mode(self, custom_mode: int) -> None:
        self.link.set_px4_mode(custom_mode >> 16 & 0xFF, custom_mode >> 24 & 0xFF)

    def land(self) -> None:
        self.link.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, 0)


class ArduCopter(Autopilot):
    """ArduCopter in GUIDED: it takes off itself (NAV_TAKEOFF), and what
    SET_ATTITUDE_TARGET.thrust means depends on GUID_OPTIONS."""

    name = ARDUPILOT
    control_mode_label = "GUIDED"
    #: The climb-rate thrust scales with WPNAV_SPEED_UP/DN (not PILOT_SPEED_*:
    #: GCS_Mavlink.cpp uses wp_nav's default speeds); with GUID_OPTIONS bit 3 the thrust
    #: gets ArduCopter's angle boost (ATC_ANGLE_BOOST) on top.
    PARAMS: ClassVar[list[str]] = [
        "MOT_THST_HOVER", "GUID_OPTIONS", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "ATC_ANGLE_BOOST",
    ]  # fmt: skip
    LAND_COMMAND = mavlink.MAV_CMD_DO_SET_MODE  # LAND is a mode here

    @classmethod
    def read_params(cls, link: Link) -> dict[str, float]:
        # The second read (which also asks again for the first list) runs on real
        # ArduCopter too, not only on the mock.
        params = link.read_params(cls.PARAMS, timeout=3.0)
        params.update(link.read_params(cls.PARAMS + PARAMS_MOCK, timeout=2.0))
        return params

    def configure(self, decoder: TelemetryDecoder, behind_apply: str) -> None:
        if not self.mock:  # sample times on ArduCopter's loop grid
            self.params.update(
                self.link.read_params([ap.LOOP_RATE_PARAM, *ap.FAILSAFE_PARAMS], 2.0)
            )
            decoder.clock.period_us = ap.loop_period_us(self.params)
        self._choose_output(behind_apply)
        if self.output != "actuator":
            self._choose_thrust_meaning()
            if ap.LOOP_RATE_PARAM in self.params:  # ArduCopter's own loops (not the mock's)
                self._refuse_untracked_output()
        if not self.mock:  # after any refusal: a refused flight leaves the vehicle as it was
            self._failsafe()

    def _failsafe(self) -> None:
        """The failsafe for the companion's death (``link.ardupilot``): set with
        ``--gcs-failsafe``, else a warning."""
        link, o = self.link, self.opts
        sysid = conn_mod.SOURCE_SYSTEM
        if o.gcs_failsafe is not None:
            for name, value in ap.failsafe_wanted(o.gcs_failsafe, o.gcs_failsafe_timeout_s,
                                                  sysid).items():  # fmt: skip
                if self.params.get(name) != value:
                    if not link.set_param(name, value, integer=name != "FS_GCS_TIMEOUT"):
                        raise FlightError(f"--gcs-failsafe: could not set {name} = {value:g}",
                                          EXIT_USAGE)  # fmt: skip
                    self.params[name] = value
            self.say(
                f"GCS failsafe: ArduCopter takes {o.gcs_failsafe} (FS_GCS_ENABLE = "
                f"{ap.GCS_FAILSAFE_ACTIONS[o.gcs_failsafe]}) when the companion's HEARTBEAT "
                f"(system {sysid} = SYSID_MYGCS) stops for {o.gcs_failsafe_timeout_s:g} s"
            )
            return
        why = ap.failsafe_state(self.params, sysid)
        if why is not None:
            guid = self.params.get("GUID_TIMEOUT", 3.0)
            self.say(
                f"warning: no failsafe acts if the companion dies ({why}): ArduCopter keeps "
                f"the last setpoint for GUID_TIMEOUT = {guid:g} s, then holds its altitude but "
                "not its position, GUIDED and armed. --gcs-failsafe land (or rtl, brake-land) "
                "makes its GCS failsafe act when the companion's HEARTBEAT stops"
            )

    def _actuator_refusal(self) -> str:
        return (
            "ArduPilot does not take SET_ACTUATOR_CONTROL_TARGET in GUIDED: "
            "use --output attitude (or rates)"
        )

    def _choose_thrust_meaning(self) -> None:
        """GUID_OPTIONS bit 3 decides what SET_ATTITUDE_TARGET.thrust means."""
        if "GUID_OPTIONS" not in self.params:
            self.say("GUID_OPTIONS unreadable: assuming ArduCopter's default 0 (climb rate)")
        guid = int(self.params.get("GUID_OPTIONS", 0))
        if not guid & GUID_THRUST:
            self.thrust_meaning = ClimbRateThrust.meaning
            up, dn = (self._wpnav_speed(n) for n in WPNAV_SPEED_DEFAULTS)
            self.say(
                f"ArduPilot GUID_OPTIONS = {guid} (bit 3 clear): SET_ATTITUDE_TARGET.thrust is "
                f"a climb rate; sending 0.5 + v_z / (2 x {up:g} m/s WPNAV_SPEED_UP | {dn:g} m/s "
                "WPNAV_SPEED_DN), v_z from the position TD + "
                f"{CLIMB_GAIN:g}/s x height error; the autopilot holds the height, the cascade "
                "plans its tilt for the reference's vertical acceleration "
                "(set GUID_OPTIONS |= 8 to send thrust)"
            )
            return
        self.thrust_meaning = NormalisedThrust.meaning
        self.angle_boost = self.params.get("ATC_ANGLE_BOOST", 1.0) != 0.0
        boost = (
            "ATC_ANGLE_BOOST on: thrust x cos(tilt), ArduCopter divides by it"
            if self.angle_boost
            else "ATC_ANGLE_BOOST off"
        )
        self.say(
            f"ArduPilot GUID_OPTIONS = {guid} (bit 3 set): SET_ATTITUDE_TARGET.thrust is "
            f"a thrust; sending normalised thrust ({boost})"
        )

    def _refuse_untracked_output(self) -> None:
        """Real ArduCopter: refuse the outputs that missed their targets there (issue 20:
        rms 0.05 m, attitude-command oscillation 0.05 rad), saying why (docs/tuning.md)."""
        if self.thrust_meaning != ClimbRateThrust.meaning:
            raise FlightError(
                "ArduCopter with GUID_OPTIONS bit 3 (thrust): the position loop cycles through "
                "ArduCopter's throttle and attitude loops (0.15-0.28 rad at 1.7-2.1 Hz on the "
                "helix in SITL 4.5.7, target 0.05): refusing. Clear GUID_OPTIONS bit 3 "
                "(climb rate) and use --output attitude",
                EXIT_USAGE,
            )
        if self.output == "rates":
            raise FlightError(
                "ArduCopter integrates body-rate setpoints into its attitude target, so the "
                "rates output's attitude error on the measured attitude is unstable in yaw "
                "(IAE 8.5-12.8 on the helix, SITL 4.5.7); closed on a model of that target "
                "(commit 6e6d919) the yaw held (IAE 0.04) but the position rms was 0.06-0.09 m "
                "(target 0.05): refusing. Use --output attitude",
                EXIT_USAGE,
            )

    def _wpnav_speed(self, name: str) -> float:
        """WPNAV_SPEED_UP/DN in m/s (ArduCopter's default if unreadable or not positive)."""
        value = self.params.get(name, WPNAV_SPEED_DEFAULTS[name])
        if not (math.isfinite(value) and value > 0.0):
            value = WPNAV_SPEED_DEFAULTS[name]
        return value / 100.0

    def thrust(self, norm: sp.Normalisation) -> Thrust:
        if self.thrust_meaning == ClimbRateThrust.meaning:
            return ClimbRateThrust(*(self._wpnav_speed(n) for n in WPNAV_SPEED_DEFAULTS))
        return BoostCompensatedThrust(norm) if self.angle_boost else NormalisedThrust(norm)

    def thrust_field(self) -> dict | None:
        if self.output == "actuator":
            return None
        guid = self.params.get("GUID_OPTIONS")
        return {
            "guid_options": None if guid is None else int(guid),
            "meaning": self.thrust_meaning,
            "wpnav_speed_up_dn_m_s": [self._wpnav_speed(n) for n in WPNAV_SPEED_DEFAULTS],
            "angle_boost_compensated": self.angle_boost,
        }

    @property
    def takes_off(self) -> bool:
        # GUIDED's own take-off; the actuator output (the mock only) flies from the ground.
        return self.output != "actuator"

    def streams(self, rate_hz: float) -> dict[str, float]:
        rate = ap.telemetry_rate(self.params, rate_hz)
        if rate != rate_hz:
            self.say(f"telemetry at {rate:g} Hz, a whole fraction of ArduCopter's loop "
                     f"(SCHED_LOOP_RATE {self.params['SCHED_LOOP_RATE']:g} Hz)")  # fmt: skip
        plan = {"ATTITUDE": rate, "LOCAL_POSITION_NED": rate, "ODOMETRY": -1}
        # SITL's truth and the EKF origin, for `adrc-companion truth` (tlog only).
        plan.update({"SIM_STATE": 50.0, "GPS_GLOBAL_ORIGIN": 1.0})
        return {**plan, **COMMON_STREAMS}

    def is_control_mode(self, custom_mode: int) -> bool:
        return custom_mode == conn_mod.COPTER_GUIDED

    def is_hold_mode(self, custom_mode: int) -> bool:
        return custom_mode == conn_mod.COPTER_BRAKE

    def set_control_mode(self) -> None:
        self.link.set_copter_mode(conn_mod.COPTER_GUIDED)

    def set_hold_mode(self) -> None:
        # BRAKE holds without RC; LOITER follows the throttle stick (SITL's: down)
        self.link.set_copter_mode(conn_mod.COPTER_BRAKE)

    def set_mode(self, custom_mode: int) -> None:
        self.link.set_copter_mode(custom_mode)

    def land(self) -> None:
        self.link.set_copter_mode(conn_mod.COPTER_LAND)


AUTOPILOTS: dict[str, type[Autopilot]] = {PX4: Px4, ARDUPILOT: ArduCopter}


def version_text(link: Link) -> str:
    """The autopilot's software version from AUTOPILOT_VERSION, as ``major.minor.patch``."""
    v = link.autopilot_version
    if v is None:
        return "(version unknown)"
    sw = v.flight_sw_version
    return f"{sw >> 24 & 0xFF}.{sw >> 16 & 0xFF}.{sw >> 8 & 0xFF}"
