"""Telemetry: MAVLink messages built from the simulated state, and per-link stream rates.

All timestamps are simulated time (``time_boot_ms``/``time_usec`` count from
the mock's start). Every value is ground truth: the mock has no estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from . import wire
from .frames import quat_to_dcm
from .modes import Mode, custom_mode
from .params import ParamTable
from .simulation import Simulation
from .vehicle import Vehicle

EARTH_RADIUS_M = 6378137.0
#: PX4 v1.15.4 and ArduCopter 4.5.7 releases (the firmware test_conformance.py compares
#: against), encoded as AUTOPILOT_VERSION.flight_sw_version (major.minor.patch.type).
PX4_VERSION = (1 << 24) | (15 << 16) | (4 << 8) | 255
ARDUPILOT_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 255
#: ODOMETRY's covariances: unknown (NaN first element, MAVLink's convention).
UNKNOWN_COVARIANCE = (math.nan,) + (0.0,) * 20
_ODOMETRY = mavlink.MAVLink_odometry_message

#: message -> (Hz on the API link, Hz on the GCS link), close to PX4's "onboard" and "normal" modes.
DEFAULT_RATES: dict[str, tuple[float, float]] = {
    "ATTITUDE": (100.0, 20.0),
    "ATTITUDE_QUATERNION": (50.0, 10.0),
    "LOCAL_POSITION_NED": (30.0, 5.0),
    "GLOBAL_POSITION_INT": (50.0, 5.0),
    "ODOMETRY": (30.0, 0.0),
    "HIGHRES_IMU": (50.0, 0.0),
    "SYS_STATUS": (5.0, 1.0),
    "EXTENDED_SYS_STATE": (5.0, 1.0),
    "BATTERY_STATUS": (0.5, 0.5),
    "HOME_POSITION": (0.5, 0.5),
    "SYSTEM_TIME": (1.0, 1.0),
    "HIL_STATE_QUATERNION": (0.0, 0.0),
}
#: Messages REQUEST_MESSAGE can fetch: the streams plus these.
ON_REQUEST = ("HEARTBEAT", "AUTOPILOT_VERSION")
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
)


def message_id(name: str) -> int:
    """MAVLink message id of a message name."""
    return getattr(mavlink, f"MAVLINK_MSG_ID_{name}")


@dataclass(frozen=True)
class Home:
    """Geodetic origin of the local NED frame: degrees and metres AMSL."""

    lat: float = 47.397742
    lon: float = 8.545594
    alt: float = 488.0


class Telemetry:
    """Builds every outgoing message from the simulation and the commander."""

    def __init__(
        self,
        mav: mavlink.MAVLink,
        sim: Simulation,
        commander: Vehicle,
        params: ParamTable,
        home: Home,
        boot_unix_us: int,
    ) -> None:
        self.mav, self.sim, self.commander, self.params = mav, sim, commander, params
        self.home = home
        self.boot_unix_us = boot_unix_us
        self.flavour = params.flavour
        names = (*DEFAULT_RATES, *ON_REQUEST)
        self._builders = {message_id(n): getattr(self, f"_{n.lower()}") for n in names}

    def supports(self, msg_id: int) -> bool:
        """True when ``msg_id`` can be streamed or requested."""
        return msg_id in self._builders

    def build(self, msg_id: int) -> mavlink.MAVLink_message:
        """The current value of message ``msg_id`` (which ``supports``)."""
        return self._builders[msg_id]()

    # ------------------------------------------------------------------ helpers

    @property
    def _ms(self) -> int:
        return (self.sim.t_us // 1000) & 0xFFFFFFFF

    def geodetic(self, ned: np.ndarray) -> tuple[int, int, int]:
        """Latitude, longitude (degE7) and altitude AMSL (mm) of a NED position (flat earth)."""
        lat = self.home.lat + math.degrees(ned[0] / EARTH_RADIUS_M)
        lon = self.home.lon + math.degrees(
            ned[1] / (EARTH_RADIUS_M * math.cos(math.radians(self.home.lat)))
        )
        return round(lat * 1e7), round(lon * 1e7), round((self.home.alt - ned[2]) * 1e3)

    def landed_state(self) -> int:
        """MAV_LANDED_STATE of the vehicle now."""
        nav, c = self.sim.nav, self.commander
        if nav.landed:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if c.armed and c.mode is Mode.TAKEOFF:
            return mavlink.MAV_LANDED_STATE_TAKEOFF
        if c.armed and c.mode is Mode.LAND:
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    # ------------------------------------------------------------------ builders

    def _heartbeat(self):
        c = self.commander
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        if c.mode not in (Mode.MANUAL, Mode.STABILIZED, Mode.ACRO, Mode.ALTCTL):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if c.mode in (Mode.HOLD, Mode.TAKEOFF, Mode.LAND, Mode.RTL, Mode.OFFBOARD):
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
        if c.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        autopilot = (
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
            if self.flavour == "ardupilot"
            else mavlink.MAV_AUTOPILOT_PX4
        )
        status = mavlink.MAV_STATE_ACTIVE if c.armed else mavlink.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_QUADROTOR, autopilot, base, custom_mode(self.flavour, c.mode), status
        )

    def _attitude(self):
        ned = self.sim.ned
        return self.mav.attitude_encode(self._ms, *ned.euler, *ned.rates)

    def _attitude_quaternion(self):
        ned = self.sim.ned
        return self.mav.attitude_quaternion_encode(self._ms, *ned.q, *ned.rates, [0.0] * 4)

    def _local_position_ned(self):
        ned = self.sim.ned
        return self.mav.local_position_ned_encode(self._ms, *ned.position, *ned.velocity)

    def _global_position_int(self):
        ned = self.sim.ned
        lat, lon, alt = self.geodetic(ned.position)
        rel = round(-(ned.position[2] - self.commander.home[2]) * 1e3)
        vel = [round(v * 100.0) for v in ned.velocity]
        hdg = round(math.degrees(ned.euler[2]) * 100.0) % 36000
        return self.mav.global_position_int_encode(self._ms, lat, lon, alt, rel, *vel, hdg)

    def _odometry_body_velocity(self) -> np.ndarray:
        """ODOMETRY's velocity: NED rotated into body FRD (``experiments.mirror`` repeats it)."""
        ned = self.sim.ned
        return quat_to_dcm(ned.q).T @ ned.velocity

    def _odometry(self):
        ned = self.sim.ned
        v_body = self._odometry_body_velocity()
        unknown = list(UNKNOWN_COVARIANCE)
        return self.mav.odometry_encode(
            self.sim.t_us,
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD,
            *ned.position,
            ned.q,
            *v_body,
            *ned.rates,
            unknown,
            unknown,
            0,
            mavlink.MAV_ESTIMATOR_TYPE_MOCAP,
            100,
        )

    def odometry_frame(self) -> bytes:
        """``_odometry()`` packed, byte for byte, without building the message object (the
        lockstep sample and the control-rate stream); advances ``mav``'s sequence number."""
        ned = self.sim.ned
        v = self._odometry_body_velocity().tolist()
        payload = _ODOMETRY.unpacker.pack(
            self.sim.t_us, *ned.position.tolist(), *ned.q.tolist(), *v, *ned.rates.tolist(),
            *UNKNOWN_COVARIANCE, *UNKNOWN_COVARIANCE, mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100,
        )  # fmt: skip
        return wire.frame(self.mav, _ODOMETRY.id, _ODOMETRY.crc_extra, payload)

    def _specific_force(self) -> np.ndarray:
        ned, nav = self.sim.ned, self.sim.nav
        mass, g = self.params["MOCK_MASS"], self.params["MOCK_GRAVITY"]
        if nav.landed and self.sim.wrench[0] < mass * g:
            return quat_to_dcm(ned.q).T @ np.array([0.0, 0.0, -g])
        return np.array([0.0, 0.0, -self.sim.wrench[0] / mass])

    def _highres_imu(self):
        ned = self.sim.ned
        acc = self._specific_force()
        pressure = 1013.25 * (1.0 - 2.25577e-5 * (self.home.alt - ned.position[2])) ** 5.25588
        return self.mav.highres_imu_encode(
            self.sim.t_us, *acc, *ned.rates, 0.21, 0.0, 0.42, pressure, 0.0,
            self.home.alt - ned.position[2], 25.0, 0x1FFF,
        )  # fmt: skip

    def _sys_status(self):
        health = SENSORS
        if self.commander.arming_refusal(self.sim.t, self.sim.nav) is None:
            health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
        present = SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        return self.mav.sys_status_encode(
            present, present, health, 100, 16200, 500, 100, 0, 0, 0, 0, 0, 0
        )

    def _extended_sys_state(self):
        return self.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state()
        )

    def _battery_status(self):
        cells = [4050] * 4 + [65535] * 6
        return self.mav.battery_status_encode(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            -1,
            -1,
            -1,
            100,
        )

    def _home_position(self):
        home = self.commander.home
        lat, lon, alt = self.geodetic(home)
        return self.mav.home_position_encode(
            lat, lon, alt, *home, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, self.sim.t_us
        )

    def _system_time(self):
        return self.mav.system_time_encode(self.boot_unix_us + self.sim.t_us, self._ms)

    def _hil_state_quaternion(self):
        ned = self.sim.ned
        lat, lon, alt = self.geodetic(ned.position)
        vel = [round(v * 100.0) for v in ned.velocity]
        acc = [round(a / 9.80665 * 1000.0) for a in self._specific_force()]
        speed = round(float(np.linalg.norm(ned.velocity)) * 100.0)
        return self.mav.hil_state_quaternion_encode(
            self.sim.t_us, ned.q, *ned.rates, lat, lon, alt, *vel, speed, speed, *acc
        )

    def _autopilot_version(self):
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        )
        if self.flavour == "ardupilot":
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            version = ARDUPILOT_VERSION
        else:
            caps |= mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            version = PX4_VERSION
        sysid = int(self.params["MAV_SYS_ID"])
        return self.mav.autopilot_version_encode(
            caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x4D4F434B00 + sysid
        )


class StreamTable:
    """Per-link message intervals (µs, simulated time) and when each is next due."""

    def __init__(self, profile: int) -> None:
        self._default = {
            message_id(n): _interval(rates[profile]) for n, rates in DEFAULT_RATES.items()
        }
        self.interval = dict(self._default)
        self._next = dict.fromkeys(self.interval, 0)

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, > 0 µs; False if not a stream."""
        if msg_id not in self._default or not math.isfinite(interval_us):
            return False
        if interval_us == 0:
            self.interval[msg_id] = self._default[msg_id]
        else:
            self.interval[msg_id] = -1 if interval_us < 0 else max(int(interval_us), 1000)
        self._next[msg_id] = 0
        return True

    def due(self, t_us: int) -> list[int]:
        """Streams due at ``t_us``; each is then scheduled one interval later."""
        out = []
        for msg_id, interval in self.interval.items():
            if interval > 0 and t_us >= self._next[msg_id]:
                out.append(msg_id)
                nxt = self._next[msg_id] + interval
                # Keep the phase, but never queue a burst after a pause.
                self._next[msg_id] = nxt if nxt > t_us else t_us + interval
        return out


def _interval(hz: float) -> int:
    return -1 if hz <= 0.0 else round(1e6 / hz)
