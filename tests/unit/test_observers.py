"""Extended state observers: LESO (Eq. 62), FTESO (Eq. 63), FXESO (Eq. 64), VGFESO (Eqs. 29-30).

Scenario: the true channel is ``y'' = bu + d`` with the prescribed trajectory
``y = 0.3 (1 - cos t)`` (so y(0) = y'(0) = 0, Section 4.3 starts the observers
at zero), the known input ``bu = y'' - d`` and two disturbances observed side by
side as channels of one shape-(2,) observer: channel 0 ``d = 0.5`` (constant),
channel 1 ``d = 0.5 sin t + 0.2``. dt = 1 ms, Table 1 gains.

Measured maxima of |z1 - y|, |z2 - y'|, |z3 - d| on the window after settling,
and the bounds asserted (about 2x the measurement):

===========  ======  =====  ===============================  =====================
observer     window  d      measured (e1, e2, e3)            asserted (e1, e2, e3)
===========  ======  =====  ===============================  =====================
LESO         t >= 5  const  5.2e-4, 2.1e-3, 5.7e-3           2e-3, 1e-2, 2e-2
LESO         t >= 5  sin    1.0e-2, 5.2e-2, 0.20             2e-2, 0.1, 0.3
LESO w0=20   t >= 5  const  3.7e-8, 1.5e-4, 3.0e-4           1e-6, 5e-4, 1e-3
LESO w0=20   t >= 5  sin    6.2e-5, 3.6e-3, 7.5e-2           2e-4, 1e-2, 0.15
FTESO        t >= 5  const  6.1e-7, 2.7e-4, 6.4e-3           1e-5, 1e-3, 2e-2
FTESO        t >= 5  sin    1.0e-5, 1.5e-3, 7.0e-3           5e-5, 5e-3, 2e-2
FXESO        t >= 5  const  4.1e-4, 1.4e-2, 0.27             1e-3, 3e-2, 0.4
FXESO        t >= 5  sin    4.6e-4, 1.5e-2, 0.29             1e-3, 3e-2, 0.4
VGFESO L0=50 t >= 5  const  3.3e-6, 3.8e-3, 0.14             2e-5, 1e-2, 0.25
VGFESO L0=50 t >= 5  sin    4.0e-6, 3.9e-3, 0.15             2e-5, 1e-2, 0.25
  zone 1e-4  t >= 5  const  3.2e-7, 1.8e-4, 1.9e-3           1e-6, 5e-4, 5e-3
  zone 1e-4  t >= 5  sin    6.3e-6, 1.6e-3, 6.7e-3           2e-5, 5e-3, 1.5e-2
VGFESO dflt  t >= 15 const  2.7e-5, 4.8e-3, 8.3e-2           1e-4, 2e-2, 0.2
VGFESO dflt  t >= 15 sin    5.2e-5, 7.2e-3, 7.5e-2           1e-4, 2e-2, 0.2
===========  ======  =====  ===============================  =====================

The FXESO's residual is a limit cycle, not a discretisation error: the
``gamma sign(e)`` term of Eq. 64 acts on e1 through three integrators (a relay
of relative degree 3), and the amplitude stays ~0.25 at dt = 0.1 ms. The
VGFESO's residual is chatter of the exponent ``2 lambda1 - 1 = 0.2`` and
shrinks with dt (0.02 at dt = 0.1 ms); a linear zone of 1e-4 around e1 = 0 (``fal``)
removes most of it at 1 ms (``zone 1e-4``: the disturbance error 20-70x smaller).
"""

from __future__ import annotations

import numpy as np
import pytest

from adrc_companion.control.observers import (
    FiniteTimeESO,
    FixedTimeESO,
    LinearESO,
    VariableGainESO,
)

DT = 1e-3
A = 0.3


def truth(t: np.ndarray):
    """y, y', y'' of the prescribed trajectory and the two disturbances (len(t), 2)."""
    y, v, acc = A * (1.0 - np.cos(t)), A * np.sin(t), A * np.cos(t)
    d = np.stack([np.full_like(t, 0.5), 0.5 * np.sin(t) + 0.2], axis=-1)
    return y, v, acc, d


def simulate(obs, duration: float):
    """Step ``obs`` (shape (2,)) through the scenario; errors after each step, (steps, 2)."""
    t = DT * np.arange(round(duration / DT))
    y, _, acc, d = truth(t)
    bu = acc[:, None] - d
    z = np.empty((len(t), 4, 2))
    for k in range(len(t)):
        obs.step(np.array([y[k], y[k]]), bu[k], DT)
        z[k] = obs.estimate, obs.rate, obs.disturbance, obs.gain
    t_end = t + DT  # the estimates after step k are of the state at t_k + dt
    y, v, _, d = truth(t_end)
    return t_end, z[:, 0] - y[:, None], z[:, 1] - v[:, None], z[:, 2] - d, z[:, 3]


CASES = {
    "leso": (lambda: LinearESO(shape=(2,)), 5.0, 10.0, [(2e-3, 1e-2, 2e-2), (2e-2, 0.1, 0.3)]),
    "leso_w0_20": (
        lambda: LinearESO.bandwidth(20.0, shape=(2,)),
        5.0,
        10.0,
        [(1e-6, 5e-4, 1e-3), (2e-4, 1e-2, 0.15)],
    ),
    "fteso": (
        lambda: FiniteTimeESO(shape=(2,)),
        5.0,
        10.0,
        [(1e-5, 1e-3, 2e-2), (5e-5, 5e-3, 2e-2)],
    ),
    "fxeso": (lambda: FixedTimeESO(shape=(2,)), 5.0, 10.0, [(1e-3, 3e-2, 0.4), (1e-3, 3e-2, 0.4)]),
    "vgfeso_L0_50": (
        lambda: VariableGainESO(L0=50.0, shape=(2,)),
        5.0,
        10.0,
        [(2e-5, 1e-2, 0.25), (2e-5, 1e-2, 0.25)],
    ),
    "vgfeso_L0_50_linear_zone": (
        lambda: VariableGainESO(L0=50.0, shape=(2,), linear_zone=1e-4),
        5.0,
        10.0,
        [(1e-6, 5e-4, 5e-3), (2e-5, 5e-3, 1.5e-2)],
    ),
    "vgfeso_default": (
        lambda: VariableGainESO(shape=(2,)),
        15.0,
        20.0,
        [(1e-4, 2e-2, 0.2), (1e-4, 2e-2, 0.2)],
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_observer_tracks_state_and_disturbance(name):
    """After settling: |z1 - y|, |z2 - y'|, |z3 - d| below the bounds of the module table,
    for a constant (channel 0) and a sinusoidal (channel 1) disturbance."""
    make, settle, duration, bounds = CASES[name]
    t, e1, e2, e3, _ = simulate(make(), duration)
    w = t >= settle
    for channel, (b1, b2, b3) in enumerate(bounds):
        assert np.abs(e1[w, channel]).max() <= b1, f"z1 error, channel {channel}"
        assert np.abs(e2[w, channel]).max() <= b2, f"z2 error, channel {channel}"
        assert np.abs(e3[w, channel]).max() <= b3, f"z3 error, channel {channel}"


def test_leso_bandwidth_gains():
    for w0 in (1.0, 7.5, 50.0):
        obs = LinearESO.bandwidth(w0)
        np.testing.assert_allclose(obs.params[:3], [3 * w0, 3 * w0**2, w0**3], rtol=1e-15)
        # all three poles of the error dynamics at -w0
        np.testing.assert_allclose(np.poly([-w0] * 3)[1:], obs.params[:3], rtol=1e-12)


def test_leso_error_dynamics_decay_at_omega0():
    """With y = bu = d = 0 the LESO error is e1 = (c0 + c1 t + c2 t^2) exp(-w0 t) (triple pole):
    on t in [1, 2] s, e1 exp(w0 t) is a quadratic in t to 1e-2 relative (dt = 1 ms)."""
    w0 = 10.0
    obs = LinearESO.bandwidth(w0)
    obs.reset(1.0, 0.0, 0.0)
    n = 2000
    e = np.empty(n)
    for k in range(n):
        obs.step(0.0, 0.0, DT)
        e[k] = obs.estimate
    t = DT * np.arange(1, n + 1)
    late = t >= 1.0
    scaled = e[late] * np.exp(w0 * t[late])
    fit = np.polyval(np.polyfit(t[late], scaled, 2), t[late])
    assert np.abs(fit - scaled).max() <= 1e-2 * np.abs(scaled).max()
    assert abs(e[-1]) < 1e-5


def test_leso_table1_defaults():
    np.testing.assert_array_equal(LinearESO().params[:3], [5.0, 20.0, 50.0])


def signals(n: int, steps: int):
    rng = np.random.default_rng(11)
    amp, freq, off = rng.uniform(0, 1, n), rng.uniform(0.5, 5, n), rng.uniform(-1, 1, n)
    t = DT * np.arange(steps)[:, None]
    y = amp * np.sin(freq * t) + off
    bu = -amp * freq**2 * np.sin(freq * t) - 0.4 * np.cos(t + off)
    return y, bu


MAKERS = {
    "leso": lambda shape: LinearESO(shape=shape),
    "fteso": lambda shape: FiniteTimeESO(shape=shape),
    "fxeso": lambda shape: FixedTimeESO(shape=shape),
    "vgfeso_inside": lambda shape: VariableGainESO(L0=50.0, shape=shape),
    "vgfeso_outside": lambda shape: VariableGainESO(L0=5.0, rule="outside", shape=shape),
    "vgfeso_closed": lambda shape: VariableGainESO(L_min=15.0, rule="closed_form", shape=shape),
}


@pytest.mark.parametrize("name", list(MAKERS))
def test_batch_of_64_equals_64_single_observers_exactly(name):
    n, steps = 64, 150
    y, bu = signals(n, steps)
    batch = MAKERS[name]((n,))
    hist = np.empty((steps, 4, n))
    for k in range(steps):
        batch.step(y[k], bu[k], DT)
        hist[k] = batch.estimate, batch.rate, batch.disturbance, batch.gain
    single_hist = np.empty((steps, 4, n))
    for j in range(n):
        single = MAKERS[name](())
        for k in range(steps):
            single.step(y[k, j], bu[k, j], DT)
            single_hist[k, :, j] = single.estimate, single.rate, single.disturbance, single.gain
    np.testing.assert_array_equal(single_hist, hist)


@pytest.mark.parametrize("name", list(MAKERS))
def test_shape_1_equals_shape_scalar(name):
    y, bu = signals(1, 500)
    one, scalar = MAKERS[name]((1,)), MAKERS[name](())
    for k in range(len(y)):
        one.step(y[k], bu[k], DT)
        scalar.step(float(y[k, 0]), float(bu[k, 0]), DT)
        assert isinstance(scalar.disturbance, float)
        assert one.disturbance.shape == (1,)
        assert (one.estimate[0], one.rate[0], one.disturbance[0], one.gain[0]) == (
            scalar.estimate,
            scalar.rate,
            scalar.disturbance,
            scalar.gain,
        )


def test_reset_sets_estimates():
    obs = FiniteTimeESO(shape=(2,))
    obs.reset([1.0, 2.0], [3.0, 4.0], [5.0, 6.0])
    np.testing.assert_array_equal(obs.estimate, [1.0, 2.0])
    np.testing.assert_array_equal(obs.rate, [3.0, 4.0])
    np.testing.assert_array_equal(obs.disturbance, [5.0, 6.0])
    np.testing.assert_array_equal(obs.gain, [0.0, 0.0])


@pytest.mark.parametrize("cls", [LinearESO, FiniteTimeESO, FixedTimeESO])
def test_zero_error_is_open_loop_euler_prediction(cls):
    """With z1 = y the corrections vanish: z1 += dt z2, z2 += dt (z3 + bu), z3 unchanged."""
    obs = cls()
    obs.reset(0.5, 2.0, -1.0)
    obs.step(0.5, 0.25, DT)
    assert obs.estimate == 0.5 + DT * 2.0
    assert obs.rate == 2.0 + DT * (-1.0 + 0.25)
    assert obs.disturbance == -1.0


@pytest.mark.parametrize("rule", ["inside", "outside"])
@pytest.mark.parametrize(("L0", "L_min"), [(0.0, 0.0), (5.0, 0.0), (0.0, 12.0), (30.0, 12.0)])
def test_vgfeso_gain_non_decreasing_and_floored(rule, L0, L_min):
    """Rules inside/outside: L(0) = max(L0, L_min), L never decreases, L >= L_min always."""
    n, steps = 8, 2000
    rng = np.random.default_rng(5)
    obs = VariableGainESO(L0=L0, L_min=L_min, rule=rule, shape=(n,))
    np.testing.assert_array_equal(obs.gain, max(L0, L_min))
    scale = np.geomspace(0.01, 2.0, n)  # errors both inside and outside eps = 0.1
    gains = np.empty((steps, n))
    for k in range(steps):
        obs.step(scale * rng.normal(size=n), rng.normal(size=n), DT)
        gains[k] = obs.gain
    assert np.all(np.diff(gains, axis=0) >= 0.0)
    assert np.all(gains >= L_min)
    assert np.all(np.isfinite(gains))
    assert gains[-1].max() > max(L0, L_min)  # some channel adapted


def test_vgfeso_inside_rule_increment():
    """Eq. 30: |e| <= eps grows L by dt k |e|; |e| > eps leaves it."""
    obs = VariableGainESO(k=50.0, epsilon=0.1, L0=5.0, shape=(2,))
    obs.step(np.array([0.05, 0.5]), np.zeros(2), DT)  # e = z1 - y = -0.05, -0.5
    np.testing.assert_allclose(obs.gain, [5.0 + DT * 50.0 * 0.05, 5.0], rtol=1e-15)


def test_vgfeso_outside_rule_increment():
    obs = VariableGainESO(k=50.0, epsilon=0.1, L0=5.0, rule="outside", shape=(2,))
    obs.step(np.array([0.05, 0.5]), np.zeros(2), DT)
    np.testing.assert_allclose(obs.gain, [5.0, 5.0 + DT * 50.0 * 0.5], rtol=1e-15)


def test_vgfeso_closed_form_gain():
    """L = k' min(e^2, eps^2) / 2 with k' = 2 (5 / ((lambda1 + 1) eps^3))^(2/3), floored."""
    lam, eps = 0.6, 0.1
    k_text = 2.0 * (5.0 / ((lam + 1.0) * eps**3)) ** (2.0 / 3.0)
    obs = VariableGainESO(lambda1=lam, epsilon=eps, rule="closed_form", shape=(3,))
    obs.step(np.array([0.05, 0.5, 0.0]), np.zeros(3), DT)
    expected = [0.5 * k_text * 0.05**2, 0.5 * k_text * eps**2, 0.0]
    np.testing.assert_allclose(obs.gain, expected, rtol=1e-12)
    floored = VariableGainESO(lambda1=lam, epsilon=eps, rule="closed_form", L_min=3.0)
    floored.step(0.05, 0.0, DT)
    assert floored.gain == 3.0


def test_vgfeso_default_never_adapts_from_an_error_outside_eps():
    """Defaults L0 = 0, rule 'inside' (Eq. 30 as printed): if |e| > eps from the start, L stays
    0, every correction is 0 and z3 never moves: the observer is open loop (PAPER_NOTES 3)."""
    obs = VariableGainESO()
    for _ in range(2000):
        obs.step(0.3, 0.0, DT)  # truth at rest at y = 0.3 (> eps = 0.1 from z1 = 0)
    assert obs.gain == 0.0
    assert obs.disturbance == 0.0
    assert obs.estimate == 0.0


def test_vgfeso_condition_34_gain_is_reached_with_L0_50():
    """Condition (34) needs L > (2 / lambda1)^2 = 11.1; L0 = 50 (configs/paper.yaml) has it."""
    obs = VariableGainESO(L0=50.0)
    assert obs.gain == 50.0 > (2.0 / 0.6) ** 2
