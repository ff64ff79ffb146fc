"""One encoder per output: the controller's wrench -> the setpoint message for the autopilot.

Each encoder builds its message, the values the log keeps as the setpoint (thrust first),
the saturation flags and the fault check (``safety.check_command``), and its two stand-in
messages: *safe* (level, hover thrust: a fault, stale telemetry) and *idle* (level, no
thrust: before the flight, to keep the stream alive). ``attitude`` and ``rates`` send
SET_ATTITUDE_TARGET and share one thrust encoder, chosen by the autopilot
(``autopilots``): normalised thrust, the same with ArduCopter's angle boost undone, or
ArduCopter's climb rate.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from .. import frames
from ..control.cascade import COLUMN
from ..link import setpoints as sp
from ..link.connection import Link
from ..link.telemetry import Sample
from . import safety

#: Gain (1/s) of the attitude error in the ``rates`` output and of the altitude error in
#: ArduPilot's climb-rate thrust.
RATE_OUTPUT_GAIN, CLIMB_GAIN = 6.0, 1.0
#: Control-group order (roll, pitch, yaw, thrust) -> the log's (thrust, roll, pitch, yaw).
THRUST_FIRST = np.array([3, 0, 1, 2])


class Command(NamedTuple):
    """One control step's setpoint, as sent and as logged."""

    message: Any
    setpoint: np.ndarray  # (4,) the values sent, thrust first
    saturated: np.ndarray  # (4,) bool, which of them were clipped
    fault: str | None  # why the command is unsafe (then the safe message goes instead)


# ---------------------------------------------------------------------------- thrust


class NormalisedThrust:
    """SET_ATTITUDE_TARGET.thrust as a collective thrust over full scale (PX4; ArduCopter
    with GUID_OPTIONS bit 3)."""

    meaning = "thrust"
    #: The autopilot holds the height itself (the cascade's thrust is never applied).
    external_vertical = False

    def __init__(self, norm: sp.Normalisation) -> None:
        self.norm = norm

    @property
    def safe(self) -> float:
        """The thrust field of the safe message: hover."""
        return self.norm.thrust.hover

    def encode(self, s: Sample, internals: np.ndarray, thrust_n: float) -> tuple[float, bool, bool]:
        """-> (thrust field, clipped, finite and in the envelope)."""
        return self.norm.thrust_normalised(thrust_n)


class BoostCompensatedThrust(NormalisedThrust):
    """ArduCopter with ATC_ANGLE_BOOST: it multiplies the normalised thrust by
    1 / (cos roll cos pitch) of the current attitude (AC_AttitudeControl_Multi::
    get_throttle_boosted), so the companion multiplies by cos roll cos pitch first."""

    def encode(self, s: Sample, internals: np.ndarray, thrust_n: float) -> tuple[float, bool, bool]:
        thrust, clipped, ok = super().encode(s, internals, thrust_n)
        thrust *= math.cos(float(s.state[6])) * math.cos(float(s.state[7]))
        return thrust, clipped, ok


class ClimbRateThrust:
    """ArduCopter without GUID_OPTIONS bit 3: the thrust field is a climb rate,
    ``(thrust - 0.5) * 2 * WPNAV_SPEED_UP`` above 0.5, ``WPNAV_SPEED_DN`` below; the climb
    rate sent is the position TD's plus ``CLIMB_GAIN`` times the height error."""

    meaning = "climb_rate"
    external_vertical = True
    safe = 0.5  # no climb

    def __init__(self, up_m_s: float, down_m_s: float) -> None:
        self.up, self.down = up_m_s, down_m_s

    def encode(self, s: Sample, internals: np.ndarray, thrust_n: float) -> tuple[float, bool, bool]:
        vz = internals[COLUMN["vel_ref_z"]] + CLIMB_GAIN * (
            internals[COLUMN["pos_ref_z"]] - s.state[2]
        )
        speed = self.up if vz >= 0 else self.down
        raw = 0.5 + vz / (2.0 * speed)
        clipped = min(max(raw, 0.0), 1.0)
        return clipped, clipped != raw, math.isfinite(raw)


Thrust = NormalisedThrust | ClimbRateThrust


# ---------------------------------------------------------------------------- outputs


class Output:
    """An output's encoder; the target is read from the link at each message (it is the
    system whose HEARTBEAT the link follows)."""

    name: str

    def __init__(self, link: Link) -> None:
        self.link = link

    def _target(self) -> tuple[int, int]:
        return (self.link.target_system, self.link.target_component or 1)

    def command(self, s: Sample, wrench: np.ndarray, internals: np.ndarray) -> Command:
        """The setpoint answering ``s`` for the controller's ``wrench`` and ``internals``."""
        raise NotImplementedError

    def safe(self, s: Sample | None) -> tuple[Any, np.ndarray]:
        """Level, hover thrust (see ``safety``) -> (message, logged setpoint)."""
        raise NotImplementedError

    def idle(self, s: Sample) -> Any:
        """Level, no thrust: streamed before the flight and while the autopilot lands."""
        raise NotImplementedError


class ActuatorOutput(Output):
    """SET_ACTUATOR_CONTROL_TARGET: the torques and thrust normalised (sitl-mock only)."""

    name = "actuator"

    def __init__(self, link: Link, norm: sp.Normalisation, vehicle: tuple) -> None:
        super().__init__(link)
        self.norm = norm
        self.vehicle = vehicle  # (mass, gravity, inertia, torque_max, thrust_max) for safety

    def command(self, s: Sample, wrench: np.ndarray, internals: np.ndarray) -> Command:
        controls, sat, ok = self.norm.actuator_controls(wrench)
        fault = safety.check_command(wrench, controls, ok)
        msg = sp.actuator_message(self.link.mav, s.t_us, controls, self._target())
        return Command(msg, controls[THRUST_FIRST], sat[THRUST_FIRST], fault)

    def safe(self, s: Sample | None) -> tuple[Any, np.ndarray]:
        state = None if s is None else s.state
        t_us = 0 if s is None else s.t_us
        controls, _, _ = self.norm.actuator_controls(safety.safe_wrench(state, *self.vehicle))
        msg = sp.actuator_message(self.link.mav, t_us, controls, self._target())
        return msg, controls[THRUST_FIRST]

    def idle(self, s: Sample) -> Any:
        return sp.actuator_message(self.link.mav, s.t_us, np.zeros(4), self._target())


class AttitudeTargetOutput(Output):
    """SET_ATTITUDE_TARGET: the decoupling's attitude (or body rates toward it) and thrust."""

    def __init__(self, link: Link, thrust: Thrust) -> None:
        super().__init__(link)
        self.thrust = thrust

    def command(self, s: Sample, wrench: np.ndarray, internals: np.ndarray) -> Command:
        phi_d = internals[COLUMN["cmd_phi"]]
        theta_d = internals[COLUMN["cmd_theta"]]
        psi_d = internals[COLUMN["cmd_psi"]]
        tilt = math.acos(max(-1.0, min(1.0, math.cos(phi_d) * math.cos(theta_d))))
        thrust_n = wrench[0]
        thrust, sat_t, ok = self.thrust.encode(s, internals, thrust_n)
        saturated = np.array([sat_t, False, False, False])
        msg, values, checked = self._attitude_command(s, internals, phi_d, theta_d, psi_d, thrust)
        fault = safety.check_command(np.array([thrust_n, *checked]), values, ok, tilt)
        return Command(msg, values, saturated, fault)

    def _attitude_command(
        self, s: Sample, internals: np.ndarray, phi_d: float, theta_d: float, psi_d: float,
        thrust: float,
    ) -> tuple[Any, np.ndarray, tuple]:  # fmt: skip
        """-> (message, logged setpoint, the commanded angles or rates the check sees)."""
        raise NotImplementedError

    def safe(self, s: Sample | None) -> tuple[Any, np.ndarray]:
        yaw = 0.0 if s is None else float(s.state[8])
        return self._level(0 if s is None else s.t_us, yaw, self.thrust.safe)

    def _level(self, t_us: int, yaw: float, thrust: float) -> tuple[Any, np.ndarray]:
        """Level at ``yaw`` with ``thrust`` -> (message, logged setpoint)."""
        q = frames.attitude_quaternion(0.0, 0.0, yaw)
        msg = sp.attitude_message(self.link.mav, t_us, q, thrust, self._target())
        return msg, np.array([thrust, 0.0, 0.0, -yaw])

    def idle(self, s: Sample) -> Any:
        return self._level(s.t_us, float(s.state[8]), 0.0)[0]


class AttitudeOutput(AttitudeTargetOutput):
    """The attitude quaternion of the decoupling (phi_d, theta_d, psi_d)."""

    name = "attitude"

    def _attitude_command(
        self, s: Sample, internals: np.ndarray, phi_d: float, theta_d: float, psi_d: float,
        thrust: float,
    ) -> tuple[Any, np.ndarray, tuple]:  # fmt: skip
        q = frames.attitude_quaternion(phi_d, theta_d, psi_d)
        values = np.array([thrust, *frames.ned_euler_from_paper(phi_d, theta_d, psi_d)])
        msg = sp.attitude_message(self.link.mav, s.t_us, q, thrust, self._target())
        return msg, values, (phi_d, theta_d, psi_d)


class RatesOutput(AttitudeTargetOutput):
    """Body rates: the attitude TD's rate plus ``RATE_OUTPUT_GAIN`` times the attitude
    error on the measured attitude."""

    name = "rates"

    def _attitude_command(
        self, s: Sample, internals: np.ndarray, phi_d: float, theta_d: float, psi_d: float,
        thrust: float,
    ) -> tuple[Any, np.ndarray, tuple]:  # fmt: skip
        att_ref = internals[COLUMN["att_ref_phi"] : COLUMN["att_ref_phi"] + 3]
        rate_ref = internals[COLUMN["rate_ref_phi"] : COLUMN["rate_ref_phi"] + 3]
        err = att_ref - s.state[6:9]
        err[2] = frames.nearest_branch(err[2], 0.0)
        euler_rate = rate_ref + RATE_OUTPUT_GAIN * err
        rates = frames.rates_frd_from_paper(float(s.state[6]), float(s.state[7]), euler_rate)
        msg = sp.rates_message(self.link.mav, s.t_us, rates, thrust, self._target())
        return msg, np.array([thrust, *rates]), tuple(euler_rate)

    def safe(self, s: Sample | None) -> tuple[Any, np.ndarray]:
        thrust, rates = self.thrust.safe, np.zeros(3)
        msg = sp.rates_message(self.link.mav, 0 if s is None else s.t_us, rates, thrust,
                               self._target())  # fmt: skip
        return msg, np.array([thrust, *rates])


def make_output(
    name: str, link: Link, norm: sp.Normalisation, thrust: Thrust, vehicle: tuple
) -> Output:
    """The encoder of output ``name`` (``actuator``, ``attitude`` or ``rates``)."""
    if name == ActuatorOutput.name:
        return ActuatorOutput(link, norm, vehicle)
    return {AttitudeOutput.name: AttitudeOutput, RatesOutput.name: RatesOutput}[name](link, thrust)
