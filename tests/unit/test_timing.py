"""The flight loop's time and yaw from the samples (``runtime.timing``), the ESO restart after
a gap (``CascadeController.restart_observers``) and the plan's yaw branch.

Measured with the Proposed controller hovering at (0, 0, 1) m under the paper's
disturbance, samples every 2 ms, then a 0.3 s hole (the plant flies on under the last
wrench): stepped with dt = 0.3 s the position ESO's disturbance estimate reaches 4.0 m/s²
and the vehicle diverges (20 m off its point within 3.7 s); with the clock's dt and the
ESOs restarted the estimate stays within 0.47 m/s² and the excursion is 0.0093 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adrc_companion.config import load_config
from adrc_companion.control.baselines import CONTROLLERS
from adrc_companion.control.cascade import ATT_ESO, COLUMN, POS_ESO, CascadeController
from adrc_companion.frames import nearest_branch
from adrc_companion.runtime.timing import SampleClock, YawUnwrapper
from adrc_companion.trajectories import FlightPlan, Hover
from sitl_mock.plant import QuadrotorPlant


def test_dt_is_the_difference_of_timestamps_clamped_below():
    clock = SampleClock(0.002, gap_s=0.05, min_dt_s=1e-4)
    assert clock.tick(1_000_000).dt == pytest.approx(0.002)  # the first: nominal
    assert clock.tick(1_003_000).dt == pytest.approx(0.003)
    assert clock.tick(1_003_050).dt == pytest.approx(1e-4)  # 50 µs: clamped up
    assert clock.tick(1_003_050) is None  # a repeat is never stepped
    assert clock.tick(1_002_000) is None  # nor one older than the last
    assert clock.tick(1_005_050).dt == pytest.approx(0.002)


def test_a_gap_steps_with_the_measured_period_and_is_counted():
    clock = SampleClock(0.002, gap_s=0.05)
    t = 0
    for k in range(40):  # PX4's EKF rate, whatever was asked: 8 ms, now and then 4 or 12
        t += (8_000, 4_000, 12_000, 8_000)[k % 4]
        clock.tick(t)
    assert clock.period_s == pytest.approx(0.008)
    tick = clock.tick(t + 300_000)
    assert tick.gap == pytest.approx(0.3) and tick.dt == pytest.approx(0.008)
    assert clock.gaps == 1 and clock.period_s == pytest.approx(0.008)  # the gap is left out
    assert clock.tick(t + 308_000).gap == 0.0


def test_clock_rejects_inconsistent_bounds():
    with pytest.raises(ValueError, match="gap_s"):
        SampleClock(0.1, gap_s=0.05)


def test_yaw_unwraps_across_pi_both_ways():
    unwrap = YawUnwrapper()
    wrapped = [math.remainder(y, math.tau) for y in np.linspace(2.9, 9.9, 50)]
    assert np.allclose([unwrap(y) for y in wrapped], np.linspace(2.9, 9.9, 50))
    back = [unwrap(math.remainder(y, math.tau)) for y in np.linspace(9.9, -4.0, 60)]
    assert np.allclose(back, np.linspace(9.9, -4.0, 60))
    assert nearest_branch(-3.0, 3.1) == pytest.approx(-3.0 + math.tau)


def test_plan_yaw_is_on_the_vehicles_branch():
    """A vehicle at yaw 2 pi + 3.0 (unwrapped) and a reference of -3.0: the plan turns by
    0.28 rad, not 6.0, and stays on that branch after the take-off."""
    start = np.array([0.0, 0.0, 0.0, math.tau + 3.0])
    plan = FlightPlan(Hover((0.0, 0.0, 1.0), -3.0), start, takeoff_s=2.0)
    takeoff_end, _ = plan(2.0 - 1e-9)
    track, _ = plan(3.0)
    assert takeoff_end[3] == pytest.approx(track[3], abs=1e-6)
    assert track[3] == pytest.approx(2 * math.tau - 3.0)


def test_plan_origin_shifts_positions_not_yaw():
    origin = np.array([4.0, -2.0, 0.3])
    plan = FlightPlan(
        Hover((0.0, 0.0, 1.0), 0.5), np.array([4.0, -2.0, 0.3, 0.0]), 2.0, None, origin
    )
    ref, _ = plan(5.0)
    assert np.allclose(ref, [4.0, -2.0, 1.3, 0.5])


def test_restart_observers_sets_z1_z2_and_keeps_the_disturbance():
    ctrl = CascadeController(CONTROLLERS["Proposed"](load_config()))
    state = np.zeros(12)
    state[2] = 1.0
    ref = np.array([0.0, 0.0, 1.0, 0.0])
    ctrl.reset(state, ref)
    for _ in range(50):
        ctrl.step(ref, state + 0.01, 0.002)
    before = ctrl.state.copy()
    measured = np.arange(12, dtype=float) * 0.1
    ctrl.restart_observers(measured)
    after = ctrl.state
    for base, first in ((POS_ESO, 0), (ATT_ESO, 6)):
        assert np.allclose(after[base : base + 12 : 4], measured[first : first + 3])
        assert np.allclose(after[base + 1 : base + 12 : 4], measured[first + 3 : first + 6])
        assert np.array_equal(after[base + 2 : base + 12 : 4], before[base + 2 : base + 12 : 4])
    untouched = np.ones(len(before), dtype=bool)
    for base in (POS_ESO, ATT_ESO):
        untouched[base : base + 12 : 4] = untouched[base + 1 : base + 12 : 4] = False
    assert np.array_equal(after[untouched], before[untouched])


def _hover_through_a_gap(restart: bool) -> tuple[float, float]:
    """Largest |position-ESO disturbance estimate| (m/s²) and position excursion (m) after
    a 0.3 s hole in 2 ms samples, with the loop's handling (restart) or the raw dt."""
    cfg = load_config()
    ctrl = CascadeController(CONTROLLERS["Proposed"](cfg))
    plant = QuadrotorPlant(cfg.vehicle, cfg.disturbance)
    plant.state[2] = 1.0
    ref = np.array([0.0, 0.0, 1.0, 0.0])
    ctrl.reset(plant.state, ref)
    clock = SampleClock(0.002, gap_s=0.05)
    t_us, wrench = 0, np.zeros(4)
    dist, excursion = 0.0, 0.0
    for k in range(3000):
        hole = 1000 <= k < 1150  # 150 samples (0.3 s) lost; the plant flies on
        if not hole:
            tick = clock.tick(t_us)
            dt = tick.dt if restart else (tick.gap or tick.dt)
            if restart and tick.gap:
                ctrl.restart_observers(plant.state)
            wrench = np.array(ctrl.step(ref, plant.state, dt))
            if k > 1000:
                cols = [COLUMN[f"eso_dist_{a}"] for a in "xyz"]
                dist = max(dist, float(np.max(np.abs(ctrl.internals[cols]))))
                excursion = max(excursion, float(np.linalg.norm(plant.state[:3] - ref[:3])))
        plant.step(wrench, t_us * 1e-6, 0.002)
        t_us += 2000
    return dist, excursion


@pytest.mark.slow
def test_a_telemetry_gap_does_not_throw_the_observer():
    raw_dist, raw_exc = _hover_through_a_gap(restart=False)
    dist, exc = _hover_through_a_gap(restart=True)
    assert raw_dist > 2.0 and raw_exc > 1.0  # the defect, as found in review
    assert dist < 1.0 and exc < 0.03
