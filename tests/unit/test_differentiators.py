"""Tracking differentiators: ISTD (Eq. 22), Han's TD (Eq. 60), sigmoid TD (Eq. 61).

All runs use explicit Euler at dt = 1 ms with the Section 4.1/4.2 defaults (R = 30).
The bounds below were measured first and are stated with a margin of 2x or more:

=============  ====================================  ==========  ==========
TD             quantity                              measured    asserted
=============  ====================================  ==========  ==========
ISTD           unit step, max |x1 - 1| on [1, 5] s   1.9e-3      1e-2
ISTD           unit step, max |x1 - 1| on [2, 5] s   1.0e-3      2e-3
Han            unit step, max |x1 - 1| on [1, 5] s   8.0e-5      1e-3
Sigmoid        unit step, max |x1 - 1| on [1, 5] s   5.7e-6      1e-4
ISTD, Sigmoid  ramp, max |x2 - a| on [3, 10] s       1.1e-12     1e-9
Han            ramp, max |x2 - a| on [3, 10] s       0.04        0.05
Han            ramp, |mean(x2) - a| on [5, 10] s     2e-15       1e-3
=============  ====================================  ==========  ==========
"""

from __future__ import annotations

import numpy as np
import pytest

from adrc_companion.control.differentiators import HanTD, ImprovedSigmoidTD, SigmoidTD

DT = 1e-3
TDS = [ImprovedSigmoidTD, HanTD, SigmoidTD]
IDS = ["istd", "han", "sigmoid"]


def run(td, signal: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Feed ``signal[k]`` at step k; return x1, x2 and dx2/dt after each step."""
    x1, x2, acc = (np.empty((len(signal), *td.shape)) for _ in range(3))
    for k, v in enumerate(signal):
        x1[k] = td.step(v, DT)
        x2[k] = td.rate
        acc[k] = td.acceleration
    return x1, x2, acc


def times(duration: float) -> np.ndarray:
    """Time at the end of each step: t_k = (k + 1) dt."""
    return DT * np.arange(1, round(duration / DT) + 1)


@pytest.mark.parametrize(
    ("cls", "bound_1s", "bound_2s"),
    [(ImprovedSigmoidTD, 1e-2, 2e-3), (HanTD, 1e-3, 1e-3), (SigmoidTD, 1e-4, 1e-4)],
    ids=IDS,
)
def test_unit_step_x1_converges(cls, bound_1s, bound_2s):
    """Unit step from rest: |x1 - 1| <= bound_1s for t in [1, 5] s, <= bound_2s on [2, 5] s."""
    t = times(5.0)
    x1, x2, _ = run(cls(), np.ones_like(t))
    assert np.abs(x1[t >= 1.0] - 1.0).max() <= bound_1s
    assert np.abs(x1[t >= 2.0] - 1.0).max() <= bound_2s
    assert np.all(np.isfinite(x2))


def test_istd_unit_step_has_no_overshoot():
    """The ISTD (gamma = 10) approaches a unit step from below: max x1 <= 1 over 5 s."""
    t = times(5.0)
    x1, _, _ = run(ImprovedSigmoidTD(), np.ones_like(t))
    assert x1.max() <= 1.0
    assert x1[-1] > 0.999


@pytest.mark.parametrize("a", [0.5, -2.0])
@pytest.mark.parametrize(("cls", "bound"), [(ImprovedSigmoidTD, 1e-9), (SigmoidTD, 1e-9)])
def test_ramp_rate_converges_to_slope_smooth_tds(cls, bound, a):
    """Ramp v = a t: |x2 - a| <= 1e-9 for t in [3, 10] s (measured 1.1e-12)."""
    t = times(10.0)
    _, x2, _ = run(cls(), a * t)
    assert np.abs(x2[t >= 3.0] - a).max() <= bound


@pytest.mark.parametrize("a", [0.5, -2.0])
def test_ramp_rate_han_chatters_around_slope(a):
    """Han's bang-bang TD: |x2 - a| <= 0.05 on [3, 10] s (chatter ~ R dt), mean within 1e-3."""
    t = times(10.0)
    _, x2, _ = run(HanTD(), a * t)
    assert np.abs(x2[t >= 3.0] - a).max() <= 0.05
    assert abs(x2[t >= 5.0].mean() - a) <= 1e-3


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_acceleration_is_finite_difference_of_rate(cls):
    """acceleration == (x2[k] - x2[k-1]) / dt (explicit Euler), to 1e-9 relative."""
    t = times(3.0)
    signal = np.where(t > 0.5, 1.0, 0.0) + 0.3 * np.sin(2.0 * t)
    td = cls()
    td.reset(0.2, -0.1)
    _, x2, acc = run(td, signal)
    x2 = np.concatenate([[-0.1], x2])
    fd = np.diff(x2) / DT
    np.testing.assert_allclose(acc, fd, rtol=1e-9, atol=1e-9)


def test_han_first_step_is_explicit_euler_of_eq60():
    """From x = (0, 0) towards v = 1: acc = -R sign(-1) = R, then x1 = 0, x2 = R dt."""
    td = HanTD(R=30.0)
    td.reset()
    assert td.step(1.0, DT) == 0.0
    assert td.rate == pytest.approx(30.0 * DT, rel=1e-15)
    assert td.acceleration == 30.0


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_reset_sets_state(cls):
    td = cls()
    run(td, np.linspace(0.0, 2.0, 50))
    td.reset(1.25, -0.5)
    assert td.value == 1.25
    assert td.rate == -0.5
    assert td.acceleration == 0.0


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_reset_holds_equilibrium_on_constant_input(cls):
    """reset(v, 0) with constant input v is an equilibrium: x1 stays v exactly for 1 s."""
    td = cls()
    td.reset(0.75, 0.0)
    x1, x2, _ = run(td, np.full(1000, 0.75))
    np.testing.assert_array_equal(x1, 0.75)
    np.testing.assert_array_equal(x2, 0.0)


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_reset_with_arrays_per_channel(cls):
    td = cls(shape=(3,))
    td.reset(np.array([1.0, 2.0, 3.0]), np.array([-1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(td.value, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(td.rate, [-1.0, 0.0, 1.0])
    td.reset(0.5)  # scalars broadcast
    np.testing.assert_array_equal(td.value, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(td.rate, [0.0, 0.0, 0.0])


def batch_signals(n: int, steps: int) -> np.ndarray:
    """(steps, n): per-channel sine + step with different amplitude, frequency and timing."""
    rng = np.random.default_rng(7)
    amp, freq, jump, t_jump = (
        rng.uniform(lo, hi, n) for lo, hi in [(0, 2), (0.5, 8), (-1, 1), (0, 0.4)]
    )
    t = times(steps * DT)[:, None]
    return amp * np.sin(freq * t) + jump * (t > t_jump)


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_batch_of_64_equals_64_single_tds_exactly(cls):
    """Channel j of a shape=(64,) TD equals an independent shape=() TD on signal j, bit for bit."""
    n, steps = 64, 500
    signals = batch_signals(n, steps)
    rng = np.random.default_rng(3)
    x0, r0 = rng.normal(size=n), rng.normal(size=n)
    batch = cls(shape=(n,))
    batch.reset(x0, r0)
    bx1, bx2, bacc = run(batch, signals)
    for j in range(n):
        single = cls()
        single.reset(x0[j], r0[j])
        sx1, sx2, sacc = run(single, signals[:, j])
        np.testing.assert_array_equal(bx1[:, j], sx1)
        np.testing.assert_array_equal(bx2[:, j], sx2)
        np.testing.assert_array_equal(bacc[:, j], sacc)


@pytest.mark.parametrize("cls", TDS, ids=IDS)
def test_shape_1_equals_shape_scalar(cls):
    signal = batch_signals(1, 1000)[:, 0]
    one, scalar = cls(shape=(1,)), cls()
    for v in signal:
        a = one.step(np.array([v]), DT)
        b = scalar.step(v, DT)
        assert isinstance(b, float)
        assert a.shape == (1,)
        assert a[0] == b
        assert one.rate[0] == scalar.rate
        assert one.acceleration[0] == scalar.acceleration


def test_two_dimensional_shape_equals_flat_batch():
    signals = batch_signals(12, 300)
    flat, grid = ImprovedSigmoidTD(shape=(12,)), ImprovedSigmoidTD(shape=(3, 4))
    for v in signals:
        np.testing.assert_array_equal(
            grid.step(v.reshape(3, 4), DT), flat.step(v, DT).reshape(3, 4)
        )
    assert grid.rate.shape == (3, 4)


def test_istd_terminal_attractor_beats_sigmoid_near_zero():
    """Step of 1e-3: after 1 s the sigmoid-form ISTD still misses by > 3e-4 (measured 6.7e-4),
    the terminal form by < 1e-9 (measured 3e-14): the sigmoid form is no terminal attractor."""
    step = 1e-3
    signal = np.full(1000, step)
    residual = {}
    for attractor in ("sigmoid", "terminal"):
        x1, _, _ = run(ImprovedSigmoidTD(attractor=attractor), signal)
        residual[attractor] = abs(x1[-1] - step)
    assert residual["sigmoid"] > 3e-4
    assert residual["terminal"] < 1e-9
    assert residual["sigmoid"] > 1e4 * residual["terminal"]


def test_istd_unknown_attractor_is_rejected():
    with pytest.raises(ValueError):
        ImprovedSigmoidTD(attractor="linear")
