"""The companion's flight loop: connect, then per telemetry sample a phase step (the
control step when flying); the watchdogs between samples.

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

The pieces: ``phases`` (the phases and their transitions, which ``Flight`` runs),
``autopilots`` (one adapter per autopilot: PX4, ArduCopter, sitl-mock as either),
``outputs`` (one encoder per output), ``options`` and ``recorder``; this module is the
timed loop and the control step.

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
from dataclasses import replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.scheduling import PacedCollector, use_rt_priority

from ..config import Config
from ..control.baselines import CONTROLLERS
from ..control.baselines.proposed import behind_autopilot
from ..control.cascade import CascadeController, external_vertical
from ..link import ardupilot as ap
from ..link import setpoints as sp
from ..link.connection import Link, LinkError
from ..link.telemetry import Sample, TelemetryDecoder
from ..trajectories import FlightPlan, make_trajectory
from . import safety, timing
from .autopilots import AUTOPILOTS, Autopilot, version_text
from .options import (
    EXIT_FAULT,
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_REFUSED,
    EXIT_TAKEN,
    EXIT_USAGE,
    FlightError,
    FlyOptions,
)
from .outputs import Output, make_output
from .phases import FINAL, PhaseMachine
from .recorder import Recorder

__all__ = [
    "EXIT_FAULT", "EXIT_INTERNAL", "EXIT_OK", "EXIT_REFUSED", "EXIT_TAKEN", "EXIT_USAGE",
    "Flight", "FlightError", "FlyOptions", "Recorder", "flight_log", "fly",
]  # fmt: skip


class Flight(PhaseMachine):
    """One ``fly``: build with the config and options, then ``run()`` -> exit code."""

    def __init__(self, cfg: Config, opts: FlyOptions) -> None:
        super().__init__()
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
        self.rec = Recorder()
        self.decoder = TelemetryDecoder()
        self.watchdog = safety.Watchdog(opts.stale_s)
        self.latch = safety.FaultLatch(opts.hold_after_s)
        self.link: Link | None = None
        self.autopilot: Autopilot | None = None
        self.encoder: Output | None = None
        self.output = opts.output
        self.norm: sp.Normalisation | None = None
        self.behind_autopilot = False
        self.clock = timing.SampleClock(1.0 / opts.rate_hz, max(opts.gap_s, 1.0 / opts.rate_hz))
        self.unwrap = timing.YawUnwrapper()
        self.last_sample: Sample | None = None
        self.last_send = 0.0
        self.signal_name: str | None = None
        self.sys_status: Any = None
        self.next_hb_request = 0.0
        self.stale_reported = False
        self.fault_reported = ""
        self.repeated = 0

    def say(self, text: str) -> None:
        if not self.opts.quiet:
            print(f"adrc-companion: {text}", flush=True)

    # ------------------------------------------------------------------ connect

    def _connect(self) -> None:
        """Open the link, meet the autopilot, choose the output and its encoder, ask for
        the telemetry."""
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
        if kind not in AUTOPILOTS:
            raise FlightError(
                "the HEARTBEAT names neither PX4 nor ArduPilot; pass --autopilot px4|ardupilot",
                EXIT_USAGE,
            )
        link.request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        params = AUTOPILOTS[kind].read_params(link)
        link.wait(lambda: link.autopilot_version is not None, 1.0)
        self.autopilot = autopilot = AUTOPILOTS[kind](link, params, o, self.say)
        autopilot.check_lockstep()
        proposed = o.controller == "Proposed"
        autopilot.configure(
            self.decoder, self.cfg.controllers.proposed.behind_autopilot.apply if proposed
            else "never",
        )  # fmt: skip
        self.output, self.behind_autopilot = autopilot.output, autopilot.behind_autopilot
        nom, lim = self.cfg.nominal, self.cfg.controllers.limits
        self.norm = norm = sp.Normalisation.from_params(
            params, nom.mass * nom.gravity, tuple(lim.torque_max), lim.thrust_max
        )
        thrust = autopilot.thrust(norm)
        self._adapt_controller(thrust.external_vertical)
        vehicle = (nom.mass, nom.gravity, tuple(nom.inertia), tuple(lim.torque_max),
                   lim.thrust_max)  # fmt: skip
        self.encoder = make_output(self.output, link, norm, thrust, vehicle)
        for name, hz in autopilot.streams(o.rate_hz).items():
            link.message_interval(getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), hz)
        self.say(
            f"connected to {kind} {version_text(link)} sysid {link.target_system} on "
            f"{o.connect}; output {self.output}, thrust model hover {norm.thrust.hover:.3f} "
            f"full scale {norm.thrust.full_scale:.2f} N ({norm.source}), "
            f"{'lockstep' if o.lockstep else f'{o.rate_hz:g} Hz'}"
        )

    def _adapt_controller(self, external: bool) -> None:
        """The cascade for where it runs: the position loop behind the autopilot's attitude
        loop; with ``external``, the vertical loop left to the autopilot (ArduCopter's
        climb-rate thrust: the cascade's thrust is never applied, so its z loop would wind
        the thrust down and the tilt saturate)."""
        if self.behind_autopilot:
            self.ctrl = CascadeController(behind_autopilot(self.cfg, self.ctrl.spec))
            self.ctrl.reset(np.zeros(12), np.zeros(4))
        if external:
            self.ctrl = CascadeController(external_vertical(self.ctrl.spec))
            self.ctrl.reset(np.zeros(12), np.zeros(4))

    def thrust_field(self) -> dict | None:
        """ArduPilot: what SET_ATTITUDE_TARGET.thrust carried (for metrics.json), else None."""
        return None if self.autopilot is None else self.autopilot.thrust_field()

    def _on_message(self, msg: Any, received: float) -> None:
        if msg.get_type() == "SYS_STATUS":
            self.sys_status = msg
        self.decoder.feed(msg, received)

    def _on_signal(self, signum: int, _frame: Any) -> None:
        name = signal.Signals(signum).name
        if self.signal_name is not None:
            raise KeyboardInterrupt  # a second signal: stop now (logs are still flushed)
        self.signal_name = name

    # ------------------------------------------------------------------ the loop

    def run(self) -> int:
        """Fly; returns the exit code (``message`` says why)."""
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        refused = use_rt_priority(self.opts.rt_priority)
        if refused is not None:
            self.say(refused)
        try:
            self._connect()
            self._enter_ready()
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
        while self.phase not in FINAL:
            link.poll(min(period, 0.02) if not o.lockstep else 0.02, o.busy_poll)
            now = time.monotonic()
            link.beat(now)
            if self.signal_name is not None and self.phase not in ("land",):
                self._start_landing(f"{self.signal_name}: landing")
            self._check_pending(now)
            self._check_mode(now)
            if self.phase == "ready":
                self._check_ready(now)
            if self.phase in FINAL:
                break
            got = False
            while self.phase not in FINAL:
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
                raise FlightError(
                    "landing did not finish in time; the autopilot has it", EXIT_REFUSED
                )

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
        self._phase_step(s, tick, now)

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
                self._send(self.encoder.safe(self.last_sample)[0])
        elif self.phase == "fly" and not self.latch.reason.startswith("non"):
            self.latch.update(None, now)

    # ------------------------------------------------------------------ send

    def _send(self, msg: Any) -> None:
        self.link.send(msg)
        self.last_send = time.monotonic()

    def _send_idle(self, s: Sample) -> None:
        self._send(self.encoder.idle(s))

    def _send_safe(self, s: Sample) -> None:
        self._send(self.encoder.safe(s)[0])

    # ------------------------------------------------------------------ fly

    def _start_plan(self, s: Sample) -> None:
        """The first sample of the flight: the plan starts here, the controller from it."""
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

    def _fly(self, s: Sample, tick: timing.Tick, now: float) -> None:
        """One control step: the plan's reference, the cascade, the setpoint (or the safe one
        when the command is unsafe), the record; a persistent fault holds, the plan's end
        lands."""
        if self.engage_us is None:
            self._start_plan(s)
        if tick.gap:
            self.ctrl.restart_observers(s.state)
            if tick.gap >= self.opts.stale_s:
                self.say(f"telemetry gap of {tick.gap:.2f} s at t = {s.t:.3f} s: ESOs restarted")
        tau = (s.t_us - self.engage_us) * 1e-6
        ref, _ = self.plan(tau)
        segment = self.plan.segment(tau)
        wrench = np.array(self.ctrl.step(ref, s.state, tick.dt), dtype=float)
        internals = np.array(self.ctrl.internals, dtype=float)
        if self.opts.inject_nan_at is not None and tau >= self.opts.inject_nan_at:
            wrench[1] = math.nan  # test hook: a controller that produces NaN
        if self.opts.inject_error_at is not None and tau >= self.opts.inject_error_at:
            raise RuntimeError("injected fault (test hook)")
        msg, setpoint, saturated, fault = self.encoder.command(s, wrench, internals)
        persistent = self.latch.update(fault, now)
        if fault is not None:
            if self.fault_reported != fault:
                self.say(f"unsafe command ({fault}) at t = {s.t:.3f} s: sending level, hover")
                self.fault_reported = fault
            msg, setpoint = self.encoder.safe(s)
            saturated = np.zeros(4, dtype=bool)
        elif self.fault_reported:
            self.say(f"command healthy again at t = {s.t:.3f} s")
            self.fault_reported = ""
        prev_send = self.last_send
        self._send(msg)
        self._record(s, ref, wrench, setpoint, internals, sent=self.last_send,
                     period=self.last_send - prev_send if self.rec.t else math.nan,
                     saturated=saturated, segment=segment, safe=fault is not None)  # fmt: skip
        if persistent:
            self._hold(f"{self.latch.reason} for {self.opts.hold_after_s:g} s")
        elif segment == "done":
            self._start_landing(f"{self.trajectory.name} flown")

    def _record(
        self, s: Sample, ref: np.ndarray, wrench: np.ndarray, setpoint: np.ndarray,
        internals: np.ndarray, *, sent: float, period: float, saturated: np.ndarray,
        segment: str, safe: bool,
    ) -> None:  # fmt: skip
        """One row of the log, with this sample's latency and deadline misses: its answer,
        and for the samples it superseded the first setpoint after them, later than one
        period (the next sample, at the measured rate) after arrival."""
        latency = sent - s.received
        nominal = self.clock.period_s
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
        r.safe.append(safe)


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
            "autopilot": flight.autopilot.name,
            "lockstep": opts.lockstep,
            "trajectory": flight.trajectory.name,
            "takeoff_s": None if flight.plan is None else flight.plan.takeoff_s,
            "engaged_at_s": float(log.t[0]),
            "safe_command_steps": int(np.sum(flight.rec.arrays()["safe"])),
            "repeated_samples": flight.repeated,
            "rejected_samples": flight.decoder.rejected,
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
