"""The whole cascade (Figure 2) against the simulated quadrotor.

Hover scenario: vehicle at rest at (0, 0, 1) m, reference (0, 0, 1) m with psi_d = 0,
dt = 1 ms, configs/paper.yaml. Measured for ADRC, disturbance disabled:
started on the point, the position never moves (max deviation 0.0, asserted <= 1e-9);
started with velocity (0.2, -0.2, 0.1) m/s, max deviation 0.049 m over 5 s (asserted
<= 0.1 m) and 5.7e-3 m after 3 s (asserted <= 1.5e-2 m). Nothing here asserts the
Proposed controller's tracking quality (it is being tuned).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from adrc_companion.config import load_config
from adrc_companion.control.baselines import CONTROLLERS
from adrc_companion.control.cascade import (
    ATT_TD,
    COLUMN,
    INTERNALS,
    N_INTERNALS,
    PARALLEL_MIN_BATCH,
    POS_ESO,
    CascadeController,
    external_vertical,
)
from adrc_companion.control.differentiators import TD_ISTD, td_tail_reach
from adrc_companion.control.lane_math import TANH_RATIONAL_MAX
from sitl_mock.plant import QuadrotorPlant

DT = 1e-3
CFG = load_config()
REF = np.array([0.0, 0.0, 1.0, 0.0])
START = np.zeros(12)
START[2] = 1.0


def fly(name, steps, batch=None, disturbance=CFG.disturbance, start=START, ref=REF):
    """Closed loop for ``steps``; returns the wrenches (steps, [N,] 4), states and controller."""
    ctrl = CascadeController(CONTROLLERS[name](CFG), batch=batch)
    plant = QuadrotorPlant(CFG.vehicle, disturbance, batch=batch)
    plant.reset(start)
    ctrl.reset(plant.state, ref)
    shape = (4,) if batch is None else (batch, 4)
    wrenches = np.empty((steps, *shape))
    states = np.empty((steps, *plant.state.shape))
    for k in range(steps):
        wrenches[k] = ctrl.step(ref, plant.state, DT)
        states[k] = plant.step(wrenches[k], k * DT, DT)
    return wrenches, states, ctrl


@pytest.mark.parametrize("name", ["Proposed", "ADRC"])
def test_batch_of_64_identical_vehicles_equals_one_vehicle(name):
    """200 steps of hover under the Eqs. 65-66 disturbances: every vehicle of a batch of 64
    gets exactly (bit for bit) the wrench of the single-vehicle controller."""
    single, single_states, one = fly(name, 200)
    batch, batch_states, many = fly(name, 200, batch=64)
    assert np.abs(single[:, 1:]).max() > 0.0  # the disturbance makes the loop work
    for i in range(64):
        np.testing.assert_array_equal(batch[:, i], single)
        np.testing.assert_array_equal(batch_states[:, i], single_states)
    np.testing.assert_array_equal(many.internals, np.broadcast_to(one.internals, (64, N_INTERNALS)))
    np.testing.assert_array_equal(many.state[5], one.state)


def test_a_batch_on_all_threads_keeps_each_vehicle_its_own():
    """From PARALLEL_MIN_BATCH vehicles on the kernel shares them out among the threads:
    vehicles started apart each get exactly the trajectory a single controller gives."""
    n, steps = PARALLEL_MIN_BATCH, 150
    rng = np.random.default_rng(7)
    starts = np.tile(START, (n, 1))
    starts[:, :3] += rng.normal(scale=0.2, size=(n, 3))
    ctrl = CascadeController(CONTROLLERS["Proposed"](CFG), batch=n)
    plant = QuadrotorPlant(CFG.vehicle, CFG.disturbance, batch=n)
    plant.reset(starts)
    ctrl.reset(plant.state, REF)
    states = np.empty((steps, n, 12))
    for k in range(steps):
        states[k] = plant.step(ctrl.step(REF, plant.state, DT), k * DT, DT)
    for i in np.linspace(0, n - 1, 9).astype(int):
        _, single, _ = fly("Proposed", steps, start=starts[i])
        np.testing.assert_array_equal(states[:, i], single)


def _reaches(ctrl, before, meas):
    """What decides a block's path this step, for one vehicle: the largest ``tanh`` argument
    of its attitude TDs and the largest position-ESO error (state before the step)."""
    att = ctrl.spec.td[1]
    cmd = ctrl.internals[[COLUMN[f"cmd_{a}"] for a in ("phi", "theta", "psi")]]
    td = max(
        td_tail_reach(TD_ISTD, att, before[ATT_TD + 2 * j], before[ATT_TD + 2 * j + 1], cmd[j])
        for j in range(3)
    )
    eso = max(abs(before[POS_ESO + 4 * j] - meas[j]) for j in range(3))
    return td, eso


def test_a_block_of_steady_and_far_vehicles_gives_each_its_own_trajectory():
    """A block computes the TDs' ``tanh`` tails and the VGFESOs' powers outside their zone
    only when one of its vehicles needs them; each vehicle's result is still its own, bit
    for bit. Half a block hovers on the point and half starts 1 m off: the far ones need
    the tails, while a near one alone (a block of one) takes the short path."""
    n, steps = 64, 300
    starts = np.tile(START, (n, 1))
    starts[n // 2 :, 0] += 1.0
    _, states, _ = fly("Proposed", steps, batch=n, start=starts)
    zone = CFG.observers.vgfeso.linear_zone
    for i, far in ((0, False), (n - 1, True)):
        ctrl = CascadeController(CONTROLLERS["Proposed"](CFG))
        plant = QuadrotorPlant(CFG.vehicle, CFG.disturbance)
        plant.reset(starts[i])
        ctrl.reset(plant.state, REF)
        td_reach, eso_reach = [], []
        for k in range(steps):
            before, meas = ctrl.state.copy(), plant.state.copy()
            wrench = ctrl.step(REF, meas, DT)
            td, eso = _reaches(ctrl, before, meas)
            td_reach.append(td)
            eso_reach.append(eso)
            np.testing.assert_array_equal(plant.step(wrench, k * DT, DT), states[k, i])
        if far:
            assert max(td_reach) > TANH_RATIONAL_MAX
        else:
            assert max(td_reach) <= TANH_RATIONAL_MAX and min(eso_reach) < zone


@pytest.mark.parametrize("name", ["Proposed", "ADRC"])
def test_internals_have_one_column_per_name(name):
    assert N_INTERNALS == len(INTERNALS) == len(set(INTERNALS))
    _, _, one = fly(name, 3)
    assert one.internals.shape == (len(INTERNALS),)
    _, _, many = fly(name, 3, batch=5)
    assert many.internals.shape == (5, len(INTERNALS))


@pytest.mark.parametrize("name", ["Proposed", "ADRC"])
def test_internals_on_an_undisturbed_hover(name):
    """On the point, no disturbance: references are the hover point, V = (0, 0, g), level
    attitude command, no saturation, the VGFESO gain at L0 = 50 (LESO: 0)."""
    nodist = dataclasses.replace(CFG.disturbance, enabled=False)
    wrenches, _, ctrl = fly(name, 50, disturbance=nodist)
    col = ctrl.internals
    np.testing.assert_array_equal(col[[COLUMN[f"pos_ref_{a}"] for a in "xyz"]], REF[:3])
    np.testing.assert_array_equal(
        col[[COLUMN[f"v_{a}"] for a in "xyz"]], [0.0, 0.0, CFG.nominal.gravity]
    )
    np.testing.assert_array_equal(
        col[[COLUMN[c] for c in ("cmd_phi", "cmd_theta", "cmd_psi")]], 0.0
    )
    np.testing.assert_array_equal(
        col[[COLUMN[c] for c in ("sat_tilt", "sat_thrust", "sat_torque")]], 0.0
    )
    gain = 50.0 if name == "Proposed" else 0.0
    np.testing.assert_array_equal(col[[COLUMN[f"eso_gain_{a}"] for a in "xyz"]], gain)
    np.testing.assert_array_equal(
        wrenches, np.broadcast_to([CFG.vehicle.mass * CFG.vehicle.gravity, 0, 0, 0], wrenches.shape)
    )


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan")])
def test_step_rejects_non_positive_dt(dt):
    ctrl = CascadeController(CONTROLLERS["ADRC"](CFG))
    ctrl.reset(START, REF)
    with pytest.raises(ValueError, match="dt"):
        ctrl.step(REF, START, dt)


def test_spec_with_wrong_parameter_shape_is_rejected():
    spec = CONTROLLERS["ADRC"](CFG)
    with pytest.raises(ValueError, match="td"):
        CascadeController(dataclasses.replace(spec, td=np.zeros((2, 5))))


def test_adrc_holds_hover_exactly_on_the_point():
    """ADRC, disturbance disabled, started at rest on (0, 0, 1): |p - p_d| <= 1e-9 for 5 s."""
    nodist = dataclasses.replace(CFG.disturbance, enabled=False)
    _, states, _ = fly("ADRC", 5000, disturbance=nodist)
    assert np.abs(states[:, :3] - REF[:3]).max() <= 1e-9
    assert np.abs(states[:, 6:9]).max() <= 1e-9


def test_adrc_recovers_hover_after_a_velocity_kick():
    """ADRC, disturbance disabled, start on the point with v = (0.2, -0.2, 0.1) m/s:
    max |p - p_d| <= 0.1 m over 5 s (measured 0.049) and <= 1.5e-2 m after 3 s (5.7e-3)."""
    nodist = dataclasses.replace(CFG.disturbance, enabled=False)
    start = START.copy()
    start[3:6] = [0.2, -0.2, 0.1]
    _, states, _ = fly("ADRC", 5000, disturbance=nodist, start=start)
    err = np.abs(states[:, :3] - REF[:3])
    assert np.all(np.isfinite(states))
    assert err.max() <= 0.1
    assert err[3000:].max() <= 1.5e-2
    assert err[:500].max() > 5e-3  # the kick did move it


@pytest.mark.parametrize("name", ["Proposed", "ADRC"])
def test_external_vertical_keeps_thrust_and_tilt_when_the_thrust_is_not_applied(name):
    """ArduCopter's climb-rate thrust: the cascade's thrust is never applied, the height is
    the autopilot's. A vehicle hanging still 0.1 m below the reference for 2 s: plain, the z
    loop winds the thrust to a limit; with ``external_vertical`` V = (0, 0, g), u_T = m g and
    the attitude command stays level (all exactly)."""
    state = START.copy()
    state[2] = REF[2] - 0.1
    m_g = CFG.nominal.mass * CFG.nominal.gravity
    lim = CFG.controllers.limits
    for spec, wound in (
        (CONTROLLERS[name](CFG), True),
        (external_vertical(CONTROLLERS[name](CFG)), False),
    ):
        ctrl = CascadeController(spec)
        ctrl.reset(state, REF)
        for _ in range(2000):
            u_t = ctrl.step(REF, state, DT)[0]
        col = ctrl.internals
        if wound:
            assert u_t in (lim.thrust_min, lim.thrust_max)
            continue
        assert u_t == pytest.approx(m_g, rel=1e-12)
        np.testing.assert_allclose(
            col[[COLUMN[f"v_{a}"] for a in "xyz"]], [0.0, 0.0, CFG.nominal.gravity], atol=1e-12
        )
        np.testing.assert_allclose(
            col[[COLUMN[c] for c in ("cmd_phi", "cmd_theta")]], 0.0, atol=1e-12
        )
