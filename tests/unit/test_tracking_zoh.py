"""Offline tracking at a control rate: the controller every ``control_period``, its wrench
held over the plant steps in between (what ``sitl-mock --lockstep --period P`` does).

Measured on configs/paper.yaml, the helix for 20 s, Proposed: at 2 ms the position IAE is
within +6.4 % of the 1 ms run (x +6.3 %, y +6.1 %, z +1.4 %; asserted 10 %), but the
attitude IAE is 2.8 to 10.8 times the 1 ms one (phi +184 %, theta +983 %, psi +184 %) and
the sum +61 % (asserted < 2x): at 2 ms the torques sit on their limits in 44 % of the
steps (7 % at 1 ms). ADRC: sum +52 % at 2 ms. A controller handed the wrong dt (1 ms or
4 ms while holding 2 ms) multiplies the IAE sum by more than 60.

Proposed is sensitive to rounding: float32 controls change its 20 s IAE sum by 5 % at
1 ms (-4 % at 2 ms) and its positions by up to 5.8 mm (15 mm); ADRC's do not move (< 1e-9 m).
The 2 s runs below stay within 1e-4 of each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from adrc_companion.config import load_config
from adrc_companion.control.baselines import CONTROLLERS
from adrc_companion.control.cascade import COLUMN, CascadeController
from adrc_companion.experiments.tracking import (
    AXES,
    initial_state,
    simulate_tracking,
    tracking_error,
)
from adrc_companion.trajectories import helix
from sitl_mock.plant import QuadrotorPlant

CFG = load_config()
DT = CFG.experiments.tracking.dt
YAW = CFG.experiments.tracking.yaw
FIELDS = ("t", "state", "wrench", "internals", "reference", "error")


def reference_loop(name: str, steps: int):
    """The loop as it was before control periods: controller and plant share dt."""
    ctrl = CascadeController(CONTROLLERS[name](CFG))
    plant = QuadrotorPlant(CFG.vehicle, CFG.disturbance)
    plant.reset(initial_state(CFG))
    times = DT * np.arange(steps + 1)
    refs, rates = helix(times, YAW)
    ctrl.reset(plant.state, refs[0], rates[0])
    state, wrench = np.empty((steps, 12)), np.empty((steps, 4))
    internals = np.empty((steps, len(COLUMN)))
    for k in range(steps):
        wrench[k] = ctrl.step(refs[k], plant.state, DT)
        internals[k] = ctrl.internals
        state[k] = plant.step(wrench[k], times[k], DT)
    error = tracking_error(CFG, state, internals, refs[1:])
    return times[1:], state, wrench, internals, refs[1:], error


def assert_runs_equal(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.iae == b.iae


@pytest.mark.parametrize("name", ["Proposed", "ADRC"])
def test_control_period_equal_to_the_plant_step_is_the_shared_step_loop(name):
    """Bit for bit: no argument, control_period = dt, and the loop before this option."""
    default = simulate_tracking(CFG, name, duration=2.0)
    assert_runs_equal(default, simulate_tracking(CFG, name, duration=2.0, control_period=DT))
    for field, expected in zip(FIELDS, reference_loop(name, 2000), strict=True):
        np.testing.assert_array_equal(getattr(default, field), expected, err_msg=field)
    assert default.iae["sum"] == pytest.approx(default.error.sum() * DT, rel=1e-12)


def test_two_ms_holds_each_wrench_for_two_plant_steps():
    """The filter is called once per control step with the controller's wrench, and the plant
    gets that wrench for exactly two 1 ms steps (replayed by hand: bit for bit)."""
    calls = []

    def record(w):
        calls.append(w.copy())
        return w

    run = simulate_tracking(
        CFG, "Proposed", duration=1.0, control_period=0.002, wrench_filter=record
    )
    assert len(calls) == len(run.t) == 500
    np.testing.assert_array_equal(np.array(calls), run.wrench)
    np.testing.assert_allclose(run.t, 0.002 * np.arange(1, 501), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run.reference, helix(run.t, YAW)[0])
    plant = QuadrotorPlant(CFG.vehicle, CFG.disturbance)
    plant.reset(initial_state(CFG))
    for k, w in enumerate(calls):
        plant.step(w, DT * (2 * k), DT)
        np.testing.assert_array_equal(run.state[k], plant.step(w, DT * (2 * k + 1), DT))
    # An identity filter changes nothing.
    assert_runs_equal(run, simulate_tracking(CFG, "Proposed", duration=1.0, control_period=0.002))


def test_wrench_filter_output_is_what_the_plant_gets():
    """A float32 round trip of normalised controls (as the mock receives them) is held; it
    moves the IAE by less than 1e-4 relative."""
    full_scale = np.array([32.373, 2.0, 2.0, 0.5])

    def to_wire_and_back(w):
        return np.float32(w / full_scale).astype(float) * full_scale

    plain = simulate_tracking(CFG, "Proposed", duration=2.0, control_period=0.002)
    quantised = simulate_tracking(
        CFG, "Proposed", duration=2.0, control_period=0.002, wrench_filter=to_wire_and_back
    )
    np.testing.assert_array_equal(quantised.wrench, to_wire_and_back(quantised.wrench))
    assert not np.array_equal(quantised.wrench, plain.wrench)
    assert quantised.iae["sum"] == pytest.approx(plain.iae["sum"], rel=1e-4)


def test_state_filter_sees_the_true_state_at_each_control_instant():
    """Called at the reset and once per control step with the plant state there; the
    controller gets its output, the run keeps the true state."""
    seen = []

    def record(s):
        seen.append(s.copy())
        return s

    run = simulate_tracking(CFG, "ADRC", duration=0.5, control_period=0.004, state_filter=record)
    assert len(seen) == len(run.t) + 1 == 126
    np.testing.assert_array_equal(seen[0], initial_state(CFG))  # the reset
    np.testing.assert_array_equal(seen[1], initial_state(CFG))  # step 0
    np.testing.assert_array_equal(np.array(seen[2:]), run.state[:-1])
    assert_runs_equal(run, simulate_tracking(CFG, "ADRC", duration=0.5, control_period=0.004))
    float32 = simulate_tracking(
        CFG,
        "ADRC",
        duration=0.5,
        control_period=0.004,
        state_filter=lambda s: s.astype(np.float32).astype(float),
    )
    assert not np.array_equal(float32.wrench, run.wrench)
    np.testing.assert_allclose(float32.state, run.state, atol=1e-6)


def test_two_ms_iae_against_one_ms():
    """Measured bounds (module docstring): position within 10 %, sum below twice."""
    one = simulate_tracking(CFG, "Proposed")
    two = simulate_tracking(CFG, "Proposed", control_period=0.002)
    assert len(two.t) == len(one.t) // 2
    for axis in ("x", "y", "z"):
        assert two.iae[axis] == pytest.approx(one.iae[axis], rel=0.10), axis
    assert one.iae["sum"] < two.iae["sum"] < 2.0 * one.iae["sum"]
    assert two.iae["sum"] == pytest.approx(two.error.sum() * 0.002, rel=1e-12)


@pytest.mark.parametrize("period", [0.0015, 0.0005, 0.0, -0.002])
def test_a_period_that_is_not_a_multiple_of_the_plant_step_is_refused(period):
    with pytest.raises(ValueError, match="multiple of the plant step"):
        simulate_tracking(CFG, "Proposed", duration=0.1, control_period=period)


def test_a_trajectory_callable_replaces_the_helix():
    """Hover at (0.2, -0.1, 1.0) m, yaw 0.3 rad: the run starts on it and stays near it."""
    point = np.array([0.2, -0.1, 1.0, 0.3])

    def hover(t):
        return point, np.zeros(4)

    run = simulate_tracking(CFG, "Proposed", duration=2.0, control_period=0.004, trajectory=hover)
    np.testing.assert_array_equal(initial_state(CFG, hover)[[0, 1, 2, 8]], point)
    np.testing.assert_array_equal(run.reference, np.broadcast_to(point, (500, 4)))
    assert np.abs(run.state[:, :3] - point[:3]).max() < 0.1
    assert set(run.iae) == {*AXES, "sum"}


def test_the_helix_as_a_callable_matches_the_default():
    run = simulate_tracking(CFG, "ADRC", duration=1.0, trajectory=lambda t: helix(t, YAW))
    default = simulate_tracking(CFG, "ADRC", duration=1.0)
    for name in FIELDS:
        np.testing.assert_allclose(getattr(run, name), getattr(default, name), atol=1e-9)
