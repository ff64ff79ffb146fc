"""Section 4.4: the helix under the disturbances of Eqs. 65-66, and Table 4's IAE."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from sitl_mock.plant import QuadrotorPlant

from ..config import Config
from ..control.baselines import CONTROLLERS
from ..control.cascade import COLUMN, CascadeController
from ..trajectories import helix

AXES = ("x", "y", "z", "phi", "theta", "psi")


#: A reference in the paper's frame: ``t`` (s) -> ``(ref, rate)``, each (4,) = (x, y, z, psi)
#: in m and rad and their time derivatives in m/s and rad/s (``trajectories.helix`` at a fixed
#: yaw, or any ``trajectories.Trajectory``).
TrajectoryFn = Callable[[float], tuple[np.ndarray, np.ndarray]]
#: Applied to each control step's wrench (4,) (N, N m) before it is held; returns the wrench
#: the plant receives (e.g. the link layer's normalise / float32 / denormalise round trip).
WrenchFilter = Callable[[np.ndarray], np.ndarray]
#: Applied to a copy of the plant state (12,) before the controller sees it; returns the
#: state it measures (e.g. the link layer's telemetry encode / decode round trip).
StateFilter = Callable[[np.ndarray], np.ndarray]

#: Tolerance (relative) on "the control period is a whole number of plant steps".
_PERIOD_RTOL = 1e-9


@dataclasses.dataclass
class TrackingRun:
    """One controller's flight: one row per control step, sampled at the step's end.

    Row k belongs to the control step taken at ``t_k = k P`` (``P`` the control
    period): ``t`` is ``t_(k+1) = (k + 1) P``, ``state`` the plant state there
    (after the wrench was held over the whole period), ``reference`` the raw
    reference there, ``wrench`` the wrench held over ``[t_k, t_(k+1))`` (after
    any wrench filter) and ``internals`` the controller's at ``t_k``. With ``P``
    the plant step this is one row per plant step, as Table 4 was computed.
    """

    controller: str
    t: np.ndarray  # (n,) s
    state: np.ndarray  # (n, 12) plant state
    wrench: np.ndarray  # (n, 4) N, N m
    internals: np.ndarray  # (n, K) see cascade.INTERNALS
    reference: np.ndarray  # (n, 4) raw reference at t
    error: np.ndarray  # (n, 6) |error| on x, y, z, phi, theta, psi as Table 4 takes it
    iae: dict[str, float]


def initial_state(cfg: Config, trajectory: TrajectoryFn | None = None) -> np.ndarray:
    """On the reference at t = 0 (``on_reference``; default the helix) with its yaw, or at
    rest at the origin (``origin``)."""
    tr = cfg.experiments.tracking
    s0 = np.zeros(12)
    if tr.start == "on_reference":
        ref, _ = helix(0.0, tr.yaw) if trajectory is None else trajectory(0.0)
        s0[:3] = ref[:3]
        s0[8] = ref[3]
    return s0


def sample_trajectory(trajectory: TrajectoryFn, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``trajectory`` at each of ``times`` (s): references and rates, (n, 4) each."""
    pairs = [trajectory(float(t)) for t in times]
    refs = np.array([np.asarray(ref, dtype=float) for ref, _ in pairs]).reshape(len(times), 4)
    rates = np.array([np.asarray(rate, dtype=float) for _, rate in pairs]).reshape(len(times), 4)
    return refs, rates


def hold_steps(control_period: float, dt: float) -> int:
    """Plant steps of ``dt`` (s) in one ``control_period`` (s); ValueError unless a whole
    number >= 1 of them."""
    steps = round(control_period / dt)
    if steps < 1 or abs(steps * dt - control_period) > _PERIOD_RTOL * control_period:
        raise ValueError(
            f"control_period {control_period:g} s must be a positive multiple of the "
            f"plant step {dt:g} s"
        )
    return steps


def simulate_tracking(
    cfg: Config,
    controller: str,
    duration: float | None = None,
    *,
    control_period: float | None = None,
    trajectory: TrajectoryFn | None = None,
    wrench_filter: WrenchFilter | None = None,
    state_filter: StateFilter | None = None,
) -> TrackingRun:
    """Fly ``controller`` (a key of ``CONTROLLERS``) along ``trajectory`` (default the helix).

    The plant steps by ``cfg.experiments.tracking.dt``; the controller runs once per
    ``control_period`` (s, default the plant step; a whole multiple of it) on the plant
    state at that instant (through ``state_filter`` if given, there and at the reset) with
    ``dt = control_period``, and its wrench (through ``wrench_filter`` if given) is held
    constant over the plant steps of the period: the zero-order hold of ``sitl-mock
    --lockstep --period``. ``state`` and ``error`` stay the plant's true state.
    ``duration`` (s, default the config's) is rounded to a whole number of control
    periods. Rows: see ``TrackingRun``; IAE is the rectangle rule over them with step
    ``control_period``.
    """
    tr = cfg.experiments.tracking
    dt = tr.dt
    period = dt if control_period is None else control_period
    hold = hold_steps(period, dt)
    n = round((tr.duration if duration is None else duration) / period)
    ctrl = CascadeController(CONTROLLERS[controller](cfg))
    plant = QuadrotorPlant(cfg.vehicle, cfg.disturbance)
    plant.reset(initial_state(cfg, trajectory))
    plant_times = dt * np.arange(n * hold + 1)
    times = plant_times[::hold]
    refs, rates = (
        helix(times, tr.yaw) if trajectory is None else sample_trajectory(trajectory, times)
    )

    def measured() -> np.ndarray:
        return plant.state if state_filter is None else state_filter(plant.state.copy())

    ctrl.reset(measured(), refs[0], rates[0])
    state = np.empty((n, 12))
    wrench = np.empty((n, 4))
    internals = np.empty((n, len(COLUMN)))
    for k in range(n):
        wrench[k] = ctrl.step(refs[k], measured(), period)
        internals[k] = ctrl.internals
        if wrench_filter is not None:
            wrench[k] = wrench_filter(wrench[k].copy())
        for j in range(k * hold, (k + 1) * hold):
            state[k] = plant.step(wrench[k], plant_times[j], dt)
    error = tracking_error(cfg, state, internals, refs[1:])
    iae = {a: float(v) for a, v in zip(AXES, error.sum(axis=0) * period, strict=True)}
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
