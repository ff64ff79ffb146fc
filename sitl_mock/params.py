"""Onboard parameters: PX4 names, types and ranges, and their MAVLink encodings.

Integer parameters travel as PX4 sends them: ``MAV_PARAM_TYPE_INT32`` with
the int32's four bytes copied into the float field ("bytewise", announced by
``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``), which is what MAVSDK and
MAVProxy decode for a PX4 autopilot. The ArduPilot flavour sends the value
cast to float ("C cast") as ArduPilot does, with ArduPilot's own types for the
ones it knows (SYSID_THISMAV INT16, ATC_ANGLE_BOOST INT8, as ArduCopter 4.5.7
announces them). A value outside its range, not finite, or sent with a
param_type other than the parameter's, is refused: the stored value is kept and
re-announced. (Real PX4 sends nothing back for a wrong type, and ArduCopter
stores the float whatever the type: both deliberate differences.)
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

INT, FLOAT = "int", "float"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: internal (PX4) name, type, default, allowed range, unit and meaning."""

    name: str
    kind: str
    default: float
    lo: float
    hi: float
    doc: str
    ardupilot: str | None = None
    #: MAV_PARAM_TYPE in the ArduPilot flavour when not INT32 / REAL32 (AP_Int8, AP_Int16).
    ardupilot_type: int | None = None


def _specs(
    mass: float, gravity: float, thrust_full_scale: float, lockstep: bool
) -> list[ParamSpec]:
    f, i = FLOAT, INT
    step = int(lockstep)
    return [
        ParamSpec(
            "MAV_SYS_ID",
            i,
            1,
            1,
            250,
            "system id (applied at restart)",
            "SYSID_THISMAV",
            mavlink.MAV_PARAM_TYPE_INT16,
        ),
        ParamSpec("MAV_COMP_ID", i, 1, 1, 250, "component id", None),
        ParamSpec("MAV_TYPE", i, 2, 0, 50, "MAV_TYPE (2 = quadrotor)", None),
        ParamSpec("SYS_AUTOSTART", i, 4001, 0, 9999999, "airframe (informational)", None),
        ParamSpec("COM_OF_LOSS_T", f, 1.0, 0.0, 60.0, "s without setpoints before failsafe"),
        ParamSpec(
            "COM_OBL_RC_ACT",
            i,
            0,
            0,
            7,
            "offboard-loss action: 0 pos, 1 alt, 2 manual, 3 RTL, 4 land, 5 hold, 6-7 disarm",
        ),
        ParamSpec("COM_DISARM_LAND", f, 2.0, -1.0, 20.0, "s landed before auto-disarm, <0 off"),
        ParamSpec("COM_DISARM_PRFLT", f, 10.0, -1.0, 60.0, "s armed without takeoff, <0 off"),
        ParamSpec("COM_ARM_MAX_TILT", f, 60.0, 0.0, 180.0, "deg of tilt that refuses arming"),
        ParamSpec("MPC_THR_HOVER", f, 0.5, 0.1, 0.8, "normalised hover thrust", "MOT_THST_HOVER"),
        ParamSpec("MIS_TAKEOFF_ALT", f, 2.5, 0.0, 100.0, "m above home for takeoff"),
        ParamSpec("MPC_LAND_SPEED", f, 0.7, 0.1, 5.0, "m/s descent in LAND"),
        ParamSpec("MPC_XY_P", f, 0.95, 0.0, 5.0, "1/s position gain"),
        ParamSpec("MPC_Z_P", f, 1.0, 0.0, 5.0, "1/s altitude gain"),
        ParamSpec("MPC_XY_VEL_P_ACC", f, 1.8, 0.0, 20.0, "1/s horizontal velocity gain"),
        ParamSpec("MPC_XY_VEL_I_ACC", f, 0.4, 0.0, 20.0, "1/s^2 horizontal velocity I gain"),
        ParamSpec("MPC_Z_VEL_P_ACC", f, 4.0, 0.0, 20.0, "1/s vertical velocity gain"),
        ParamSpec("MPC_Z_VEL_I_ACC", f, 2.0, 0.0, 20.0, "1/s^2 vertical velocity I gain"),
        ParamSpec("MPC_XY_VEL_MAX", f, 5.0, 0.0, 20.0, "m/s horizontal speed limit"),
        ParamSpec("MPC_Z_VEL_MAX_UP", f, 3.0, 0.0, 8.0, "m/s climb limit"),
        ParamSpec("MPC_Z_VEL_MAX_DN", f, 1.5, 0.0, 4.0, "m/s descent limit"),
        ParamSpec("MPC_TILTMAX_AIR", f, 45.0, 1.0, 89.0, "deg tilt limit of the position loop"),
        ParamSpec("MC_ROLL_P", f, 6.5, 0.0, 20.0, "1/s roll attitude gain"),
        ParamSpec("MC_PITCH_P", f, 6.5, 0.0, 20.0, "1/s pitch attitude gain"),
        ParamSpec("MC_YAW_P", f, 2.8, 0.0, 10.0, "1/s yaw attitude gain"),
        ParamSpec("MC_ROLLRATE_P", f, 1.8, 0.0, 10.0, "normalised torque per rad/s"),
        ParamSpec("MC_ROLLRATE_I", f, 0.9, 0.0, 10.0, "normalised torque per rad"),
        ParamSpec("MC_ROLLRATE_D", f, 0.01, 0.0, 1.0, "normalised torque per rad/s^2"),
        ParamSpec("MC_PITCHRATE_P", f, 1.8, 0.0, 10.0, "normalised torque per rad/s"),
        ParamSpec("MC_PITCHRATE_I", f, 0.9, 0.0, 10.0, "normalised torque per rad"),
        ParamSpec("MC_PITCHRATE_D", f, 0.01, 0.0, 1.0, "normalised torque per rad/s^2"),
        ParamSpec("MC_YAWRATE_P", f, 0.64, 0.0, 10.0, "normalised torque per rad/s"),
        ParamSpec("MC_YAWRATE_I", f, 0.3, 0.0, 10.0, "normalised torque per rad"),
        ParamSpec("MC_YAWRATE_D", f, 0.0, 0.0, 1.0, "normalised torque per rad/s^2"),
        ParamSpec("MC_RR_INT_LIM", f, 0.3, 0.0, 1.0, "roll rate integrator limit"),
        ParamSpec("MC_PR_INT_LIM", f, 0.3, 0.0, 1.0, "pitch rate integrator limit"),
        ParamSpec("MC_YR_INT_LIM", f, 0.3, 0.0, 1.0, "yaw rate integrator limit"),
        ParamSpec("MC_ROLLRATE_MAX", f, 220.0, 0.0, 1800.0, "deg/s"),
        ParamSpec("MC_PITCHRATE_MAX", f, 220.0, 0.0, 1800.0, "deg/s"),
        ParamSpec("MC_YAWRATE_MAX", f, 200.0, 0.0, 1800.0, "deg/s"),
        ParamSpec("MOCK_THR_FS", f, thrust_full_scale, 0.1, 1e4, "N of thrust at throttle 1"),
        ParamSpec("MOCK_TRQ_FS_R", f, 2.0, 1e-3, 1e3, "N m of roll torque at control 1"),
        ParamSpec("MOCK_TRQ_FS_P", f, 2.0, 1e-3, 1e3, "N m of pitch torque at control 1"),
        ParamSpec("MOCK_TRQ_FS_Y", f, 0.5, 1e-3, 1e3, "N m of yaw torque at control 1"),
        ParamSpec("MOCK_MASS", f, mass, mass, mass, "kg, the plant's mass (read only)"),
        ParamSpec("MOCK_GRAVITY", f, gravity, gravity, gravity, "m/s^2 (read only)"),
        ParamSpec("MOCK_LOCKSTEP", i, step, step, step, "1: time waits for setpoints (read only)"),
    ]


ARDUPILOT_EXTRA = [
    ParamSpec("GUID_OPTIONS", INT, 0, 0, 65535, "bit 3 (8): SET_ATTITUDE_TARGET thrust is thrust"),
    ParamSpec("GUID_TIMEOUT", FLOAT, 3.0, 0.1, 5.0, "s before a stale guided setpoint is dropped"),
    ParamSpec("WPNAV_SPEED_UP", FLOAT, 250.0, 10.0, 1000.0, "cm/s climb rate at thrust 1"),
    ParamSpec("WPNAV_SPEED_DN", FLOAT, 150.0, 10.0, 500.0, "cm/s descent rate at thrust 0"),
    ParamSpec(
        "ATC_ANGLE_BOOST",
        INT,
        1,
        0,
        1,
        "1: GUIDED thrust is divided by cos(tilt)",
        None,
        mavlink.MAV_PARAM_TYPE_INT8,
    ),
    # ArduCopter's pilot speeds (its defaults; 0 = PILOT_SPEED_UP): RC modes only, which the
    # mock has not. Present so a client that wrongly scales GUIDED climb rates by them sees
    # the real values.
    ParamSpec("PILOT_SPEED_UP", FLOAT, 250.0, 50.0, 500.0, "cm/s pilot climb rate (unused)"),
    ParamSpec("PILOT_SPEED_DN", FLOAT, 0.0, 0.0, 500.0, "cm/s pilot descent rate (unused)"),
]


def thrust_full_scale(mass: float, gravity: float, max_rotor_thrust: float) -> float:
    """Default ``MOCK_THR_FS`` (N): four rotors at full thrust, or 2 m g without a rotor limit."""
    return 4.0 * max_rotor_thrust if math.isfinite(max_rotor_thrust) else 2.0 * mass * gravity


class ParamTable:
    """The vehicle's parameters by internal (PX4) name, with per-flavour wire names.

    ``flavour`` is ``"px4"`` or ``"ardupilot"``; the ArduPilot flavour renames
    the few parameters it knows (``ParamSpec.ardupilot``) and adds GUID_*.
    """

    def __init__(
        self,
        flavour: str,
        mass: float,
        gravity: float,
        max_rotor_thrust: float,
        sysid: int = 1,
        lockstep: bool = False,
    ) -> None:
        self.flavour = flavour
        full_scale = thrust_full_scale(mass, gravity, max_rotor_thrust)
        specs = _specs(mass, gravity, full_scale, lockstep)
        if flavour == "ardupilot":
            specs += ARDUPILOT_EXTRA
        self.specs = specs
        self._by_name = {s.name: s for s in specs}
        self._by_wire = {self.wire_name(s): s for s in specs}
        self._values = {s.name: float(s.default) for s in specs}
        self._values["MAV_SYS_ID"] = float(sysid)

    def __len__(self) -> int:
        return len(self.specs)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def wire_name(self, spec: ParamSpec) -> str:
        """The name a client sees for ``spec`` in this flavour."""
        return spec.ardupilot if self.flavour == "ardupilot" and spec.ardupilot else spec.name

    def lookup(self, wire_name: str) -> tuple[int, ParamSpec] | None:
        """(index, spec) of a wire name, or None when unknown."""
        spec = self._by_wire.get(wire_name)
        return None if spec is None else (self.specs.index(spec), spec)

    def set(self, name: str, value: float) -> bool:
        """Store ``value`` (already decoded) if finite and in range; True when stored."""
        spec = self._by_name[name]
        if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
            return False
        if spec.kind == INT and value != int(value):
            return False
        self._values[name] = float(int(value)) if spec.kind == INT else float(value)
        return True

    # ---------------------------------------------------------------- wire encoding

    def mav_type(self, spec: ParamSpec) -> int:
        """MAV_PARAM_TYPE of a parameter on the wire."""
        if self.flavour == "ardupilot" and spec.ardupilot_type is not None:
            return spec.ardupilot_type
        return mavlink.MAV_PARAM_TYPE_INT32 if spec.kind == INT else mavlink.MAV_PARAM_TYPE_REAL32

    def type_matches(self, spec: ParamSpec, mav_type: int) -> bool:
        """True when a PARAM_SET's param_type fits ``spec``: PX4's exactly (INT32 / REAL32);
        in the ArduPilot flavour, whose values are C-cast, any integer type for an int."""
        if self.flavour == "ardupilot" and spec.kind == INT:
            return mav_type in _BYTEWISE
        return mav_type == self.mav_type(spec)

    def encode(self, spec: ParamSpec) -> float:
        """The float that goes into PARAM_VALUE.param_value."""
        value = self._values[spec.name]
        if spec.kind == FLOAT or self.flavour == "ardupilot":
            return value
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]

    def decode(self, raw: float, mav_type: int) -> float:
        """The value a PARAM_SET carries, read the way this flavour sends it."""
        if self.flavour == "ardupilot" or mav_type not in _BYTEWISE:
            return float(raw)
        fmt, size = _BYTEWISE[mav_type]
        return float(struct.unpack(fmt, struct.pack("<f", raw)[:size])[0])


#: struct format and byte count of each integer MAV_PARAM_TYPE packed into the float.
_BYTEWISE = {
    mavlink.MAV_PARAM_TYPE_INT8: ("<b", 1),
    mavlink.MAV_PARAM_TYPE_UINT8: ("<B", 1),
    mavlink.MAV_PARAM_TYPE_INT16: ("<h", 2),
    mavlink.MAV_PARAM_TYPE_UINT16: ("<H", 2),
    mavlink.MAV_PARAM_TYPE_INT32: ("<i", 4),
    mavlink.MAV_PARAM_TYPE_UINT32: ("<I", 4),
}
