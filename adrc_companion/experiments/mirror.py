"""The lockstep flight without MAVLink: the companion's actuator-output flight, replayed.

``mirror_flight`` runs the *same* pieces the MAVLink flight runs, minus the sockets:
the mock's world (``sitl_mock.simulation.Simulation``: plant, disturbance, ground, the
actuator path ``denormalise``) with a stand-in commander that applies the companion's
controls from the engagement sample on (motors off before, as the disarmed mock), the
companion's plan (take-off segment, then the trajectory, ``trajectories.FlightPlan``),
its controller stepped on the sample times, and the link's normalisation round trip
(``Normalisation.actuator_controls`` -> float32 on the wire -> the mock's full scales).

``telemetry="float32"`` feeds the controller what ODOMETRY carries (NED position,
quaternion, body-FRD velocity and rates rounded to float32, decoded by
``adrc_companion.frames``): the MAVLink flight's inputs exactly. ``"exact"`` feeds the
float64 plant state, to measure what the float32 telemetry costs.

Only this offline experiment imports ``sitl_mock`` (the simulated world).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sitl_mock.frames import plant_to_ned, quat_to_dcm
from sitl_mock.params import ParamTable
from sitl_mock.setpoints import ActuatorSetpoint
from sitl_mock.simulation import STEP_US, Simulation

from .. import frames
from ..config import Config
from ..control.baselines import CONTROLLERS
from ..control.cascade import CascadeController
from ..link.setpoints import Normalisation
from ..trajectories import FlightPlan, Trajectory

#: The companion's warm-up (data time) and the two exchanges its mode and arm requests take.
WARMUP_S, ENGAGE_EXCHANGES = 1.1, 2


@dataclasses.dataclass
class MirrorRun:
    """Rows as the flight records them (one per answered sample from engagement)."""

    t: np.ndarray  # (n,) s
    observed: np.ndarray  # (n, 12) what the controller saw
    truth: np.ndarray  # (n, 12) the float64 plant state at t
    reference: np.ndarray  # (n, 4)
    wrench: np.ndarray  # (n, 4) controller output
    setpoint: np.ndarray  # (n, 4) thrust, roll, pitch, yaw controls as sent
    saturated: np.ndarray  # (n, 4) bool
    internals: np.ndarray  # (n, K)
    segment: np.ndarray  # (n,) "takeoff" | "track" | "done"


class _Commander:
    """Stands in for the mock's commander: the held setpoint, None before engagement."""

    setpoint: ActuatorSetpoint | None = None

    def update(self, t: float, nav) -> ActuatorSetpoint | None:
        return self.setpoint


def default_engage_us(period_us: int) -> int:
    """The sample at which the companion's lockstep flight engages: the first sample past
    ``WARMUP_S`` of streaming, plus the OFFBOARD and arm exchanges."""
    k = -(-round(WARMUP_S * 1e6) // period_us)
    return (k + ENGAGE_EXCHANGES) * period_us


def observe(ned) -> np.ndarray:
    """What ODOMETRY carries (float32 on the wire) decoded as the companion decodes it."""
    f32 = np.float32
    pos = np.asarray(f32(ned.position), dtype=float)
    q = np.asarray(f32(ned.q), dtype=float)
    v_body = np.asarray(f32(quat_to_dcm(ned.q).T @ ned.velocity), dtype=float)
    rates = np.asarray(f32(ned.rates), dtype=float)
    return frames.state_from_odometry(pos, q, v_body, rates)


def mirror_flight(
    cfg: Config,
    trajectory: Trajectory,
    norm: Normalisation,
    period_us: int,
    engage_us: int | None = None,
    controller: str = "Proposed",
    takeoff_s: float | None = None,
    telemetry: str = "float32",
    flavour: str = "px4",
) -> MirrorRun:
    """Replay the lockstep actuator flight (module docstring) until the plan is done."""
    if period_us % STEP_US or period_us <= 0:
        raise ValueError(f"period must be a positive multiple of {STEP_US} us")
    if telemetry not in ("float32", "exact"):
        raise ValueError("telemetry must be 'float32' or 'exact'")
    v = cfg.vehicle
    params = ParamTable(flavour, v.mass, v.gravity, v.max_rotor_thrust)
    cmd = _Commander()
    sim = Simulation(v, cfg.disturbance, params, cmd)
    ctrl = CascadeController(CONTROLLERS[controller](cfg))
    engage_us = default_engage_us(period_us) if engage_us is None else engage_us
    sim.advance(engage_us)
    rows: dict[str, list] = {k: [] for k in MirrorRun.__dataclass_fields__}
    plan: FlightPlan | None = None
    dt = period_us * 1e-6
    max_steps = 10_000_000
    for _ in range(max_steps):
        t_us = sim.t_us
        truth = sim.state.copy()
        state = observe(plant_to_ned(truth)) if telemetry == "float32" else truth
        if plan is None:
            start = np.array([state[0], state[1], state[2], state[8]])
            plan = FlightPlan(trajectory, start, takeoff_s, origin=start[:3])  # fly's default
            ref0, rate0 = plan(0.0)
            ctrl.reset(state, ref0, rate0)
        tau = (t_us - engage_us) * 1e-6
        ref, _ = plan(tau)
        segment = plan.segment(tau)
        wrench = np.array(ctrl.step(ref, state, dt), dtype=float)
        controls, sat, _ = norm.actuator_controls(wrench)
        wire = np.asarray(np.float32(controls), dtype=float)
        cmd.setpoint = ActuatorSetpoint(wire)
        for name, value in (
            ("t", t_us * 1e-6), ("observed", state), ("truth", truth), ("reference", ref),
            ("wrench", wrench), ("setpoint", controls[[3, 0, 1, 2]]),
            ("saturated", sat[[3, 0, 1, 2]]), ("internals", np.array(ctrl.internals)),
            ("segment", segment),
        ):  # fmt: skip
            rows[name].append(value)
        if segment == "done":
            break
        sim.advance(t_us + period_us)
    return MirrorRun(**{k: np.array(v) for k, v in rows.items()})


def mirror_log(run: MirrorRun):
    """A ``runlog.FlightLog`` of the mirror (loop timings NaN: there is no loop)."""
    from ..runtime.runlog import FlightLog

    n = len(run.t)
    return FlightLog(
        t=run.t, state=run.observed, reference=run.reference, wrench=run.wrench,
        setpoint=run.setpoint, internals=run.internals, period_s=np.full(n, np.nan),
        latency_s=np.full(n, np.nan), missed=np.zeros(n, dtype=bool),
        saturated=run.saturated.astype(bool), output="actuator",
    )  # fmt: skip
