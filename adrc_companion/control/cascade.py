"""The whole pipeline as one controller object (Figure 2)::

    reference -> TD -> position loop (ESO + law) -> decoupling (Eqs. 13-14)
              -> TD on the attitude command -> attitude loop (ESO + law) -> torques

One compiled kernel steps every vehicle of a batch through both loops, on all
threads from ``PARALLEL_MIN_BATCH`` vehicles on; the blocks it calls
(``td_update``, ``eso_update``, ``law_update``: pure, state in and state out)
are the same functions the block classes use, and ``thrust_and_attitude_sc``
is the core of ``thrust_and_attitude``. A
controller (the paper's "Proposed", the ADRC baseline, ...) is a
``CascadeSpec``: which TD, ESO and law each loop uses, with their
parameters.

Units: position m, angles rad, thrust N, torques N m, time s. Frames: the
paper's z-up world and FLU body (see ``sitl_mock.plant`` for the state
layout the controller reads).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit, prange

from .decoupling import thrust_and_attitude_sc
from .differentiators import N_TD_PARAMS, td_update
from .feedback import N_LAW_PARAMS, law_update
from .nonlinear import sat
from .observers import ESO_VARIABLE_GAIN, N_ESO_PARAMS, eso_update

# Controller state per vehicle: TDs hold (x1, x2), ESOs (z1, z2, z3, L), laws an integrator.
POS_TD, POS_ESO, POS_ETA = 0, 6, 18
ATT_TD, ATT_ESO, ATT_ETA = 21, 27, 39
U_PREV = 42
STATE_SIZE = 46

(N_MASS, N_G, N_JX, N_JY, N_JZ, N_TMIN, N_TMAX, N_TQX, N_TQY, N_TQZ) = range(10)
N_TILT, N_VZMIN, N_COMP_G, N_VEL_MEAS = 10, 11, 12, 13
#: Nonzero: the autopilot closes the vertical loop (ArduCopter's climb-rate thrust); see
#: ``external_vertical``.
N_EXT_VERT = 14
N_NOMINAL = 15

#: Names of the ``internals`` columns, written every step (units as their blocks').
INTERNALS = (
    *(f"{q}_ref_{a}" for q in ("pos", "vel", "acc") for a in "xyz"),
    *(f"eso_{q}_{a}" for q in ("pos", "vel", "dist", "gain") for a in "xyz"),
    *(f"sigma_{a}" for a in "xyz"),
    *(f"v_{a}" for a in "xyz"),
    *(f"cmd_{a}" for a in ("phi", "theta", "psi")),
    *(f"{q}_ref_{a}" for q in ("att", "rate", "angacc") for a in ("phi", "theta", "psi")),
    *(f"eso_{q}_{a}" for q in ("att", "rate", "dist", "gain") for a in ("phi", "theta", "psi")),
    *(f"sigma_{a}" for a in ("phi", "theta", "psi")),
    "sat_tilt",
    "sat_thrust",
    "sat_torque",
)
COLUMN = {name: i for i, name in enumerate(INTERNALS)}
N_INTERNALS = len(INTERNALS)


@dataclasses.dataclass(frozen=True)
class CascadeSpec:
    """Which blocks a cascade uses and their parameters (all arrays float64).

    ``kinds``: (TD, ESO, law) codes for the position and attitude loops;
    ``td`` (2, N_TD_PARAMS), ``eso`` (2, N_ESO_PARAMS), ``law`` (2, 3,
    N_LAW_PARAMS) per loop (and per axis for the law); ``nominal`` the
    controller's model and limits (``nominal_vector``).
    """

    name: str
    kinds: np.ndarray
    td: np.ndarray
    eso: np.ndarray
    law: np.ndarray
    nominal: np.ndarray
    td_from_reference: bool = True


def nominal_vector(
    mass: float,
    gravity: float,
    inertia: tuple[float, float, float],
    thrust_range: tuple[float, float],
    torque_max: tuple[float, float, float],
    tilt_max: float,
    vz_min: float,
    compensate_gravity: bool,
    measured_velocity: bool,
    external_vertical: bool = False,
) -> np.ndarray:
    """Pack the controller's nominal model and limits for the kernel."""
    v = np.zeros(N_NOMINAL)
    v[N_EXT_VERT] = external_vertical
    v[N_MASS], v[N_G] = mass, gravity
    v[N_JX : N_JZ + 1] = inertia
    v[N_TMIN], v[N_TMAX] = thrust_range
    v[N_TQX : N_TQZ + 1] = torque_max
    v[N_TILT], v[N_VZMIN] = tilt_max, vz_min
    v[N_COMP_G], v[N_VEL_MEAS] = compensate_gravity, measured_velocity
    return v


def external_vertical(spec: CascadeSpec) -> CascadeSpec:
    """``spec`` for a vehicle whose autopilot closes the vertical loop itself.

    ArduCopter's SET_ATTITUDE_TARGET without GUID_OPTIONS bit 3 takes a climb rate, not a
    thrust: the thrust the cascade computes is never applied. Left alone, the z ESO sees an
    input that does nothing, the z law drives ``V_z`` down to ``vz_min`` (instead of g) and
    the decoupling (Eq. 14) divides the horizontal accelerations by it: the tilt command sits
    at ``tilt_max``. With this flag ``V_z = g + `` the reference's vertical acceleration
    (what the autopilot's height loop produces while it tracks the climb rate), so the tilt,
    the thrust ``u_T = m |V|`` and the position ESOs' known input match what the vehicle does;
    the z ESO and law still run (logged) but do not act.
    """
    nominal = spec.nominal.copy()
    nominal[N_EXT_VERT] = 1.0
    return dataclasses.replace(spec, nominal=nominal)


#: Batches of at least this many vehicles are stepped on all threads (numba ``prange``);
#: smaller ones in the calling thread: their step is short enough that handing it to the
#: threads costs about what it saves, and much more when other processes contend for the
#: CPUs. Every vehicle is computed alike either way (bit for bit).
PARALLEL_MIN_BATCH = 256


# The kernel hands the blocks their parameters as tuples (values, not arrays: an array
# passed to a compiled call is reference-counted, an atomic operation per call).
assert (N_TD_PARAMS, N_ESO_PARAMS, N_LAW_PARAMS) == (6, 9, 7)


@njit(cache=True, inline="always")
def _td_params(tdp, r):
    return (tdp[r, 0], tdp[r, 1], tdp[r, 2], tdp[r, 3], tdp[r, 4], tdp[r, 5])


@njit(cache=True, inline="always")
def _eso_params(esop, r):
    return (
        esop[r, 0], esop[r, 1], esop[r, 2], esop[r, 3], esop[r, 4], esop[r, 5], esop[r, 6],
        esop[r, 7], esop[r, 8],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _law_params(lawp, r, j):
    return (
        lawp[r, j, 0], lawp[r, j, 1], lawp[r, j, 2], lawp[r, j, 3], lawp[r, j, 4],
        lawp[r, j, 5], lawp[r, j, 6],
    )  # fmt: skip


@njit(cache=True, inline="always")
def _cascade_vehicle(
    i, kinds, tdp, esop, lawp, nom, tan_tilt, cstate, ref, meas, dt, wrench, internals
):
    """Step vehicle ``i`` of the batch: reads and writes row ``i`` of the arrays only
    (``tan_tilt`` = tan(tilt_max), the same for all)."""
    mass, g = nom[N_MASS], nom[N_G]
    g_comp = g if nom[N_COMP_G] != 0.0 else 0.0
    use_meas_vel = nom[N_VEL_MEAS] != 0.0
    td_pos, td_att = _td_params(tdp, 0), _td_params(tdp, 1)
    eso_pos, eso_att = _eso_params(esop, 0), _eso_params(esop, 1)
    phi, theta, psi = meas[i, 6], meas[i, 7], meas[i, 8]
    u_prev = cstate[i, U_PREV]
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    # The position ESO's known input: what the last thrust does at the measured attitude.
    a_cmd = u_prev / mass
    bu0 = (cf * st * cp + sf * sp) * a_cmd
    bu1 = (cf * st * sp - sf * cp) * a_cmd
    bu2 = cf * ct * a_cmd - g_comp
    for j in range(3):
        bu = bu0 if j == 0 else (bu1 if j == 1 else bu2)
        t, o, y = POS_TD + 2 * j, POS_ESO + 4 * j, meas[i, j]
        x1, x2, acc_ref = td_update(kinds[0], td_pos, cstate[i, t], cstate[i, t + 1], ref[i, j], dt)
        z1, z2, z3, gain = eso_update(
            kinds[1], eso_pos, cstate[i, o], cstate[i, o + 1], cstate[i, o + 2], cstate[i, o + 3],
            y, bu, dt,
        )  # fmt: skip
        e = x1 - y
        de = x2 - (meas[i, 3 + j] if use_meas_vel else z2)
        acc, sigma, eta = law_update(
            kinds[2], _law_params(lawp, 0, j), cstate[i, POS_ETA + j], e, de, acc_ref, z3, dt
        )
        cstate[i, t], cstate[i, t + 1] = x1, x2
        cstate[i, o], cstate[i, o + 1], cstate[i, o + 2], cstate[i, o + 3] = z1, z2, z3, gain
        cstate[i, POS_ETA + j] = eta
        internals[i, 24 + j] = acc
        internals[i, j], internals[i, 3 + j], internals[i, 6 + j] = x1, x2, acc_ref
        internals[i, 9 + j], internals[i, 12 + j] = z1, z2
        internals[i, 15 + j], internals[i, 18 + j] = z3, gain
        internals[i, 21 + j] = sigma
    if nom[N_EXT_VERT] != 0.0:
        # The autopilot holds the height (its own loop on a climb rate): the thrust it
        # applies produces the reference's vertical acceleration, so the tilt (and the
        # thrust the position ESOs assume) follow from that, not from the z law.
        internals[i, 26] = internals[i, 8] + g
    else:
        internals[i, 26] += g_comp
    u_t, phi_d, theta_d, tilt_limited = thrust_and_attitude_sc(
        internals[i, 24], internals[i, 25], internals[i, 26], sp, cp, mass, nom[N_VZMIN], tan_tilt
    )
    u_sat = sat(u_t, nom[N_TMIN], nom[N_TMAX])
    internals[i, 27], internals[i, 28], internals[i, 29] = phi_d, theta_d, ref[i, 3]
    torque_limited = False
    wrench[i, 0] = u_sat
    cstate[i, U_PREV] = u_sat
    for j in range(3):
        cmd = phi_d if j == 0 else (theta_d if j == 1 else ref[i, 3])
        inertia = nom[N_JX + j]
        t, o, y = ATT_TD + 2 * j, ATT_ESO + 4 * j, meas[i, 6 + j]
        x1, x2, acc_ref = td_update(kinds[3], td_att, cstate[i, t], cstate[i, t + 1], cmd, dt)
        z1, z2, z3, gain = eso_update(
            kinds[4], eso_att, cstate[i, o], cstate[i, o + 1], cstate[i, o + 2], cstate[i, o + 3],
            y, cstate[i, U_PREV + 1 + j] / inertia, dt,
        )  # fmt: skip
        e = x1 - y
        de = x2 - (meas[i, 9 + j] if use_meas_vel else z2)
        alpha, sigma, eta = law_update(
            kinds[5], _law_params(lawp, 1, j), cstate[i, ATT_ETA + j], e, de, acc_ref, z3, dt
        )
        limit = nom[N_TQX + j]
        tau = sat(inertia * alpha, -limit, limit)
        torque_limited = torque_limited or tau != inertia * alpha
        wrench[i, 1 + j] = tau
        cstate[i, t], cstate[i, t + 1] = x1, x2
        cstate[i, o], cstate[i, o + 1], cstate[i, o + 2], cstate[i, o + 3] = z1, z2, z3, gain
        cstate[i, ATT_ETA + j] = eta
        cstate[i, U_PREV + 1 + j] = tau
        internals[i, 30 + j], internals[i, 33 + j], internals[i, 36 + j] = x1, x2, acc_ref
        internals[i, 39 + j], internals[i, 42 + j] = z1, z2
        internals[i, 45 + j], internals[i, 48 + j] = z3, gain
        internals[i, 51 + j] = sigma
    internals[i, 54] = tilt_limited
    internals[i, 55] = u_sat != u_t
    internals[i, 56] = torque_limited


@njit(cache=True, parallel=True, error_model="numpy")
def cascade_batch(kinds, tdp, esop, lawp, nom, cstate, ref, meas, dt, wrench, internals):
    """Step every vehicle's cascade by ``dt``: ``ref`` (N, 4) = (x, y, z, psi) desired,
    ``meas`` (N, 12) the plant state; writes ``wrench`` (N, 4) and ``internals`` (N, K).

    One vehicle and N vehicles run the same ``_cascade_vehicle``; from
    ``PARALLEL_MIN_BATCH`` vehicles on, the vehicles are shared out among the threads.
    """
    n = meas.shape[0]
    tan_tilt = math.tan(nom[N_TILT])
    if n < PARALLEL_MIN_BATCH:
        for i in range(n):
            _cascade_vehicle(
                i, kinds, tdp, esop, lawp, nom, tan_tilt, cstate, ref, meas, dt, wrench, internals
            )
    else:
        for i in prange(n):
            _cascade_vehicle(
                i, kinds, tdp, esop, lawp, nom, tan_tilt, cstate, ref, meas, dt, wrench, internals
            )


def _readable(value: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """``value`` itself if the kernel can read it as it is (an aligned, writeable, C-ordered
    float64 array of the buffer's shape: the type the kernel is compiled for), else ``value``
    copied into ``buffer``. The kernel only reads it."""
    if (
        type(value) is np.ndarray
        and value.shape == buffer.shape
        and value.dtype == np.float64
        and value.flags.c_contiguous
        and value.flags.writeable
        and value.flags.aligned
    ):
        return value
    buffer[:] = value
    return buffer


class CascadeController:
    """The cascade for one vehicle (``batch=None``) or N vehicles, stepped on data timestamps.

    ``step(reference, state, dt)`` takes the desired ``(x, y, z, psi)`` (4,)
    or (N, 4) and the measured state (12,) or (N, 12) and returns the wrench
    ``[u_T, tau_phi, tau_theta, tau_psi]``. Everything a log needs is in
    ``internals`` (columns ``INTERNALS``) after each step.
    """

    def __init__(self, spec: CascadeSpec, batch: int | None = None) -> None:
        for name, arr, shape in (
            ("td", spec.td, (2, N_TD_PARAMS)),
            ("eso", spec.eso, (2, N_ESO_PARAMS)),
            ("law", spec.law, (2, 3, N_LAW_PARAMS)),
        ):
            if arr.shape != shape:
                raise ValueError(f"CascadeSpec.{name} must have shape {shape}, got {arr.shape}")
        self.spec = spec
        self.batch = batch
        n = 1 if batch is None else batch
        self._state = np.zeros((n, STATE_SIZE))
        self._ref = np.zeros((n, 4))
        self._meas = np.zeros((n, 12))
        self._wrench = np.zeros((n, 4))
        self._internals = np.zeros((n, N_INTERNALS))

    def reset(
        self,
        state: np.ndarray,
        reference: np.ndarray,
        reference_rate: np.ndarray | None = None,
    ) -> None:
        """Start the TDs on the reference (or at zero, ``td_from_reference=False``), the
        ESOs on the measured state with a zero disturbance estimate, thrust at hover."""
        st = np.broadcast_to(np.asarray(state, dtype=float), self._meas.shape)
        ref = np.broadcast_to(np.asarray(reference, dtype=float), self._ref.shape)
        rate = np.zeros_like(ref) if reference_rate is None else reference_rate
        rate = np.broadcast_to(np.asarray(rate, dtype=float), self._ref.shape)
        s = self._state
        s[:] = 0.0
        if self.spec.td_from_reference:
            s[:, POS_TD : POS_TD + 6 : 2] = ref[:, :3]
            s[:, POS_TD + 1 : POS_TD + 6 : 2] = rate[:, :3]
            s[:, ATT_TD : ATT_TD + 6 : 2] = st[:, 6:9]
            s[:, ATT_TD + 4] = ref[:, 3]
            s[:, ATT_TD + 5] = rate[:, 3]
        s[:, POS_ESO : POS_ESO + 12 : 4] = st[:, 0:3]
        s[:, POS_ESO + 1 : POS_ESO + 12 : 4] = st[:, 3:6]
        s[:, ATT_ESO : ATT_ESO + 12 : 4] = st[:, 6:9]
        s[:, ATT_ESO + 1 : ATT_ESO + 12 : 4] = st[:, 9:12]
        for loop, base in enumerate((POS_ESO, ATT_ESO)):
            if self.spec.kinds[3 * loop + 1] == ESO_VARIABLE_GAIN:
                s[:, base + 3 : base + 12 : 4] = max(self.spec.eso[loop, 3], self.spec.eso[loop, 4])
        s[:, U_PREV] = self.spec.nominal[N_MASS] * self.spec.nominal[N_G]
        self._internals[:] = 0.0

    def step(self, reference: np.ndarray, state: np.ndarray, dt: float) -> np.ndarray:
        """One control step of ``dt`` seconds (> 0); returns the wrench (a view, copy to keep)."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if self.batch is None:
            self._ref[:] = reference
            self._meas[:] = state
            ref, meas = self._ref, self._meas
        else:  # a large batch's arrays are read in place when they can be (no copy a step)
            ref, meas = _readable(reference, self._ref), _readable(state, self._meas)
        sp = self.spec
        cascade_batch(
            sp.kinds,
            sp.td,
            sp.eso,
            sp.law,
            sp.nominal,
            self._state,
            ref,
            meas,
            dt,
            self._wrench,
            self._internals,
        )
        return self._wrench[0] if self.batch is None else self._wrench

    @property
    def internals(self) -> np.ndarray:
        """Per-step internals, (K,) or (N, K); column names in ``INTERNALS``."""
        return self._internals[0] if self.batch is None else self._internals

    @property
    def state(self) -> np.ndarray:
        """The controller's state, (STATE_SIZE,) or (N, STATE_SIZE)."""
        return self._state[0] if self.batch is None else self._state
