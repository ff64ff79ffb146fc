"""The simulated quadrotor (Eqs. 5-9, RK4) and the disturbances of Eqs. 65-66.

Closed forms the plant must reproduce (dt = 1 ms, RK4), with the deviation measured:
hover at rest 0.0; free fall without drag 1.3e-13, with drag 6.4e-11; roll spin-up
1.2e-13 relative; yaw spin-up 6e-17; motor lag 5e-10.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from sitl_mock.config import (
    AxisDisturbance,
    DisturbanceConfig,
    Vector3Disturbance,
    VehicleConfig,
    load_world,
)
from sitl_mock.disturbances import SinusoidalDisturbance
from sitl_mock.plant import (
    LANES,
    PARALLEL_MIN_BATCH,
    SMALL_TURN,
    QuadrotorPlant,
    _angle_trig,
    _rk4_vehicle,
    _stage_trig,
    _turned,
)

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.yaml"
DT = 1e-3
VEH = VehicleConfig()
M, G = VEH.mass, VEH.gravity
JX, JY, JZ = VEH.inertia
HOVER = np.array([M * G, 0.0, 0.0, 0.0])
NO_DRAG = dataclasses.replace(VEH, drag=(0.0, 0.0, 0.0))


def fly(plant, wrench, duration, t0=0.0):
    """Constant wrench for ``duration``; times t_k = (k + 1) dt and the states after each step."""
    n = round(duration / DT)
    states = np.empty((n, *plant.state.shape))
    for k in range(n):
        states[k] = plant.step(wrench, t0 + k * DT, DT)
    return DT * np.arange(1, n + 1), states


def test_default_vehicle_is_the_papers():
    assert M == 1.65
    assert VEH.inertia == (0.1782, 0.1782, 0.03191)
    assert VEH.rotor_inertia == 0.000099


@pytest.mark.parametrize("disturbance", ["none", "disabled"])
def test_hover_equilibrium(disturbance):
    """Wrench [m g, 0, 0, 0] from rest: the state stays at rest (to 1e-9) for 2 s."""
    dist = None
    if disturbance == "disabled":
        dist = dataclasses.replace(load_world(PAPER)[1], enabled=False)
    plant = QuadrotorPlant(VEH, dist)
    start = np.zeros(12)
    start[:3] = [1.0, -2.0, 3.0]
    start[8] = 0.4
    plant.reset(start)
    _, states = fly(plant, HOVER, 2.0)
    assert np.abs(states - start).max() <= 1e-9


def test_free_fall_without_drag():
    """Zero thrust, no drag: z = -g t^2 / 2, vz = -g t (to 1e-6); nothing else moves."""
    plant = QuadrotorPlant(NO_DRAG)
    t, s = fly(plant, np.zeros(4), 2.0)
    np.testing.assert_allclose(s[:, 2], -0.5 * G * t**2, rtol=0, atol=1e-6)
    np.testing.assert_allclose(s[:, 5], -G * t, rtol=0, atol=1e-6)
    assert np.abs(s[:, [0, 1, 3, 4, 6, 7, 8, 9, 10, 11]]).max() == 0.0


def test_free_fall_with_drag():
    """Zero thrust, drag k_z: vz = -(g/a)(1 - e^{-a t}), z = -(g/a)(t - (1 - e^{-a t})/a),
    a = k_z / m, to 1e-6 (and the drag effect, 0.044 m at 2 s, is resolved)."""
    plant = QuadrotorPlant(VEH)
    t, s = fly(plant, np.zeros(4), 2.0)
    a = VEH.drag[2] / M
    vz = -(G / a) * (1.0 - np.exp(-a * t))
    z = -(G / a) * (t - (1.0 - np.exp(-a * t)) / a)
    np.testing.assert_allclose(s[:, 5], vz, rtol=0, atol=1e-6)
    np.testing.assert_allclose(s[:, 2], z, rtol=0, atol=1e-6)
    assert np.abs(z + 0.5 * G * t**2).max() > 1e-2  # not the drag-free answer


@pytest.mark.parametrize("tau", [0.01, 0.05])
def test_roll_torque_spin_up(tau):
    """Hover thrust + roll torque tau (rotors stay > 0): phi = tau t^2 / (2 Jx) to 1e-9 relative
    over 0.5 s; the gyroscopic term of Eq. 5 gives theta = J_r Omega_r tau t^3 / (6 Jx Jy)."""
    plant = QuadrotorPlant(VEH)
    t, s = fly(plant, np.array([M * G, tau, 0.0, 0.0]), 0.5)
    assert plant.rotor_thrust.min() > 0.0
    phi = tau * t**2 / (2.0 * JX)
    np.testing.assert_allclose(s[:, 6], phi, rtol=1e-9, atol=0)
    np.testing.assert_allclose(s[:, 9], tau * t / JX, rtol=1e-9, atol=0)
    f = plant.rotor_thrust
    kappa = VEH.thrust_coefficient
    omega_r = math.sqrt(f[0] / kappa) - math.sqrt(f[1] / kappa)
    omega_r += math.sqrt(f[2] / kappa) - math.sqrt(f[3] / kappa)
    theta = VEH.rotor_inertia * omega_r * tau * t**3 / (6.0 * JX * JY)
    np.testing.assert_allclose(s[:, 7], theta, rtol=1e-3, atol=1e-15)
    assert np.abs(s[-1, 7]) > 1e-10  # the gyroscopic coupling is there


@pytest.mark.parametrize("tau", [0.001, -0.005])
def test_yaw_torque_spin_up(tau):
    """Hover thrust + yaw torque: psi = tau t^2 / (2 Jz) to 1e-9 relative; roll, pitch and
    position stay exactly 0."""
    plant = QuadrotorPlant(VEH)
    t, s = fly(plant, np.array([M * G, 0.0, 0.0, tau]), 0.5)
    assert plant.rotor_thrust.min() > 0.0
    np.testing.assert_allclose(s[:, 8], tau * t**2 / (2.0 * JZ), rtol=1e-9, atol=0)
    assert np.abs(s[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 10]]).max() == 0.0


@pytest.mark.parametrize(
    "wrench", [[16.0, 0.0, 0.0, 0.0], [16.0, 0.3, -0.2, 0.01], [10.0, -0.4, 0.5, -0.02]]
)
def test_rotor_allocation_round_trip(wrench):
    """Rotor thrusts (+ layout of Eq. 6) reproduce the wrench: sum = u_T,
    l (f4 - f2) = tau_phi, l (f3 - f1) = tau_theta, c_N/kappa (f1 - f2 + f3 - f4) = tau_psi."""
    plant = QuadrotorPlant(VEH)
    plant.step(np.array(wrench), 0.0, DT)
    f = plant.rotor_thrust
    arm, c = VEH.arm_length, VEH.moment_coefficient / VEH.thrust_coefficient
    achieved = [f.sum(), arm * (f[3] - f[1]), arm * (f[2] - f[0]), c * (f[0] - f[1] + f[2] - f[3])]
    np.testing.assert_allclose(achieved, wrench, rtol=0, atol=1e-12)
    assert np.all(f > 0.0)


def test_rotor_thrust_clipped_at_zero_and_max():
    plant = QuadrotorPlant(VEH)
    plant.step(np.array([1.0, 2.0, 0.0, 0.0]), 0.0, DT)  # f2 = 0.25 - 0.5 * 2 / l < 0
    f = plant.rotor_thrust
    assert f[1] == 0.0
    assert f[3] > 0.0
    capped = QuadrotorPlant(dataclasses.replace(VEH, max_rotor_thrust=3.0))
    capped.step(np.array([40.0, 0.0, 0.0, 0.0]), 0.0, DT)
    np.testing.assert_array_equal(capped.rotor_thrust, 3.0)


def test_motor_lag_first_order():
    """motor_time_constant T = 0.05 s: after a thrust step each rotor follows
    f(t) = f_c + (f_0 - f_c) exp(-t / T) (to 1e-8; RK4 of a linear ODE)."""
    T = 0.05
    plant = QuadrotorPlant(dataclasses.replace(VEH, motor_time_constant=T))
    f0, fc = 0.25 * M * G, 0.25 * (M * G + 4.0)
    np.testing.assert_array_equal(plant.rotor_thrust, f0)  # reset puts the rotors at hover
    n = 300
    thrusts = np.empty((n, 4))
    for k in range(n):
        plant.step(np.array([M * G + 4.0, 0.0, 0.0, 0.0]), k * DT, DT)
        thrusts[k] = plant.rotor_thrust
    t = DT * np.arange(1, n + 1)
    expected = fc + (f0 - fc) * np.exp(-t / T)
    np.testing.assert_allclose(thrusts, np.repeat(expected[:, None], 4, axis=1), rtol=0, atol=1e-8)


def test_fast_motor_lag_with_zero_command_stays_finite():
    """motor_time_constant = 0.7 ms (allowed: [0, 1] s) at the 1 ms step, thrust cut to 0."""
    plant = QuadrotorPlant(dataclasses.replace(VEH, motor_time_constant=0.0007))
    state = plant.step(np.zeros(4), 0.0, DT)
    assert np.all(plant.rotor_thrust > 0.0)  # the lagged rotor state itself is fine
    assert np.all(np.isfinite(state))


def test_motor_lag_with_zero_command_at_dt_equal_T_is_finite():
    """dt / T = 1: every RK4 stage thrust stays >= 0."""
    plant = QuadrotorPlant(dataclasses.replace(VEH, motor_time_constant=DT))
    _, states = fly(plant, np.zeros(4), 0.1)
    assert np.all(np.isfinite(states))


def test_no_motor_lag_means_instant_rotor_thrust():
    plant = QuadrotorPlant(VEH)
    plant.step(np.array([20.0, 0.0, 0.0, 0.0]), 0.0, DT)
    np.testing.assert_allclose(plant.rotor_thrust, 5.0, rtol=1e-15)


@pytest.mark.parametrize(
    ("lag", "n"), [(0.0, 8), (0.02, 8), (0.02, PARALLEL_MIN_BATCH)], ids=["8", "8-lag", "threads"]
)
def test_batch_equals_single_plants(lag, n):
    """Vehicle i of a batch (own state and wrench, Eqs. 65-66 disturbances) equals a single
    plant with the same inputs, bit for bit, over 300 steps; from PARALLEL_MIN_BATCH
    vehicles on the batch is integrated on all threads (9 vehicles checked there)."""
    steps = 300
    veh = dataclasses.replace(VEH, motor_time_constant=lag)
    _, dist = load_world(PAPER)
    rng = np.random.default_rng(4)
    starts = rng.normal(scale=0.3, size=(n, 12))
    wrenches = HOVER + rng.normal(scale=[1.0, 0.05, 0.05, 0.01], size=(steps, n, 4))
    batch = QuadrotorPlant(veh, dist, batch=n)
    batch.reset(starts)
    hist = np.empty((steps, n, 12))
    rotors = np.empty((steps, n, 4))
    for k in range(steps):
        hist[k] = batch.step(wrenches[k], k * DT, DT)
        rotors[k] = batch.rotor_thrust
    for i in np.unique(np.linspace(0, n - 1, 9).astype(int)):
        single = QuadrotorPlant(veh, dist)
        single.reset(starts[i])
        for k in range(steps):
            np.testing.assert_array_equal(single.step(wrenches[k, i], k * DT, DT), hist[k, i])
            np.testing.assert_array_equal(single.rotor_thrust, rotors[k, i])


@pytest.mark.parametrize("lag", [0.0, 0.02], ids=["no-lag", "lag"])
def test_lanes_equal_the_per_vehicle_rk4_and_fast_spins_take_it(lag):
    """A batch of LANES + 6 vehicles (a full group and a partial one), every other one
    spinning at 60 rad/s in yaw (0.03 rad per half step, past SMALL_TURN): each vehicle equals
    ``_rk4_vehicle`` (the per-vehicle RK4, with sin/cos wherever a stage turns far) bit for
    bit, so the vectorised lanes change nothing and the fast ones were redone."""
    n, steps = LANES + 6, 50
    veh = dataclasses.replace(VEH, motor_time_constant=lag)
    _, dist = load_world(PAPER)
    rng = np.random.default_rng(9)
    starts = rng.normal(scale=0.3, size=(n, 12))
    starts[::2, 9:12] = (0.0, 0.0, 60.0)
    plant = QuadrotorPlant(veh, dist, batch=n)
    plant.reset(starts)
    ref_state, ref_rotor = plant.state.copy(), plant.rotor_thrust.copy()
    p = tuple(plant.params)
    d = SinusoidalDisturbance(dist)
    for k in range(steps):
        wrench = HOVER + rng.normal(scale=[1.0, 0.05, 0.05, 0.01], size=(n, 4))
        plant.step(wrench, k * DT, DT)
        d0, d1, d2 = (tuple(d(t)) for t in (k * DT, (k + 0.5) * DT, (k + 1) * DT))
        for i in range(n):
            _rk4_vehicle(i, ref_state, ref_rotor, wrench, d0, d1, d2, p, DT)
    assert np.abs(plant.state[::2, 11]).min() * DT / 2 > SMALL_TURN  # still spinning fast
    np.testing.assert_array_equal(plant.state, ref_state)
    np.testing.assert_array_equal(plant.rotor_thrust, ref_rotor)


def test_kinetic_energy_conserved_in_hover_thrust_coast():
    """No disturbance, no drag, zero torque, thrust m g, initial velocity (1, -0.5, 0.3) m/s:
    kinetic energy constant to 1e-6 over 10 s, position moves linearly."""
    plant = QuadrotorPlant(NO_DRAG)
    start = np.zeros(12)
    start[3:6] = [1.0, -0.5, 0.3]
    plant.reset(start)
    _, s = fly(plant, HOVER, 10.0)
    energy = 0.5 * M * (s[:, 3:6] ** 2).sum(axis=1)
    assert np.abs(energy - 0.5 * M * 1.34).max() <= 1e-6
    np.testing.assert_allclose(s[-1, :3], 10.0 * start[3:6], rtol=0, atol=1e-6)


def test_long_run_with_roll_rate_stays_finite():
    """dphi(0) = 0.1 rad/s, hover thrust, 20 s: everything finite, no torque => dphi stays 0.1
    and phi = 0.1 t (Eq. 7 has no kinematic coupling at dtheta = dpsi = 0)."""
    plant = QuadrotorPlant(VEH)
    start = np.zeros(12)
    start[9] = 0.1
    plant.reset(start)
    t, s = fly(plant, HOVER, 20.0)
    assert np.all(np.isfinite(s))
    np.testing.assert_allclose(s[:, 6], 0.1 * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(s[:, 9], 0.1, rtol=0, atol=1e-12)


def test_step_rejects_non_positive_dt():
    plant = QuadrotorPlant(VEH)
    for dt in (0.0, -1e-3, math.nan):
        with pytest.raises(ValueError, match="dt"):
            plant.step(HOVER, 0.0, dt)


def test_turned_trig_matches_extended_precision():
    """``_turned`` (angle addition, |d| <= SMALL_TURN) against sin/cos of a + d in x87 extended
    precision: within 2.3e-16 (about 2 ulp of 1) over 20000 angles; past SMALL_TURN it is
    np.sin/np.cos of the angle itself."""
    rng = np.random.default_rng(7)
    a = rng.uniform(-math.pi, math.pi, 20000)
    d = rng.uniform(-SMALL_TURN, SMALL_TURN, a.size)
    exact = a.astype(np.longdouble) + d.astype(np.longdouble)
    worst = 0.0
    for ai, di, ei in zip(a, d, exact, strict=True):
        s, c = _turned(math.sin(ai), math.cos(ai), float(ei), di)
        worst = max(worst, abs(s - float(np.sin(ei))), abs(c - float(np.cos(ei))))
    assert worst <= 2.3e-16
    angle = 0.3 + 2.0 * SMALL_TURN
    assert _turned(math.sin(0.3), math.cos(0.3), angle, 2.0 * SMALL_TURN) == (
        np.sin(angle),
        np.cos(angle),
    )


@pytest.mark.parametrize("rate", [0.5, 30.0], ids=["turned", "past-small-turn"])
def test_stage_trig_is_the_trig_of_the_stage_angles(rate):
    """The RK4 stages' sines and cosines, turned from the step's start, equal those of the stage
    state's own angles to 3e-16, for slow rates (angle addition) and fast ones (direct)."""
    rng = np.random.default_rng(8)
    for _ in range(200):
        s0 = rng.uniform(-1.5, 1.5, 12)
        k = rng.uniform(-rate, rate, 12)
        for h in (0.5 * DT, DT):
            s = s0 + h * k
            got = _stage_trig(s, _angle_trig(s0), k, h)
            np.testing.assert_allclose(got, _angle_trig(s), rtol=0, atol=3e-16)


# --------------------------------------------------------------------------- disturbances


@pytest.mark.parametrize("t", [0.0, 0.7, 3.0, 12.5, 20.0])
def test_paper_disturbance_matches_eqs_65_66(t):
    """configs/paper.yaml evaluates Eqs. 65-66 (to 1e-12; sin(x + pi/2) vs cos(x) rounding)."""
    d = SinusoidalDisturbance(load_world(PAPER)[1])(t)
    expected = [
        0.2 * math.sin(0.2 * t) + 0.1 * math.cos(0.3 * t),  # d_x, Eq. 66
        0.4 * math.cos(0.5 * t) + 0.2,  # d_y
        0.2 * math.cos(0.1 * t + math.pi / 4) + 0.1,  # d_z
        0.3 * math.sin(0.5 * t + math.pi / 3),  # n_phi, Eq. 65
        0.4 * math.cos(0.5 * t + math.pi / 6) + 0.1,  # n_theta
        0.3 * math.cos(0.5 * t + math.pi / 4) + 0.2,  # n_psi
    ]
    np.testing.assert_allclose(d, expected, rtol=0, atol=1e-12)


def test_disturbance_vectorised_over_times_and_disabled_is_zero():
    _, cfg = load_world(PAPER)
    dist = SinusoidalDisturbance(cfg)
    times = np.linspace(0.0, 20.0, 11)
    batch = dist(times)
    assert batch.shape == (11, 6)
    for i, t in enumerate(times):
        np.testing.assert_array_equal(batch[i], dist(float(t)))
    off = SinusoidalDisturbance(dataclasses.replace(cfg, enabled=False))
    np.testing.assert_array_equal(off(times), 0.0)


def constant_disturbance(position_units, attitude_units):
    return DisturbanceConfig(
        position_units=position_units,
        attitude_units=attitude_units,
        position=Vector3Disturbance(x=AxisDisturbance(offset=0.5)),
        attitude=Vector3Disturbance(x=AxisDisturbance(offset=0.01)),
    )


def test_position_disturbance_units_force_vs_acceleration():
    """d_x = 0.5 constant, no drag, 1 s of hover thrust: vx = 0.5 t (acceleration, Eq. 9) or
    0.5 t / m (force, Eq. 8); the ratio is the mass."""
    vx = {}
    for units in ("acceleration", "force"):
        plant = QuadrotorPlant(NO_DRAG, constant_disturbance(units, "torque"))
        _, s = fly(plant, HOVER, 1.0)
        vx[units] = s[-1, 3]
    assert vx["acceleration"] == pytest.approx(0.5, rel=1e-12)
    assert vx["force"] == pytest.approx(0.5 / M, rel=1e-12)
    assert vx["acceleration"] / vx["force"] == pytest.approx(M, rel=1e-12)


def test_attitude_disturbance_units_torque_vs_acceleration():
    """n_phi = 0.01 constant for 0.5 s: dphi = 0.01 t / Jx (torque, Eq. 7) or 0.01 t."""
    rate = {}
    for units in ("torque", "acceleration"):
        plant = QuadrotorPlant(VEH, constant_disturbance("acceleration", units))
        _, s = fly(plant, HOVER, 0.5)
        rate[units] = s[-1, 9]
    assert rate["torque"] == pytest.approx(0.01 * 0.5 / JX, rel=1e-6)
    assert rate["acceleration"] == pytest.approx(0.01 * 0.5, rel=1e-6)
