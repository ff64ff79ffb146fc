"""The position loop behind an autopilot's attitude loop, offline (docs/tuning.md, "Real
autopilots: the inner loop").

The autopilot is modelled as what the companion measured of PX4 1.15 SIH: the roll and pitch
it reaches follow the commanded ones through a delay and a first-order lag,
``e^(-L s) / (tau s + 1)`` (``benchmarks/px4_inner_loop.py identify``), the yaw is held at
the reference's, the thrust is applied as commanded, and the vehicle is the point mass of
Eq. 9 without disturbances. The controller runs at the autopilot's telemetry period (PX4
sends ODOMETRY at its estimator's 125 Hz whatever rate is asked). sitl-mock's own attitude
loop is much faster than PX4's, which is why flights against it show no cycle.

Pure: no I/O, no clocks; the periods are arguments.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control.cascade import COLUMN, CascadeController, CascadeSpec
from ..trajectories import helix
from .spectrum import largest_oscillation

#: Fitted on PX4 1.15.4 SIH helix flights (roll and pitch: 0.15-0.18 s, 0.04-0.06 s).
PX4_SIH_DELAY_S = 0.16
PX4_SIH_TAU_S = 0.05
#: PX4's ODOMETRY period (EKF2 at 125 Hz).
PX4_ODOMETRY_PERIOD_S = 0.008


@dataclasses.dataclass
class InnerLoopRun:
    """Rows per control step: ``t`` (s), ``state`` (n, 12), ``reference`` (n, 4),
    ``internals`` (n, K); ``rms_error_m``, ``max_error_m`` against the raw reference;
    ``oscillation`` (``spectrum.largest_oscillation``)."""

    t: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    internals: np.ndarray
    rms_error_m: float
    max_error_m: float
    oscillation: dict | None


def fly_behind_lag(
    spec: CascadeSpec,
    yaw: float,
    duration: float = 20.0,
    period: float = PX4_ODOMETRY_PERIOD_S,
    delay: float = PX4_SIH_DELAY_S,
    tau: float = PX4_SIH_TAU_S,
    substeps: int = 8,
) -> InnerLoopRun:
    """Fly the helix (Eq. 66, from its first point) with ``spec`` through the inner-loop
    model: each ``period`` (s) the cascade's ``cmd_phi``/``cmd_theta`` enter a delay line of
    ``round(delay / period)`` steps and then a first-order lag of ``tau`` (s); the thrust
    ``u_T`` acts at once. Euler over ``substeps`` per period (the lag and the point mass)."""
    mass, g = spec.nominal[0], spec.nominal[1]
    ctrl = CascadeController(spec)
    ref0, rate0 = helix(0.0, yaw)
    state = np.zeros(12)
    state[0:3], state[3:6], state[8] = ref0[:3], rate0[:3], yaw
    ctrl.reset(state, ref0, rate0)
    line = [np.zeros(2)] * round(delay / period)
    h = period / substeps
    n = round(duration / period)
    ts, states, refs, internals = (np.zeros(n), np.zeros((n, 12)), np.zeros((n, 4)), None)
    for i in range(n):
        ref, _ = helix(i * period, yaw)
        u_t = ctrl.step(ref, state, period)[0]
        row = ctrl.internals
        internals = np.zeros((n, row.size)) if internals is None else internals
        internals[i] = row
        line.append(np.array([row[COLUMN["cmd_phi"]], row[COLUMN["cmd_theta"]]]))
        cmd = line.pop(0)
        for _ in range(substeps):
            state[6:8] += (cmd - state[6:8]) * h / tau
            phi, theta = state[6], state[7]
            a = u_t / mass
            acc = np.array(
                [
                    (
                        math.cos(phi) * math.sin(theta) * math.cos(yaw)
                        + math.sin(phi) * math.sin(yaw)
                    )
                    * a,
                    (
                        math.cos(phi) * math.sin(theta) * math.sin(yaw)
                        - math.sin(phi) * math.cos(yaw)
                    )
                    * a,
                    math.cos(phi) * math.cos(theta) * a - g,
                ]
            )
            state[3:6] += acc * h
            state[0:3] += state[3:6] * h
        ts[i] = (i + 1) * period
        states[i], refs[i] = state, helix(ts[i], yaw)[0]
    err = np.linalg.norm(states[:, :3] - refs[:, :3], axis=1)
    return InnerLoopRun(
        ts,
        states,
        refs,
        internals,
        float(np.sqrt(np.mean(err**2))),
        float(err.max()),
        largest_oscillation(ts, internals),
    )
