"""The companion's flight: connect, engage, fly the plan with the cascade, land, log.

One thread. Each telemetry sample (``link.telemetry``) steps the controller with
``dt`` taken from the samples' own timestamps (the autopilot's clock, the mock's
simulated time in lockstep), never the wall clock; the wall clock
(``time.monotonic``) only measures deadlines, latency and silence.

* Real time (``lockstep=False``): telemetry is requested at ``rate_hz``; each sample is
  answered as soon as it is read. Each sample's deadline is one period after its arrival
  (the kernel's stamp on UDP, so the time it waited while the companion was busy counts).
  When several are waiting (the autopilot sent a burst, or the companion was held up),
  those that can still make their deadline are answered in order, the controller stepping
  on each; older ones are passed over for the newest (``superseded``). A sample is
  missed when the setpoint answering it, or for a superseded one the first setpoint after
  it, goes out later than its deadline. A late sample from the autopilot is not the
  companion's miss (``period_s`` shows it). While no fresh sample comes the last
  setpoint's safe counterpart is re-sent every period.
* Lockstep (``lockstep=True``, against ``sitl-mock --lockstep``): every sample is
  answered, in order, with a setpoint naming its timestamp; the vehicle waits for it,
  so the run is deterministic and as fast as the loop.

Phases: ``warmup`` (PX4: stream idle setpoints for ``WARMUP_S`` of data time) ->
``engage`` (OFFBOARD or GUIDED, arm; ArduPilot also takes off) -> ``fly`` (the
plan: take-off segment, then the trajectory) -> ``land`` (NAV_LAND / LAND, disarm
when on the ground) -> ``done``. ``stopped``: someone else took the vehicle (mode
change or disarm), or a persistent fault made the companion ask for HOLD.

Exit codes: 0 flown (or landed after SIGINT/SIGTERM), 1 the autopilot refused or the
flight could not start, 2 a usage error (bad URL, no heartbeat, unsupported output),
3 another client took control, 4 a persistent fault (the companion asked to hold),
5 an internal error (a bug: the traceback goes to stderr, the companion asks a flying
vehicle to hold, and the run folder is still written).
"""

from __future__ import annotations

import math
import signal
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.scheduling import PacedCollector, use_rt_priority

from .. import frames
from ..config import Config
from ..control.baselines import CONTROLLERS
from ..control.baselines.proposed import behind_autopilot
from ..control.cascade import COLUMN, CascadeController, external_vertical
from ..link import ardupilot as ap
from ..link import connection as conn_mod
from ..link import setpoints as sp
from ..link.connection import ARDUPILOT, PX4, Link, LinkError, mode_name
from ..link.telemetry import Sample, TelemetryDecoder
from ..trajectories import FlightPlan, make_trajectory
from . import readiness, safety, timing

#: PX4 wants setpoints streaming for ~1 s before OFFBOARD; we give it this much data time.
WARMUP_S = 1.1
#: Gain (1/s) of the attitude error in the ``rates`` output and of the altitude error in
#: ArduPilot's climb-rate thrust.
RATE_OUTPUT_GAIN, CLIMB_GAIN = 6.0, 1.0
#: ArduPilot's GUIDED take-off must reach the height within this many seconds of data time
#: plus height / TAKEOFF_MIN_SPEED (m/s), else the companion lands.
TAKEOFF_TIMEOUT_S, TAKEOFF_MIN_SPEED = 10.0, 0.25
#: Ground-station-visible EXTENDED_SYS_STATE.landed_state value for "on ground".
LANDED_ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
#: After touch-down: s (data time) the autopilot's land detector is given to disarm (PX4's
#: COM_DISARM_LAND is 2 s by default) before the companion asks, then the waits between
#: its further requests.
DISARM_WAIT_S, DISARM_RETRY_S = 4.0, (2.0, 4.0)
#: Control-group order (roll, pitch, yaw, thrust) -> the log's (thrust, roll, pitch, yaw).
THRUST_FIRST = np.array([3, 0, 1, 2])
EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_TAKEN, EXIT_FAULT, EXIT_INTERNAL = 0, 1, 2, 3, 4, 5

PARAMS_PX4 = ["MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MOCK_THR_FS"]
PARAMS_MOCK = ["MOCK_TRQ_FS_R", "MOCK_TRQ_FS_P", "MOCK_TRQ_FS_Y", "MOCK_LOCKSTEP"]
#: ArduCopter's: the climb-rate thrust scales with WPNAV_SPEED_UP/DN (not PILOT_SPEED_*:
#: GCS_Mavlink.cpp uses wp_nav's default speeds); with GUID_OPTIONS bit 3 the thrust gets
#: ArduCopter's angle boost (ATC_ANGLE_BOOST) on top.
PARAMS_ARDUPILOT = [
    "MOT_THST_HOVER", "GUID_OPTIONS", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "ATC_ANGLE_BOOST",
]  # fmt: skip
#: ArduCopter's defaults (cm/s) when WPNAV_SPEED_UP/DN cannot be read.
WPNAV_SPEED_DEFAULTS = {"WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0}
#: GUID_OPTIONS bit: SET_ATTITUDE_TARGET.thrust is a thrust, not a climb rate.
GUID_THRUST = 8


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


@dataclass
class Recorder:
    """Per control step, from engagement to the end of the flight (lists -> arrays)."""

    t: list = field(default_factory=list)
    state: list = field(default_factory=list)
    reference: list = field(default_factory=list)
    wrench: list = field(default_factory=list)
    setpoint: list = field(default_factory=list)
    internals: list = field(default_factory=list)
    period_s: list = field(default_factory=list)
    latency_s: list = field(default_factory=list)
    missed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    saturated: list = field(default_factory=list)
    segment: list = field(default_factory=list)
    safe: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """Each list as an array of shape (rows, *the FlightLog field's shape)."""
        from .runlog import FIELD_SHAPES

        shapes = {**FIELD_SHAPES, "segment": (), "safe": ()}
        dtypes = {"saturated": bool, "safe": bool, "missed": int, "skipped": int, "segment": "U8"}
        return {
            name: np.array(values, dtype=dtypes.get(name, float)).reshape(-1, *shapes[name])
            for name, values in vars(self).items()
        }


class FlightError(Exception):
    """Ends the flight with ``code`` and a one-line message (no traceback)."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


class Flight:
    """One ``fly``: build with the config and options, then ``run()`` -> exit code."""

    def __init__(self, cfg: Config, opts: FlyOptions) -> None:
        if not 250.0 <= opts.rate_hz <= 1000.0 and not opts.lockstep:
            raise FlightError(f"--rate {opts.rate_hz:g} out of range 250..1000 Hz", EXIT_USAGE)
        self.cfg, self.opts = cfg, opts
        if opts.gcs_failsafe is not None:
            try:
                ap.failsafe_wanted(opts.gcs_failsafe, opts.gcs_failsafe_timeout_s, 1)
            except ValueError as exc:
                raise FlightError(str(exc), EXIT_USAGE) from None
        try:
            self.trajectory = make_trajectory(
                opts.trajectory, cfg.experiments.tracking.yaw, opts.duration
            )
        except ValueError as exc:
            raise FlightError(str(exc), EXIT_USAGE) from None
        if opts.controller not in CONTROLLERS:
            names = ", ".join(CONTROLLERS)
            raise FlightError(f"unknown controller {opts.controller!r}; use {names}", EXIT_USAGE)
        self.ctrl = CascadeController(CONTROLLERS[opts.controller](cfg))
        # Load the compiled kernel now, not at the engagement sample (reset again there).
        self.ctrl.reset(np.zeros(12), np.zeros(4))
        self.ctrl.step(np.zeros(4), np.zeros(12), 1.0 / opts.rate_hz)
        nom, lim = cfg.nominal, cfg.controllers.limits
        self.mass, self.gravity, self.inertia = nom.mass, nom.gravity, tuple(nom.inertia)
        self.torque_max, self.thrust_max = tuple(lim.torque_max), lim.thrust_max
        self.tilt_max = lim.tilt_max
        self.rec = Recorder()
        self.decoder = TelemetryDecoder()
        self.watchdog = safety.Watchdog(opts.stale_s)
        self.latch = safety.FaultLatch(opts.hold_after_s)
        self.link: Link | None = None
        self.phase = "connect"
        self.autopilot = PX4
        self.output = opts.output
        self.norm: sp.Normalisation | None = None
        self.params: dict[str, float] = {}
        self.climb_semantics = False
        self.angle_boost = False
        self.behind_autopilot = False
        self._takeoff_since_us: int | None = None
        self.plan: FlightPlan | None = None
        self.engage_us: int | None = None
        self.clock = timing.SampleClock(1.0 / opts.rate_hz, max(opts.gap_s, 1.0 / opts.rate_hz))
        self.unwrap = timing.YawUnwrapper()
        self.origin = np.zeros(3)  # where the vehicle was armed
        self.last_sample: Sample | None = None
        self.last_send = 0.0
        self.warm_start_us: int | None = None
        self.pending: str | None = None  # "mode", "arm", "takeoff", "land", "disarm"
        self.accepted: set[str] = set()  # the requests the autopilot accepted
        self.awaiting_takeoff = False  # ArduPilot's own take-off runs
        self.pending_at = 0.0
        self.tries = 0
        self.engaged_at = 0.0
        self.signal_name: str | None = None
        self.exit_code = EXIT_OK
        self.message = ""
        self.land_started = 0.0
        self.on_ground_since: int | None = None
        self.disarm_requests = 0
        self.sys_status: Any = None
        self.ready_since = 0.0
        self.waiting_for: list[str] = []
        self.next_wait_report = 0.0
        self.mode_at_connect: int | None = None
        self.next_hb_request = 0.0
        self.stale_reported = False
        self.fault_reported = ""
        self.repeated = 0

    # ------------------------------------------------------------------ output

    def say(self, text: str) -> None:
        if not self.opts.quiet:
            print(f"adrc-companion: {text}", flush=True)

    # ------------------------------------------------------------------ set-up

    def _connect(self) -> None:
        o = self.opts
        tlog = o.log_dir / "mavlink.tlog" if o.log_dir is not None else None
        try:
            self.link = Link(o.connect, tlog)
        except LinkError as exc:
            raise FlightError(str(exc), EXIT_USAGE) from None
        link = self.link
        link.on_message = self._on_message
        link.on_text = lambda text: self.say(f"autopilot: {text}")
        try:
            hb = link.wait_heartbeat(o.heartbeat_timeout_s)
        except LinkError as exc:
            raise FlightError(str(exc), EXIT_USAGE) from None
        kind = hb.autopilot if o.autopilot == "auto" else o.autopilot
        if kind not in (PX4, ARDUPILOT):
            raise FlightError(
                "the HEARTBEAT names neither PX4 nor ArduPilot; pass --autopilot px4|ardupilot",
                EXIT_USAGE,
            )
        self.autopilot = kind
        link.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        names = PARAMS_PX4 + PARAMS_MOCK if kind == PX4 else PARAMS_ARDUPILOT + PARAMS_MOCK
        first = PARAMS_PX4 if kind == PX4 else PARAMS_ARDUPILOT
        self.params = link.read_params(first, timeout=3.0)
        if "MOCK_THR_FS" in self.params or kind == ARDUPILOT:
            self.params.update(link.read_params(names, timeout=2.0))
        link.wait(lambda: link.autopilot_version is not None, 1.0)
        if o.lockstep and self.params.get("MOCK_LOCKSTEP") != 1.0:
            what = "sitl-mock in real time" if "MOCK_THR_FS" in self.params else f"a real {kind}"
            raise FlightError(
                f"--lockstep needs sitl-mock --lockstep (MOCK_LOCKSTEP = 1); this is {what}, "
                "whose time does not wait for setpoints: fly without --lockstep",
                EXIT_USAGE,
            )
        if kind == ARDUPILOT and "MOCK_THR_FS" not in self.params:
            self._ardupilot_setup()
        self._choose_output()
        if kind == PX4:
            self._offboard_loss()
        self.norm = sp.Normalisation.from_params(
            self.params, self.mass * self.gravity, self.torque_max, self.thrust_max
        )
        self._request_streams()
        version = self._version_text()
        self.say(
            f"connected to {kind} {version} sysid {link.target_system} on {o.connect}; "
            f"output {self.output}, thrust model hover {self.norm.thrust.hover:.3f} "
            f"full scale {self.norm.thrust.full_scale:.2f} N ({self.norm.source}), "
            f"{'lockstep' if o.lockstep else f'{o.rate_hz:g} Hz'}"
        )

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

    def _ardupilot_setup(self) -> None:
        """ArduCopter: sample times on its loop's grid, and the failsafe for the companion's
        death (``link.ardupilot``): set with ``--gcs-failsafe``, else a warning."""
        link, o = self.link, self.opts
        self.params.update(link.read_params([ap.LOOP_RATE_PARAM, *ap.FAILSAFE_PARAMS], 2.0))
        self.decoder.clock.period_us = ap.loop_period_us(self.params)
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

    def _version_text(self) -> str:
        v = self.link.autopilot_version if self.link else None
        if v is None:
            return "(version unknown)"
        sw = v.flight_sw_version
        return f"{sw >> 24 & 0xFF}.{sw >> 16 & 0xFF}.{sw >> 8 & 0xFF}"

    def _px4_version(self) -> tuple[int, int] | None:
        v = self.link.autopilot_version if self.link else None
        if v is None or not v.flight_sw_version:
            return None
        return (v.flight_sw_version >> 24 & 0xFF, v.flight_sw_version >> 16 & 0xFF)

    def _choose_output(self) -> None:
        mock = "MOCK_THR_FS" in self.params
        if self.output == "auto":
            self.output = "actuator" if mock else "attitude"
        if self.output == "actuator" and not mock:
            if self.autopilot == PX4:
                ver = self._px4_version()
                vtext = "" if ver is None else f" {ver[0]}.{ver[1]}"
                raise FlightError(
                    f"PX4{vtext} decodes and ignores SET_ACTUATOR_CONTROL_TARGET (since 1.14; "
                    "no MOCK_THR_FS parameter, so this is not sitl-mock): refusing to fly "
                    "blind. Use --output attitude (or rates).",
                    EXIT_USAGE,
                )
            raise FlightError(
                "ArduPilot does not take SET_ACTUATOR_CONTROL_TARGET in GUIDED: "
                "use --output attitude (or rates)",
                EXIT_USAGE,
            )
        apply = self.cfg.controllers.proposed.behind_autopilot.apply
        # sitl-mock's ArduPilot flavour is not asked for MOCK_THR_FS: any MOCK_ name tells.
        real_px4 = self.autopilot == PX4 and not any(n.startswith("MOCK_") for n in self.params)
        if (
            self.output != "actuator"
            and self.opts.controller == "Proposed"
            and (apply == "always" or (apply == "px4" and real_px4))
        ):
            # The autopilot's attitude loop is the inner loop: the position loop for its lag.
            self.ctrl = CascadeController(behind_autopilot(self.cfg, self.ctrl.spec))
            self.ctrl.reset(np.zeros(12), np.zeros(4))
            self.behind_autopilot = True
            self.say("position loop: controllers.proposed.behind_autopilot (docs/tuning.md)")
        if self.autopilot == ARDUPILOT and self.output != "actuator":
            self._choose_thrust_semantics()
            if ap.LOOP_RATE_PARAM in self.params:  # ArduCopter's own loops (not the mock's)
                self._refuse_untracked_output()

    def _refuse_untracked_output(self) -> None:
        """Real ArduCopter: refuse the outputs that missed their targets there (issue 20:
        rms 0.05 m, attitude-command oscillation 0.05 rad), saying why (docs/tuning.md)."""
        if not self.climb_semantics:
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

    def _choose_thrust_semantics(self) -> None:
        """ArduCopter: GUID_OPTIONS bit 3 decides what SET_ATTITUDE_TARGET.thrust means."""
        if "GUID_OPTIONS" not in self.params:
            self.say("GUID_OPTIONS unreadable: assuming ArduCopter's default 0 (climb rate)")
        guid = int(self.params.get("GUID_OPTIONS", 0))
        self.climb_semantics = not guid & GUID_THRUST
        if self.climb_semantics:
            up, dn = (self._wpnav_speed(n) for n in WPNAV_SPEED_DEFAULTS)
            self.say(
                f"ArduPilot GUID_OPTIONS = {guid} (bit 3 clear): SET_ATTITUDE_TARGET.thrust is "
                f"a climb rate; sending 0.5 + v_z / (2 x {up:g} m/s WPNAV_SPEED_UP | {dn:g} m/s "
                "WPNAV_SPEED_DN), v_z from the position TD + "
                f"{CLIMB_GAIN:g}/s x height error; the autopilot holds the height, the cascade "
                "plans its tilt for the reference's vertical acceleration "
                "(set GUID_OPTIONS |= 8 to send thrust)"
            )
            # The thrust the cascade computes is never applied: tell it the vertical loop is
            # the autopilot's (else its z loop winds the thrust down and the tilt saturates).
            self.ctrl = CascadeController(external_vertical(self.ctrl.spec))
            self.ctrl.reset(np.zeros(12), np.zeros(4))
        else:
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

    def thrust_field(self) -> dict | None:
        """ArduPilot: what SET_ATTITUDE_TARGET.thrust carried (for metrics.json), else None."""
        if self.autopilot != ARDUPILOT or self.output == "actuator":
            return None
        guid = self.params.get("GUID_OPTIONS")
        return {
            "guid_options": None if guid is None else int(guid),
            "meaning": "climb_rate" if self.climb_semantics else "thrust",
            "wpnav_speed_up_dn_m_s": [self._wpnav_speed(n) for n in WPNAV_SPEED_DEFAULTS],
            "angle_boost_compensated": self.angle_boost,
        }

    def _wpnav_speed(self, name: str) -> float:
        """WPNAV_SPEED_UP/DN in m/s (ArduCopter's default if unreadable or not positive)."""
        value = self.params.get(name, WPNAV_SPEED_DEFAULTS[name])
        if not (math.isfinite(value) and value > 0.0):
            value = WPNAV_SPEED_DEFAULTS[name]
        return value / 100.0

    def _request_streams(self) -> None:
        link, o = self.link, self.opts
        rate = o.rate_hz
        if self.autopilot == ARDUPILOT:
            rate = ap.telemetry_rate(self.params, rate)
            if rate != o.rate_hz:
                self.say(f"telemetry at {rate:g} Hz, a whole fraction of ArduCopter's loop "
                         f"(SCHED_LOOP_RATE {self.params['SCHED_LOOP_RATE']:g} Hz)")  # fmt: skip
            plan = {"ATTITUDE": rate, "LOCAL_POSITION_NED": rate, "ODOMETRY": -1}
            # SITL's truth and the EKF origin, for `adrc-companion truth` (tlog only).
            plan.update({"SIM_STATE": 50.0, "GPS_GLOBAL_ORIGIN": 1.0})
        elif o.lockstep:
            plan = {"ATTITUDE": -1, "LOCAL_POSITION_NED": -1, "ODOMETRY": 0}
        else:
            plan = {"ODOMETRY": rate, "ATTITUDE": 10.0, "LOCAL_POSITION_NED": 10.0}
        plan.update({"ATTITUDE_QUATERNION": -1, "HIGHRES_IMU": -1, "GLOBAL_POSITION_INT": 5.0,
                     "EXTENDED_SYS_STATE": 10.0, "SYS_STATUS": 2.0})  # fmt: skip
        for name, hz in plan.items():
            link.message_interval(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), hz)

    def _on_message(self, msg: Any, received: float) -> None:
        if msg.get_type() == "SYS_STATUS":
            self.sys_status = msg
        self.decoder.feed(msg, received)

    # ------------------------------------------------------------------ signals

    def _on_signal(self, signum: int, _frame: Any) -> None:
        name = signal.Signals(signum).name
        if self.signal_name is not None:
            raise KeyboardInterrupt  # a second signal: stop now (logs are still flushed)
        self.signal_name = name

    # ------------------------------------------------------------------ the loop

    def run(self) -> int:
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        refused = use_rt_priority(self.opts.rt_priority)
        if refused is not None:
            self.say(refused)
        try:
            self._connect()
            self.phase = "ready"
            self.ready_since = time.monotonic()
            with PacedCollector():
                self._loop()
        except FlightError as exc:
            self.exit_code, self.message = exc.code, str(exc)
        except KeyboardInterrupt:
            self.exit_code, self.message = EXIT_OK, "second signal: stopped at once"
        except Exception as exc:  # a bug: leave the vehicle safe, keep the log, report it
            traceback.print_exc()
            self.exit_code = EXIT_INTERNAL
            self.message = f"internal error ({type(exc).__name__}: {exc}); {self._secure()}"
        finally:
            for s, handler in old.items():
                signal.signal(s, handler)
            if self.link is not None:
                self.link.close()
        if self.message:
            self.say(self.message)
        return self.exit_code

    def _loop(self) -> None:
        link, o = self.link, self.opts
        period = 1.0 / o.rate_hz
        first_deadline = time.monotonic() + o.heartbeat_timeout_s
        while self.phase not in ("done", "stopped"):
            now = time.monotonic()
            link.poll(min(period, 0.02) if not o.lockstep else 0.02, o.busy_poll)
            now = time.monotonic()
            link.beat(now)
            if self.signal_name is not None and self.phase not in ("land",):
                self._start_landing(f"{self.signal_name}: landing")
            self._check_pending(now)
            self._check_mode(now)
            if self.phase == "ready":
                self._check_ready(now)
            if self.phase in ("done", "stopped"):
                break
            got = False
            while self.phase not in ("done", "stopped"):
                sample = (
                    self.decoder.next()
                    if o.lockstep
                    else self.decoder.next_in_time(time.monotonic(), self.clock.period_s)
                )
                if sample is None:
                    break
                got = True
                self._on_sample(sample)
            if got:
                PacedCollector.idle()
            now = time.monotonic()
            if not got:
                if self.last_sample is None and now > first_deadline and self.phase != "ready":
                    raise FlightError(
                        f"no telemetry (ODOMETRY or ATTITUDE + LOCAL_POSITION_NED) within "
                        f"{o.heartbeat_timeout_s:g} s",
                        EXIT_USAGE,
                    )
                self._idle(now, period)
            if self.phase in ("fly", "land") and now >= self.next_hb_request:
                # PX4 sends HEARTBEAT at 1 Hz; ask for it more often to see a mode change fast.
                self.next_hb_request = now + 0.2
                link.request_message(mavlink.MAVLINK_MSG_ID_HEARTBEAT)
            if self.phase == "land" and now - self.land_started > o.land_timeout_s:
                raise FlightError("landing did not finish in time; the autopilot has it", 1)

    # ------------------------------------------------------------------ per sample

    def _on_sample(self, s: Sample) -> None:
        now = time.monotonic()
        tick = self.clock.tick(s.t_us)
        if tick is None:
            self.repeated += 1  # a repeated or out-of-order sample: never stepped twice
            return
        state = s.state.copy()
        state[8] = self.unwrap(float(state[8]))
        s = replace(s, state=state)
        if self.watchdog.fresh(now) and self.stale_reported:
            self.say(f"telemetry back (t = {s.t:.3f} s); resuming")
            self.stale_reported = False
        self.last_sample = s
        if self.phase == "ready":  # nothing is sent before the vehicle can be taken, but
            if self.opts.lockstep:  # the lockstep mock's time waits for an answer
                self._send_idle(s)
            return
        if self.phase == "warmup":
            if self.warm_start_us is None:
                self.warm_start_us = s.t_us
            if (s.t_us - self.warm_start_us) * 1e-6 >= WARMUP_S and self.pending is None:
                self.phase = "engage"
            self._send_idle(s)
        elif self.phase == "engage":
            self._engage_step(s)
            if self.phase == "fly":
                self._fly(s, tick, now)
            elif not self._autopilot_takes_off():
                self._send_idle(s)
        elif self.phase == "fly":
            self._fly(s, tick, now)
        elif self.phase == "land":
            self._land_step(s)

    def _send(self, msg: Any) -> None:
        self.link.send(msg)
        self.last_send = time.monotonic()

    def _target(self) -> tuple[int, int]:
        return (self.link.target_system, self.link.target_component or 1)

    def _idle_message(self, s: Sample, thrust: float = 0.0) -> Any:
        mav = self.link.mav
        if self.output == "actuator":
            return sp.actuator_message(mav, s.t_us, np.zeros(4), self._target())
        q = frames.attitude_quaternion(0.0, 0.0, float(s.state[8]))
        if self.climb_semantics:
            thrust = 0.5 if thrust > 0 else 0.0
        return sp.attitude_message(mav, s.t_us, q, thrust, self._target())

    def _send_idle(self, s: Sample) -> None:
        self._send(self._idle_message(s))

    def _autopilot_takes_off(self) -> bool:
        """ArduCopter's own GUIDED take-off is requested or running. Any SET_ATTITUDE_TARGET
        would end it (ModeGuided::set_angle switches GUIDED to its angle sub-mode; on the
        ground with no climb it spools down), so in real time the companion stays silent
        until the height is reached. In lockstep the mock needs every sample answered (its
        take-off ignores setpoints)."""
        return (
            self.autopilot == ARDUPILOT
            and self.output != "actuator"
            and not self.opts.lockstep
            and (self.pending == "takeoff" or self.awaiting_takeoff)
        )

    # ------------------------------------------------------------------ ready

    def _check_ready(self, now: float) -> None:
        """Wait for the pre-arm checks and a state estimate (``readiness``), saying what is
        missing; the vehicle is not touched (no mode change) until then."""
        lacking = readiness.missing(self.sys_status, self.last_sample is not None)
        waited = now - self.ready_since
        if not lacking:
            if waited > 1.0:
                self.say(f"the vehicle is ready (after {waited:.0f} s)")
            hb = self.link.heartbeat
            self.mode_at_connect = None if hb is None else hb.custom_mode
            self.phase = "warmup" if self.autopilot == PX4 else "engage"
            return
        if waited > self.opts.ready_timeout_s:
            raise FlightError(
                f"the vehicle was not ready within {self.opts.ready_timeout_s:g} s: "
                f"{'; '.join(lacking)}. Nothing was changed on it",
                EXIT_REFUSED,
            )
        if waited > 0.5 and (lacking != self.waiting_for or now >= self.next_wait_report):
            self.say(f"waiting for the vehicle: {'; '.join(lacking)}")
            self.waiting_for, self.next_wait_report = lacking, now + 10.0

    # ------------------------------------------------------------------ engage

    def _engage_step(self, s: Sample) -> None:
        link = self.link
        if self.pending is not None:
            return
        hb = link.heartbeat
        armed = hb is not None and hb.armed
        in_mode = hb is not None and self._is_control_mode(hb.custom_mode)
        if self.tries > 6:
            restored = self._restore_mode(hb)
            raise FlightError(
                f"the autopilot refused to engage ({self.message}){restored}", EXIT_REFUSED
            )
        if not in_mode and "mode" not in self.accepted:
            self._request("mode")
        elif not armed and "arm" not in self.accepted:
            self._request("arm")
        elif armed and "arm" in self.accepted and self._needs_takeoff():
            self._request("takeoff")  # the first NAV_TAKEOFF went unanswered: again

    def _restore_mode(self, hb: Any) -> str:
        """Put a vehicle left disarmed in OFFBOARD/GUIDED back in its mode from before."""
        before = self.mode_at_connect
        if hb is None or hb.armed or before is None or not self._is_control_mode(hb.custom_mode):
            return ""
        if self.autopilot == PX4:
            self.link.set_px4_mode(before >> 16 & 0xFF, before >> 24 & 0xFF)
        else:
            self.link.set_copter_mode(before)
        return f"; mode set back to {mode_name(self.autopilot, before)}"

    def _needs_takeoff(self) -> bool:
        """ArduPilot (attitude/rates output): NAV_TAKEOFF not yet accepted."""
        return (
            self.autopilot == ARDUPILOT
            and self.output != "actuator"
            and "takeoff" not in self.accepted
        )

    def _request(self, what: str) -> None:
        link = self.link
        self.pending, self.pending_at = what, time.monotonic()
        self.tries += 1
        if what == "mode":
            if self.autopilot == PX4:
                link.set_px4_mode(conn_mod.PX4_OFFBOARD_MAIN)
            else:
                link.set_copter_mode(conn_mod.COPTER_GUIDED)
        elif what == "arm":
            link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        elif what == "takeoff":
            alt = float(self.trajectory(0.0)[0][2])
            link.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, alt)
        elif what == "land":
            if self.autopilot == PX4:
                link.command(mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, 0)
            else:
                link.set_copter_mode(conn_mod.COPTER_LAND)
        elif what == "disarm":
            link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        elif what == "hold":
            if self.autopilot == PX4:
                link.set_px4_mode(4, 3)
            else:
                # BRAKE holds without RC; LOITER follows the throttle stick (SITL's: down)
                link.set_copter_mode(conn_mod.COPTER_BRAKE)

    def _command_of(self, what: str) -> int:
        return {
            "mode": mavlink.MAV_CMD_DO_SET_MODE,
            "hold": mavlink.MAV_CMD_DO_SET_MODE,
            "arm": mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            "disarm": mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            "takeoff": mavlink.MAV_CMD_NAV_TAKEOFF,
            "land": mavlink.MAV_CMD_NAV_LAND
            if self.autopilot == PX4
            else mavlink.MAV_CMD_DO_SET_MODE,
        }[what]

    def _check_pending(self, now: float) -> None:
        if self.pending is None:
            return
        what = self.pending
        got = self.link.acks.get(self._command_of(what))
        if got is None:
            if now - self.pending_at > 3.0:
                self.say(f"no answer to {what}; retrying")
                self.pending = None
            return
        result = got[0]
        self.pending = None
        if result != mavlink.MAV_RESULT_ACCEPTED:
            if what == "disarm":  # not the flight's outcome: the land detector may yet act
                self.say(f"disarm refused (MAV_RESULT {result}); waiting for the autopilot")
                return
            self.message = f"{what} refused (MAV_RESULT {result})"
            self.say(self.message)
            return
        self.accepted.add(what)
        if what == "mode" and self.phase == "engage":
            self.say(f"{'OFFBOARD' if self.autopilot == PX4 else 'GUIDED'} accepted")
        elif what == "arm" and self.phase == "engage":
            self.say("armed")
            if self.last_sample is not None:
                self.origin = self.last_sample.state[:3].copy()
            if self.autopilot == ARDUPILOT and self.output != "actuator":
                self._request("takeoff")
            else:
                self._engage_now(now)
        elif what == "takeoff":
            self.say("ArduPilot taking off in GUIDED")
            self.awaiting_takeoff = True
            self._engage_now(now)
        elif what == "disarm":
            self.message = "landed and disarmed on request"
            self.phase = "done"
        elif what == "hold":
            self.say("the autopilot holds position; the companion stopped commanding")
            self.phase = "stopped"

    def _engage_now(self, now: float) -> None:
        self.phase, self.engaged_at = "fly", now
        self.engage_us = None  # the next sample starts the plan

    def _is_control_mode(self, custom_mode: int) -> bool:
        if self.autopilot == PX4:
            return (custom_mode >> 16) & 0xFF == conn_mod.PX4_OFFBOARD_MAIN
        return custom_mode == conn_mod.COPTER_GUIDED

    def _check_mode(self, now: float) -> None:
        hb = self.link.heartbeat if self.link else None
        if hb is None or self.phase != "fly" or hb.at <= self.engaged_at + 1e-3:
            return
        if self.awaiting_takeoff:
            return
        if not self._is_control_mode(hb.custom_mode) or not hb.armed:
            what = (
                f"mode changed to {mode_name(self.autopilot, hb.custom_mode)}"
                if hb.armed
                else "vehicle disarmed"
            )
            self.phase = "stopped"
            self.exit_code = EXIT_TAKEN
            self.message = f"{what} by someone else: stopped commanding at once"

    # ------------------------------------------------------------------ fly

    def _fly(self, s: Sample, tick: timing.Tick, now: float) -> None:
        if self.awaiting_takeoff:
            target = float(self.trajectory(0.0)[0][2])
            if abs(s.state[2] - target) > 0.15:
                if self._takeoff_since_us is None:
                    self._takeoff_since_us = s.t_us
                limit = TAKEOFF_TIMEOUT_S + abs(target) / TAKEOFF_MIN_SPEED
                if (s.t_us - self._takeoff_since_us) * 1e-6 > limit:
                    self.awaiting_takeoff = False
                    self.exit_code = EXIT_REFUSED
                    self.message = (
                        f"the autopilot's take-off did not reach {target:g} m in {limit:g} s "
                        f"(at {s.state[2]:.2f} m): landed instead"
                    )
                    self._start_landing("take-off did not reach its height: landing")
                    return
                if not self._autopilot_takes_off():
                    self._send_idle_hover(s)
                return
            self.awaiting_takeoff = False
            self.engaged_at = now
        if self.engage_us is None:
            self.engage_us = s.t_us
            start = np.array([s.state[0], s.state[1], s.state[2], s.state[8]])
            # Relative: from the take-off point, the ground under the start unless the
            # autopilot took off by itself (then where it was armed).
            ground = self.origin if "takeoff" in self.accepted else start[:3]
            origin = ground if self.opts.frame == "relative" else np.zeros(3)
            self.plan = FlightPlan(self.trajectory, start, self.opts.takeoff_s, origin=origin)
            ref, rate = self.plan(0.0)
            self.ctrl.reset(s.state, ref, rate)
            self.say(
                f"flying: take-off {self.plan.takeoff_s:.1f} s, then {self.trajectory.name} "
                f"for {self.plan.duration:.1f} s (t0 = {s.t:.3f} s)"
            )
        if tick.gap:
            self.ctrl.restart_observers(s.state)
            if tick.gap >= self.opts.stale_s:
                self.say(f"telemetry gap of {tick.gap:.2f} s at t = {s.t:.3f} s: ESOs restarted")
        dt = tick.dt
        tau = (s.t_us - self.engage_us) * 1e-6
        ref, rate = self.plan(tau)
        segment = self.plan.segment(tau)
        wrench = np.array(self.ctrl.step(ref, s.state, dt), dtype=float)
        internals = np.array(self.ctrl.internals, dtype=float)
        if self.opts.inject_nan_at is not None and tau >= self.opts.inject_nan_at:
            wrench[1] = math.nan  # test hook: a controller that produces NaN
        if self.opts.inject_error_at is not None and tau >= self.opts.inject_error_at:
            raise RuntimeError("injected fault (test hook)")
        msg, setpoint, saturated, fault = self._encode(s, wrench, internals)
        persistent = self.latch.update(fault, now)
        is_safe = fault is not None
        if fault is not None:
            if self.fault_reported != fault:
                self.say(f"unsafe command ({fault}) at t = {s.t:.3f} s: sending level, hover")
                self.fault_reported = fault
            msg, setpoint = self._safe_message(s)
            saturated = np.zeros(4, dtype=bool)
        elif self.fault_reported:
            self.say(f"command healthy again at t = {s.t:.3f} s")
            self.fault_reported = ""
        prev_send = self.last_send
        self._send(msg)
        sent = self.last_send
        period = sent - prev_send if self.rec.t else math.nan
        latency = sent - s.received
        nominal = self.clock.period_s  # the deadline: the next sample, at the measured rate
        skipped = self.decoder.superseded if not self.opts.lockstep else []
        missed = 0 if self.opts.lockstep else int(latency > nominal)
        missed += sum(sent - old.received > nominal for old in skipped)
        r = self.rec
        r.t.append(s.t)
        r.state.append(s.state)
        r.reference.append(ref)
        r.wrench.append(wrench)
        r.setpoint.append(setpoint)
        r.internals.append(internals)
        r.period_s.append(period)
        r.latency_s.append(latency)
        r.missed.append(missed)
        r.skipped.append(len(skipped))
        r.saturated.append(saturated)
        r.segment.append(segment)
        r.safe.append(is_safe)
        if persistent:
            self._hold(f"{self.latch.reason} for {self.opts.hold_after_s:g} s")
        elif segment == "done":
            self._start_landing(f"{self.trajectory.name} flown")

    def _encode(self, s: Sample, wrench: np.ndarray, internals: np.ndarray):
        """-> (message, setpoint (5,), saturated (4,), fault or None)."""
        mav, target, norm = self.link.mav, self._target(), self.norm
        if self.output == "actuator":
            controls, sat, ok = norm.actuator_controls(wrench)
            fault = safety.check_command(wrench, controls, ok)
            msg = sp.actuator_message(mav, s.t_us, controls, target)
            return msg, controls[THRUST_FIRST], sat[THRUST_FIRST], fault
        phi_d = internals[COLUMN["cmd_phi"]]
        theta_d = internals[COLUMN["cmd_theta"]]
        psi_d = internals[COLUMN["cmd_psi"]]
        tilt = math.acos(max(-1.0, min(1.0, math.cos(phi_d) * math.cos(theta_d))))
        thrust_n = wrench[0]
        if self.climb_semantics:
            thrust, sat_t, ok = self._climb_thrust(s, internals)
        else:
            thrust, sat_t, ok = norm.thrust_normalised(thrust_n)
            if self.angle_boost:
                # ArduCopter multiplies the normalised thrust by 1 / (cos roll cos pitch) of
                # the current attitude (AC_AttitudeControl_Multi::get_throttle_boosted).
                thrust *= math.cos(float(s.state[6])) * math.cos(float(s.state[7]))
        saturated = np.array([sat_t, False, False, False])
        if self.output == "attitude":
            q = frames.attitude_quaternion(phi_d, theta_d, psi_d)
            values = np.array([thrust, *frames.ned_euler_from_paper(phi_d, theta_d, psi_d)])
            fault = safety.check_command(np.array([thrust_n, phi_d, theta_d, psi_d]), values, ok,
                                         tilt)  # fmt: skip
            return sp.attitude_message(mav, s.t_us, q, thrust, target), values, saturated, fault
        att_ref = internals[COLUMN["att_ref_phi"] : COLUMN["att_ref_phi"] + 3]
        rate_ref = internals[COLUMN["rate_ref_phi"] : COLUMN["rate_ref_phi"] + 3]
        err = att_ref - s.state[6:9]
        err[2] = frames.nearest_branch(err[2], 0.0)
        euler_rate = rate_ref + RATE_OUTPUT_GAIN * err
        rates = frames.rates_frd_from_paper(float(s.state[6]), float(s.state[7]), euler_rate)
        values = np.array([thrust, *rates])
        fault = safety.check_command(np.array([thrust_n, *euler_rate]), values, ok, tilt)
        return sp.rates_message(mav, s.t_us, rates, thrust, target), values, saturated, fault

    def _climb_thrust(self, s: Sample, internals: np.ndarray) -> tuple[float, bool, bool]:
        """ArduPilot without GUID_OPTIONS bit 3: thrust field = climb rate (ArduCopter's
        ``(thrust - 0.5) * 2 * WPNAV_SPEED_UP`` above 0.5, ``WPNAV_SPEED_DN`` below)."""
        vz = internals[COLUMN["vel_ref_z"]] + CLIMB_GAIN * (
            internals[COLUMN["pos_ref_z"]] - s.state[2]
        )
        speed = self._wpnav_speed("WPNAV_SPEED_UP" if vz >= 0 else "WPNAV_SPEED_DN")
        raw = 0.5 + vz / (2.0 * speed)
        clipped = min(max(raw, 0.0), 1.0)
        return clipped, clipped != raw, math.isfinite(raw)

    def _safe_message(self, s: Sample | None) -> tuple[Any, np.ndarray]:
        """Level, hover thrust (see ``safety``)."""
        mav, target = self.link.mav, self._target()
        state = None if s is None else s.state
        t_us = 0 if s is None else s.t_us
        if self.output == "actuator":
            w = safety.safe_wrench(state, self.mass, self.gravity, self.inertia,
                                   self.torque_max, self.thrust_max)  # fmt: skip
            controls, _, _ = self.norm.actuator_controls(w)
            return sp.actuator_message(mav, t_us, controls, target), controls[[3, 0, 1, 2]]
        yaw = 0.0 if state is None else float(state[8])
        q = frames.attitude_quaternion(0.0, 0.0, yaw)
        thrust = 0.5 if self.climb_semantics else self.norm.thrust.hover
        values = np.array([thrust, 0.0, 0.0, -yaw])
        if self.output == "rates":
            rates = np.zeros(3)
            msg = sp.rates_message(mav, t_us, rates, thrust, target)
            return msg, np.array([thrust, *rates])
        return sp.attitude_message(mav, t_us, q, thrust, target), values

    def _send_idle_hover(self, s: Sample) -> None:
        msg, _ = self._safe_message(s)
        self._send(msg)

    def _idle(self, now: float, period: float) -> None:
        """No fresh sample this time round: the stale watchdog, and keep the stream alive."""
        if self.phase not in ("fly", "warmup", "engage"):
            return
        if self.watchdog.check(now):
            if not self.stale_reported:
                self.say(
                    f"telemetry stale: no fresh state for {self.watchdog.silent_for(now):.2f} s; "
                    "sending level, hover thrust"
                )
                self.stale_reported = True
            if self.phase == "fly" and self.latch.update("stale telemetry", now):
                self._hold(f"telemetry stale for {self.watchdog.silent_for(now):.2f} s")
                return
            if (
                self.phase == "fly"
                and now - self.last_send >= period
                and not self.opts.lockstep
                and not self._autopilot_takes_off()
            ):
                msg, _ = self._safe_message(self.last_sample)
                self._send(msg)
        elif self.phase == "fly" and not self.latch.reason.startswith("non"):
            self.latch.update(None, now)

    def _hold(self, why: str) -> None:
        self.say(f"persistent fault ({why}): asking the autopilot to hold position")
        self.exit_code = EXIT_FAULT
        self.message = f"stopped: {why}; the autopilot holds position"
        self._request("hold")
        ok = self.link.wait(lambda: self.pending is None or self._hold_acked(), 2.0)
        self.phase = "stopped"
        if not ok:
            self.say("no answer to the hold request (link silent); stopped commanding")
        else:
            self._confirm_hold()

    def _secure(self) -> str:
        """After an internal error: ask a flying vehicle to hold, disarm one on the ground;
        returns what was done (never raises: the link itself may be what failed)."""
        try:
            hb = self.link.heartbeat if self.link is not None else None
            if hb is None or not hb.armed:
                return "the vehicle was not armed"
            if self.phase in ("fly", "land", "stopped"):
                self._request("hold")
                ok = self.link.wait(self._hold_acked, 2.0)
                return "the autopilot holds position" if ok else "no answer to the hold request"
            self.link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            return "disarm requested"
        except Exception as exc:
            return f"could not command the autopilot ({exc}); its offboard-loss failsafe acts"

    def _confirm_hold(self) -> None:
        """Wait (2 s at most) for the HEARTBEAT to show the hold mode, and say which."""
        link, asked = self.link, time.monotonic()
        link.request_message(mavlink.MAVLINK_MSG_ID_HEARTBEAT)

        def in_hold() -> bool:
            hb = link.heartbeat
            return hb is not None and hb.at > asked and self._is_hold_mode(hb.custom_mode)

        seen = link.wait(in_hold, 2.0)
        hb = link.heartbeat
        mode = "no HEARTBEAT" if hb is None else mode_name(self.autopilot, hb.custom_mode)
        self.say(f"hold {'confirmed' if seen else 'not seen'}: HEARTBEAT mode {mode}")

    def _is_hold_mode(self, custom_mode: int) -> bool:
        if self.autopilot == PX4:
            return (custom_mode >> 16) & 0xFF == 4 and (custom_mode >> 24) & 0xFF == 3
        return custom_mode == conn_mod.COPTER_BRAKE

    def _hold_acked(self) -> bool:
        return mavlink.MAV_CMD_DO_SET_MODE in self.link.acks

    # ------------------------------------------------------------------ land

    def _start_landing(self, why: str) -> None:
        if self.phase in ("ready", "warmup", "engage", "connect"):
            self.say(f"{why} before take-off: not engaging")
            hb = self.link.heartbeat
            if hb is not None and hb.armed:
                self.link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            self.phase = "done"
            return
        self.say(why)
        self.phase = "land"
        self.land_started = time.monotonic()
        self._request("land")

    def _land_step(self, s: Sample) -> None:
        """The autopilot lands and its land detector disarms; the companion asks for the
        disarm only if that has not happened ``DISARM_WAIT_S`` after touch-down, then again
        after each of ``DISARM_RETRY_S``, and gives up after that (no request per sample)."""
        if self.opts.lockstep:
            self._send_idle_hover(s)  # answer the sample; LAND ignores the setpoint
        hb = self.link.heartbeat
        if hb is not None and not hb.armed and hb.at > self.land_started:
            by = "on request" if self.disarm_requests else "by the autopilot's land detector"
            self.message = f"landed and disarmed {by}"
            self.phase = "done"
            return
        if self.pending is not None:
            return
        landed = self.decoder.landed_state
        if landed == LANDED_ON_GROUND or (landed is None and s.state[2] - self.origin[2] < 0.05):
            if self.on_ground_since is None:
                self.on_ground_since = s.t_us
            waited = (s.t_us - self.on_ground_since) * 1e-6
            due = DISARM_WAIT_S + sum(DISARM_RETRY_S[: self.disarm_requests])
            if waited < due:
                return
            if self.disarm_requests > len(DISARM_RETRY_S):
                self.exit_code = EXIT_REFUSED
                self.message = (
                    f"landed, but still armed: the autopilot refused {self.disarm_requests} "
                    "disarm requests; disarm it from the ground station"
                )
                self.phase = "done"
                return
            self.disarm_requests += 1
            self._request("disarm")
        else:
            self.on_ground_since = None


# ---------------------------------------------------------------------------------------------


def flight_log(flight: Flight):
    """The flight's ``runlog.FlightLog`` and its per-row segment names (``"takeoff"``,
    ``"track"``, ``"done"``)."""
    from .runlog import FIELD_SHAPES, OUTPUTS, FlightLog

    a = flight.rec.arrays()
    output = flight.output if flight.output in OUTPUTS else "actuator"
    return FlightLog(**{name: a[name] for name in FIELD_SHAPES}, output=output), a["segment"]


def fly(cfg: Config, opts: FlyOptions, extra: dict | None = None):
    """Fly, then write the run folder ``opts.log_dir`` and print the summary.

    Returns ``(exit code, Flight, metrics or None)``. Metrics cover the trajectory part
    (segment ``"track"``) only; the log holds every step from engagement.
    """
    from .runlog import compute_metrics, format_summary, write_run

    flight = Flight(cfg, opts)
    code = flight.run()
    metrics = None
    if opts.log_dir is not None and flight.rec.t:
        log, segment = flight_log(flight)
        track = segment == "track"
        # The rate the samples really came at (their own timestamps), not the one asked for.
        rate = 1.0 / np.median(np.diff(log.t)) if len(log) > 1 else opts.rate_hz
        metrics = compute_metrics(cfg, log.select(track) if track.sum() > 1 else log, rate)
        metrics["loop"]["requested_hz"] = None if opts.lockstep else opts.rate_hz
        metrics["companion"] = {
            "exit_code": code,
            "message": flight.message,
            "autopilot": flight.autopilot,
            "lockstep": opts.lockstep,
            "trajectory": flight.trajectory.name,
            "takeoff_s": None if flight.plan is None else flight.plan.takeoff_s,
            "engaged_at_s": float(log.t[0]),
            "safe_command_steps": int(np.sum(flight.rec.arrays()["safe"])),
            "repeated_samples": flight.repeated,
            "telemetry_gaps": flight.clock.gaps,
            "thrust_field": flight.thrust_field(),
            "behind_autopilot": flight.behind_autopilot,
            "normalisation": None if flight.norm is None else {
                "thrust_fs_N": flight.norm.thrust_fs,
                "torque_fs_N_m": list(flight.norm.torque_fs),
                "hover": flight.norm.thrust.hover,
                "source": flight.norm.source,
            },
        }  # fmt: skip
        np.save(opts.log_dir / "segment.npy", segment)
        write_run(opts.log_dir, cfg, log, metrics, extra)
        if not opts.quiet:
            print(format_summary({**metrics, **(extra or {})}))
            print(f"adrc-companion: run folder {opts.log_dir}")
    return code, flight, metrics
