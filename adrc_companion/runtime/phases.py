"""The flight's phases and their transitions, one small method each.

``connect`` -> ``ready`` (wait for the pre-arm checks and an estimate; nothing is
changed on the vehicle) -> ``warmup`` (PX4: stream idle setpoints for ``WARMUP_S`` of
data time) -> ``engage`` (OFFBOARD or GUIDED, arm; ArduCopter also takes off) -> ``fly``
(the plan: take-off segment, then the trajectory) -> ``land`` (NAV_LAND / LAND, disarm
when on the ground) -> ``done``. ``stopped``: someone else took the vehicle (mode change
or disarm), or a persistent fault made the companion ask for HOLD.

Requests to the autopilot (mode, arm, take-off, land, disarm, hold) go one at a time
(``pending``) and are settled by their COMMAND_ACK or retried after 3 s.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from ..link.connection import Link
from ..link.telemetry import Sample, TelemetryDecoder
from ..trajectories import FlightPlan, Trajectory
from . import readiness, timing
from .autopilots import Autopilot
from .options import EXIT_FAULT, EXIT_OK, EXIT_REFUSED, EXIT_TAKEN, FlightError, FlyOptions

#: PX4 wants setpoints streaming for ~1 s before OFFBOARD; we give it this much data time.
WARMUP_S = 1.1
#: ArduPilot's GUIDED take-off must reach the height within this many seconds of data time
#: plus height / TAKEOFF_MIN_SPEED (m/s), else the companion lands.
TAKEOFF_TIMEOUT_S, TAKEOFF_MIN_SPEED = 10.0, 0.25
#: Ground-station-visible EXTENDED_SYS_STATE.landed_state value for "on ground".
LANDED_ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
#: After touch-down: s (data time) the autopilot's land detector is given to disarm (PX4's
#: COM_DISARM_LAND is 2 s by default) before the companion asks, then the waits between
#: its further requests.
DISARM_WAIT_S, DISARM_RETRY_S = 4.0, (2.0, 4.0)
#: Phases in which the flight loop runs no more.
FINAL = ("done", "stopped")
#: Phases before the vehicle flies: a landing there is a disarm instead.
BEFORE_TAKEOFF = ("ready", "warmup", "engage", "connect")


class PhaseMachine:
    """The phases of one flight; ``Flight`` (``loop``) runs it.

    The subclass provides the vehicle (``link``, ``autopilot``, ``decoder``,
    ``sys_status``, ``last_sample``), the plan (``opts``, ``trajectory``) and what is
    sent: ``say``, ``_send_idle`` (level, no thrust), ``_send_safe`` (level, hover) and
    ``_fly`` (one control step of the plan).
    """

    link: Link | None
    autopilot: Autopilot | None
    decoder: TelemetryDecoder
    sys_status: Any
    last_sample: Sample | None
    opts: FlyOptions
    trajectory: Trajectory

    def __init__(self) -> None:
        self.phase = "connect"
        self.exit_code = EXIT_OK
        self.message = ""
        self.pending: str | None = None  # "mode", "arm", "takeoff", "land", "disarm", "hold"
        self.pending_at = 0.0
        self.accepted: set[str] = set()  # the requests the autopilot accepted
        self.tries = 0
        self.ready_since = 0.0
        self.waiting_for: list[str] = []
        self.next_wait_report = 0.0
        self.mode_at_connect: int | None = None
        self.warm_start_us: int | None = None
        self.origin = np.zeros(3)  # where the vehicle was armed
        self.awaiting_takeoff = False  # ArduPilot's own take-off runs
        self._takeoff_since_us: int | None = None
        self.engaged_at = 0.0
        self.engage_us: int | None = None  # the plan's t = 0 (data time)
        self.plan: FlightPlan | None = None
        self.land_started = 0.0
        self.on_ground_since: int | None = None
        self.disarm_requests = 0

    def say(self, text: str) -> None:
        raise NotImplementedError

    def _send_idle(self, s: Sample) -> None:
        raise NotImplementedError

    def _send_safe(self, s: Sample) -> None:
        raise NotImplementedError

    def _fly(self, s: Sample, tick: timing.Tick, now: float) -> None:
        raise NotImplementedError

    # ------------------------------------------------------------------ per sample

    def _phase_step(self, s: Sample, tick: timing.Tick, now: float) -> None:
        """Answer a fresh sample as the phase wants."""
        if self.phase == "ready":  # nothing is sent before the vehicle can be taken, but
            if self.opts.lockstep:  # the lockstep mock's time waits for an answer
                self._send_idle(s)
        elif self.phase == "warmup":
            self._warmup_step(s)
        elif self.phase == "engage":
            self._engage_step(s)
            if self.phase == "fly":
                self._fly_step(s, tick, now)
            elif not self._autopilot_takes_off():
                self._send_idle(s)
        elif self.phase == "fly":
            self._fly_step(s, tick, now)
        elif self.phase == "land":
            self._land_step(s)

    # ------------------------------------------------------------------ ready

    def _enter_ready(self) -> None:
        self.phase = "ready"
        self.ready_since = time.monotonic()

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
            self.phase = "warmup" if self.autopilot.warms_up else "engage"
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

    # ------------------------------------------------------------------ warm-up

    def _warmup_step(self, s: Sample) -> None:
        if self.warm_start_us is None:
            self.warm_start_us = s.t_us
        if (s.t_us - self.warm_start_us) * 1e-6 >= WARMUP_S and self.pending is None:
            self.phase = "engage"
        self._send_idle(s)

    # ------------------------------------------------------------------ engage

    def _engage_step(self, s: Sample) -> None:
        if self.pending is not None:
            return
        hb = self.link.heartbeat
        armed = hb is not None and hb.armed
        in_mode = hb is not None and self.autopilot.is_control_mode(hb.custom_mode)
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
        before, autopilot = self.mode_at_connect, self.autopilot
        if (
            hb is None
            or hb.armed
            or before is None
            or not autopilot.is_control_mode(hb.custom_mode)
        ):
            return ""
        autopilot.set_mode(before)
        return f"; mode set back to {autopilot.mode_name(before)}"

    def _needs_takeoff(self) -> bool:
        """ArduPilot (attitude/rates output): NAV_TAKEOFF not yet accepted."""
        return self.autopilot.takes_off and "takeoff" not in self.accepted

    def _autopilot_takes_off(self) -> bool:
        """ArduCopter's own GUIDED take-off is requested or running. Any SET_ATTITUDE_TARGET
        would end it (ModeGuided::set_angle switches GUIDED to its angle sub-mode; on the
        ground with no climb it spools down), so in real time the companion stays silent
        until the height is reached. In lockstep the mock needs every sample answered (its
        take-off ignores setpoints)."""
        return (
            self.autopilot.takes_off
            and not self.opts.lockstep
            and (self.pending == "takeoff" or self.awaiting_takeoff)
        )

    def _engage_now(self, now: float) -> None:
        self.phase, self.engaged_at = "fly", now
        self.engage_us = None  # the next sample starts the plan

    # ------------------------------------------------------------------ requests

    def _request(self, what: str) -> None:
        link, autopilot = self.link, self.autopilot
        self.pending, self.pending_at = what, time.monotonic()
        self.tries += 1
        if what == "mode":
            autopilot.set_control_mode()
        elif what == "arm":
            link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        elif what == "takeoff":
            autopilot.take_off(float(self.trajectory(0.0)[0][2]))
        elif what == "land":
            autopilot.land()
        elif what == "disarm":
            link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        elif what == "hold":
            autopilot.set_hold_mode()

    def _command_of(self, what: str) -> int:
        """The command whose COMMAND_ACK answers request ``what``."""
        return {
            "mode": mavlink.MAV_CMD_DO_SET_MODE,
            "hold": mavlink.MAV_CMD_DO_SET_MODE,
            "arm": mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            "disarm": mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            "takeoff": mavlink.MAV_CMD_NAV_TAKEOFF,
            "land": self.autopilot.LAND_COMMAND,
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
        self._accepted(what, now)

    def _accepted(self, what: str, now: float) -> None:
        """The transition a request's acceptance makes."""
        if what == "mode" and self.phase == "engage":
            self.say(f"{self.autopilot.control_mode_label} accepted")
        elif what == "arm" and self.phase == "engage":
            self.say("armed")
            if self.last_sample is not None:
                self.origin = self.last_sample.state[:3].copy()
            if self.autopilot.takes_off:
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

    # ------------------------------------------------------------------ fly

    def _check_mode(self, now: float) -> None:
        """Someone else changed the mode or disarmed: stop commanding at once."""
        hb = self.link.heartbeat if self.link else None
        if hb is None or self.phase != "fly" or hb.at <= self.engaged_at + 1e-3:
            return
        if self.awaiting_takeoff:
            return
        if not self.autopilot.is_control_mode(hb.custom_mode) or not hb.armed:
            what = (
                f"mode changed to {self.autopilot.mode_name(hb.custom_mode)}"
                if hb.armed
                else "vehicle disarmed"
            )
            self.phase = "stopped"
            self.exit_code = EXIT_TAKEN
            self.message = f"{what} by someone else: stopped commanding at once"

    def _fly_step(self, s: Sample, tick: timing.Tick, now: float) -> None:
        if self.awaiting_takeoff and self._taking_off(s, now):
            return
        self._fly(s, tick, now)

    def _taking_off(self, s: Sample, now: float) -> bool:
        """ArduCopter's own take-off: True while it runs (the companion lands when it does
        not reach the height in time); at the height the flight starts from here."""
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
                return True
            if not self._autopilot_takes_off():
                self._send_safe(s)
            return True
        self.awaiting_takeoff = False
        self.engaged_at = now
        return False

    # ------------------------------------------------------------------ hold

    def _hold(self, why: str) -> None:
        self.say(f"persistent fault ({why}): asking the autopilot to hold position")
        self.exit_code = EXIT_FAULT
        self._request("hold")
        ok = self.link.wait(lambda: self.pending is None or self._hold_acked(), 2.0)
        self.phase = "stopped"
        if not ok:
            self.say("no answer to the hold request (link silent); stopped commanding")
            self.message = f"stopped: {why}; the hold request went unanswered"
        elif self._confirm_hold():
            self.message = f"stopped: {why}; the autopilot holds position"
        else:
            self.message = f"stopped: {why}; the hold was asked but not seen in HEARTBEAT"

    def _secure(self) -> str:
        """After an internal error: ask a flying vehicle to hold, disarm one on the ground;
        returns what was done (never raises: the link itself may be what failed)."""
        try:
            hb = self.link.heartbeat if self.link is not None else None
            if hb is None or not hb.armed:
                return "the vehicle was not armed"
            if self.phase in ("fly", "land", "stopped"):
                self._request("hold")
                if not self.link.wait(self._hold_acked, 2.0):
                    return "no answer to the hold request"
                held = self._confirm_hold()  # an ACK may refuse: the HEARTBEAT tells
                return "the autopilot holds position" if held else "the hold was not seen"
            self.link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
            return "disarm requested"
        except Exception as exc:
            return f"could not command the autopilot ({exc}); its offboard-loss failsafe acts"

    def _confirm_hold(self) -> bool:
        """Wait (2 s at most) for the HEARTBEAT to show the hold mode, say which; True if
        it did."""
        link, asked = self.link, time.monotonic()
        link.request_message(mavlink.MAVLINK_MSG_ID_HEARTBEAT)

        def in_hold() -> bool:
            hb = link.heartbeat
            return hb is not None and hb.at > asked and self.autopilot.is_hold_mode(hb.custom_mode)

        seen = link.wait(in_hold, 2.0)
        hb = link.heartbeat
        mode = "no HEARTBEAT" if hb is None else self.autopilot.mode_name(hb.custom_mode)
        self.say(f"hold {'confirmed' if seen else 'not seen'}: HEARTBEAT mode {mode}")
        return seen

    def _hold_acked(self) -> bool:
        return mavlink.MAV_CMD_DO_SET_MODE in self.link.acks

    # ------------------------------------------------------------------ land

    def _start_landing(self, why: str) -> None:
        if self.phase in BEFORE_TAKEOFF:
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
            self._send_safe(s)  # answer the sample; LAND ignores the setpoint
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
