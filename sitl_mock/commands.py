"""COMMAND_LONG / COMMAND_INT: every command gets a COMMAND_ACK (UNSUPPORTED when unknown).

A command with an infinite parameter, or a NaN in a parameter it uses (``USED``), has no
effect and is answered DENIED. (Real PX4 rounds a NaN ARM param1 with ``lroundf`` and takes
it as a disarm: the mock refuses it instead, a documented deliberate difference.)"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .modes import Mode, mode_from_custom, px4_mode_from
from .simulation import Simulation
from .telemetry import EARTH_RADIUS_M, StreamTable, Telemetry
from .vehicle import ACCEPTED, DENIED, FORCE_MAGIC, Vehicle

UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
FAILED = mavlink.MAV_RESULT_FAILED

#: Reply = (MAV_RESULT, messages to send back on the link the command came from).
Reply = tuple[int, list[Any]]

#: The parameters (0-based) each command uses and that have no NaN meaning ("default",
#: "unset").
USED: dict[int, tuple[int, ...]] = {
    # ARM param2 NaN is "not forced": MAVSDK fills the params it does not use with NaN.
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: (0,),
    mavlink.MAV_CMD_DO_SET_MODE: (0, 1, 2),
    mavlink.MAV_CMD_DO_SET_HOME: (0,),
    mavlink.MAV_CMD_REQUEST_MESSAGE: (0,),
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: (0, 1),
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: (0,),
}


class Commands:
    """Executes commands against the commander, the simulation and the telemetry."""

    def __init__(self, commander: Vehicle, sim: Simulation, telemetry: Telemetry) -> None:
        self.commander, self.sim, self.telemetry = commander, sim, telemetry
        self.flavour = commander.flavour
        self._table: dict[int, Callable[[list[float], StreamTable], Reply]] = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._set_mode,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            mavlink.MAV_CMD_NAV_LAND: self._mode_command(Mode.LAND),
            mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._mode_command(Mode.RTL),
            mavlink.MAV_CMD_DO_SET_HOME: self._set_home,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._request_message,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._send_message(
                mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            ),
            mavlink.MAV_CMD_GET_HOME_POSITION: self._send_message(
                mavlink.MAVLINK_MSG_ID_HOME_POSITION
            ),
        }

    def execute(self, command: int, params: list[float], streams: StreamTable) -> Reply:
        """Run ``command`` with its seven params; infinite params are refused."""
        handler = self._table.get(command)
        if handler is None:
            return UNSUPPORTED, []
        if any(math.isinf(p) for p in params):
            return DENIED, []
        if not all(math.isfinite(params[i]) for i in USED.get(command, ())):
            return DENIED, []
        return handler(params, streams)

    # ------------------------------------------------------------------ handlers

    def _arm_disarm(self, p: list[float], _: StreamTable) -> Reply:
        if math.isnan(p[0]):
            return DENIED, []
        force = p[1] == FORCE_MAGIC
        c, t, nav = self.commander, self.sim.t, self.sim.nav
        result = c.arm(t, nav, force) if p[0] >= 0.5 else c.disarm(t, nav, force)
        return result, []

    def _set_mode(self, p: list[float], _: StreamTable) -> Reply:
        if not all(math.isfinite(v) for v in p[:3]):
            return DENIED, []
        if self.flavour == "ardupilot":
            mode = mode_from_custom("ardupilot", int(p[1]))
        elif int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            mode = px4_mode_from(int(p[1]), int(p[2]))
        else:
            mode = None
        if mode is None:
            return DENIED, []
        return self.commander.set_mode(mode, self.sim.t, self.sim.nav), []

    def _takeoff(self, p: list[float], _: StreamTable) -> Reply:
        c = self.commander
        if self.flavour == "ardupilot":
            # ArduCopter: GUIDED and armed, param7 = altitude above home.
            if c.mode is not Mode.OFFBOARD or not c.armed or math.isnan(p[6]):
                return FAILED, []
            return c.takeoff(self.sim.t, self.sim.nav, p[6]), []
        above_home = None if math.isnan(p[6]) else p[6] - self.telemetry.home.alt + c.home[2]
        return c.takeoff(self.sim.t, self.sim.nav, above_home), []

    def _mode_command(self, mode: Mode) -> Callable[[list[float], StreamTable], Reply]:
        def run(_p: list[float], _s: StreamTable) -> Reply:
            return self.commander.set_mode(mode, self.sim.t, self.sim.nav), []

        return run

    def _set_home(self, p: list[float], _: StreamTable) -> Reply:
        if p[0] >= 0.5:
            self.commander.home = self.sim.nav.position.copy()
            return ACCEPTED, []
        if not all(math.isfinite(v) for v in p[4:7]) or abs(p[4]) > 90 or abs(p[5]) > 180:
            return DENIED, []
        home = self.telemetry.home
        north = math.radians(p[4] - home.lat) * EARTH_RADIUS_M
        east = math.radians(p[5] - home.lon) * EARTH_RADIUS_M * math.cos(math.radians(home.lat))
        self.commander.home = np.array([north, east, home.alt - p[6]])
        return ACCEPTED, []

    def _request_message(self, p: list[float], _: StreamTable) -> Reply:
        msg_id = int(p[0]) if math.isfinite(p[0]) else -1
        if not self.telemetry.supports(msg_id):
            return DENIED, []
        return ACCEPTED, [self.telemetry.build(msg_id)]

    def _send_message(self, msg_id: int) -> Callable[[list[float], StreamTable], Reply]:
        def run(_p: list[float], _s: StreamTable) -> Reply:
            return ACCEPTED, [self.telemetry.build(msg_id)]

        return run

    def _set_message_interval(self, p: list[float], streams: StreamTable) -> Reply:
        if not math.isfinite(p[0]) or math.isnan(p[1]):
            return DENIED, []
        if int(p[0]) == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            # PX4 1.15.4 answers FAILED; ArduCopter 4.5.7 ACCEPTED (the mock's HEARTBEAT
            # nevertheless stays at 1 Hz of wall clock: a documented difference).
            return (FAILED if self.flavour == "px4" else ACCEPTED), []
        return (ACCEPTED if streams.set_interval(int(p[0]), p[1]) else DENIED), []

    def _get_message_interval(self, p: list[float], streams: StreamTable) -> Reply:
        msg_id = int(p[0]) if math.isfinite(p[0]) else -1
        if msg_id not in streams.interval:
            return DENIED, []
        reply = self.telemetry.mav.message_interval_encode(msg_id, streams.interval[msg_id])
        return ACCEPTED, [reply]


def command_int_params(msg: Any) -> list[float]:
    """COMMAND_INT's fields as COMMAND_LONG's param1..7 (x, y degE7 -> deg in global frames)."""
    global_frames = (
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    )
    scale = 1e-7 if msg.frame in global_frames else 1e-4
    return [msg.param1, msg.param2, msg.param3, msg.param4, msg.x * scale, msg.y * scale, msg.z]
