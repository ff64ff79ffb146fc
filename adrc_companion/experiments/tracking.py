"""Section 4.4: the helix under the disturbances of Eqs. 65-66, and Table 4's IAE."""

from __future__ import annotations

import dataclasses

import numpy as np

from sitl_mock.plant import QuadrotorPlant

from ..config import Config
from ..control.baselines import CONTROLLERS
from ..control.cascade import COLUMN, CascadeController
from ..trajectories import helix

AXES = ("x", "y", "z", "phi", "theta", "psi")


@dataclasses.dataclass
class TrackingRun:
    """One controller's flight: arrays sampled after every step (time ``t`` is the step's end)."""

    controller: str
    t: np.ndarray  # (n,) s
    state: np.ndarray  # (n, 12) plant state
    wrench: np.ndarray  # (n, 4) N, N m
    internals: np.ndarray  # (n, K) see cascade.INTERNALS
    reference: np.ndarray  # (n, 4) raw reference at t
    error: np.ndarray  # (n, 6) |error| on x, y, z, phi, theta, psi as Table 4 takes it
    iae: dict[str, float]


def initial_state(cfg: Config) -> np.ndarray:
    """On the reference at t = 0 (``on_reference``) or at rest at the origin, yaw per config."""
    tr = cfg.experiments.tracking
    s0 = np.zeros(12)
    if tr.start == "on_reference":
        ref, _ = helix(0.0, tr.yaw)
        s0[:3] = ref[:3]
        s0[8] = tr.yaw
    return s0


def simulate_tracking(cfg: Config, controller: str, duration: float | None = None) -> TrackingRun:
    """Fly ``controller`` (a key of ``CONTROLLERS``) along the helix; plant and control share dt."""
    tr = cfg.experiments.tracking
    dt = tr.dt
    n = round((tr.duration if duration is None else duration) / dt)
    ctrl = CascadeController(CONTROLLERS[controller](cfg))
    plant = QuadrotorPlant(cfg.vehicle, cfg.disturbance)
    plant.reset(initial_state(cfg))
    times = dt * np.arange(n + 1)
    refs, rates = helix(times, tr.yaw)
    ctrl.reset(plant.state, refs[0], rates[0])
    state = np.empty((n, 12))
    wrench = np.empty((n, 4))
    internals = np.empty((n, len(COLUMN)))
    for k in range(n):
        wrench[k] = ctrl.step(refs[k], plant.state, dt)
        internals[k] = ctrl.internals
        state[k] = plant.step(wrench[k], times[k], dt)
    error = tracking_error(cfg, state, internals, refs[1:])
    iae = {a: float(v) for a, v in zip(AXES, error.sum(axis=0) * dt, strict=True)}
    iae["sum"] = float(sum(iae.values()))
    return TrackingRun(controller, times[1:], state, wrench, internals, refs[1:], error, iae)


def tracking_error(
    cfg: Config, state: np.ndarray, internals: np.ndarray, reference: np.ndarray
) -> np.ndarray:
    """|error| per axis against the references the config names (PAPER_NOTES 11).

    Position against the raw helix or the ISTD-filtered one; attitude against
    the TD-filtered attitude command or the raw one from the decoupling (Eq. 14).
    """
    tr = cfg.experiments.tracking
    if tr.position_error_against == "raw":
        pos_ref = reference[:, :3]
    else:
        pos_ref = internals[:, COLUMN["pos_ref_x"] : COLUMN["pos_ref_x"] + 3]
    first = COLUMN["att_ref_phi"] if tr.attitude_error_against == "filtered" else COLUMN["cmd_phi"]
    att_ref = internals[:, first : first + 3]
    return np.abs(np.concatenate([pos_ref - state[:, :3], att_ref - state[:, 6:9]], axis=1))
