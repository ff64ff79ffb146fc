"""Super-twisting SMC (Eqs. 48-51) on a double integrator ``x'' = a + d``.

Scenario: matched disturbance ``d(t) = 0.5 sin t + 0.2`` (|d'| <= L = 0.5), no
estimate (``d_hat = 0``), regulation to ``x_d = 0`` from ``x(0) = 0.5, x'(0) = 0``
(so sigma(0) = c e(0) = -1). The plant is integrated exactly for a held
acceleration over each 1 ms step, with d taken at the step's midpoint.

Measured (dt = 1 ms), last time with |sigma| >= 1e-3 / asserted bound:

====================  ========  =========  ======================================
gains (c, k, w)       measured  asserted   note
====================  ========  =========  ======================================
(2, 5, 4)             0.484 s   1.0 s      Levant: k^2 >= 4 w (w + L) / (w - L)
(2, 3, 4)             0.782 s   1.5 s      the brief's example
(2, 2, 5.5625)        1.176 s   2.0 s      Table 3, position loop
====================  ========  =========  ======================================

After t = 3 s, |sigma| <= 2.1e-5 measured for all three; asserted 1e-4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from adrc_companion.control.nonlinear import sig
from adrc_companion.control.smc import SuperTwistingSMC

DT = 1e-3
L_DOT = 0.5  # bound on |d'(t)|


def disturbance(t):
    return 0.5 * np.sin(t) + 0.2


def regulate(c, k, w, duration=6.0, x0=0.5, v0=0.0, d_hat=None, ref=None, d_mid=True):
    """Run the loop; returns t_k, sigma_k (the controller's), e_k = x_d - x at t_k."""
    smc = SuperTwistingSMC(c, k, w)
    n = round(duration / DT)
    t = DT * np.arange(n)
    sigma, err = np.empty(n), np.empty(n)
    x, v = x0, v0
    for i, ti in enumerate(t):
        xd, vd, ad = (0.0, 0.0, 0.0) if ref is None else ref(ti)
        dh = 0.0 if d_hat is None else d_hat(ti)
        a = smc.step(xd - x, vd - v, ad, dh, DT)
        sigma[i], err[i] = smc.sigma, xd - x
        d = disturbance(ti + 0.5 * DT) if d_mid else disturbance(ti)
        x += v * DT + 0.5 * (a + d) * DT**2
        v += (a + d) * DT
    return t, sigma, err


def last_time_outside(t, sigma, bound):
    outside = np.nonzero(np.abs(sigma) >= bound)[0]
    return t[outside[-1]] if outside.size else -math.inf


@pytest.mark.parametrize(
    ("gains", "reach_bound"),
    [((2.0, 5.0, 4.0), 1.0), ((2.0, 3.0, 4.0), 1.5), ((2.0, 2.0, 5.5625), 2.0)],
    ids=["levant", "example", "table3"],
)
def test_sigma_reaches_band_in_finite_time_and_stays(gains, reach_bound):
    """|sigma| < 1e-3 for all t > T with T <= reach_bound; |sigma| <= 1e-4 after 3 s."""
    t, sigma, _ = regulate(*gains)
    assert sigma[0] == pytest.approx(-1.0)  # c e(0) + e'(0) = 2 * (-0.5)
    assert last_time_outside(t, sigma, 1e-3) <= reach_bound
    assert last_time_outside(t, sigma, 1e-2) <= reach_bound
    assert np.abs(sigma[t >= 3.0]).max() <= 1e-4


def test_levant_condition_holds_for_the_main_gains():
    _c, k, w = 2.0, 5.0, 4.0
    assert w > L_DOT
    assert k**2 >= 4.0 * w * (w + L_DOT) / (w - L_DOT)


@pytest.mark.parametrize("gains", [(2.0, 5.0, 4.0), (2.0, 2.0, 5.5625)], ids=["levant", "table3"])
def test_error_decays_exponentially_on_the_surface(gains):
    """On sigma = c e + e' ~ 0, e' = -c e + sigma: for t >= T0 = 2 s,
    |e(t) - e(T0) exp(-c (t - T0))| <= 1.5 max|sigma| / c + 1e-7, and e(6) < 1e-5."""
    c = gains[0]
    t, sigma, err = regulate(*gains)
    i0 = round(2.0 / DT)
    on = slice(i0, None)
    predicted = err[i0] * np.exp(-c * (t[on] - t[i0]))
    slack = 1.5 * np.abs(sigma[on]).max() / c + 1e-7
    assert np.abs(err[on] - predicted).max() <= slack
    assert abs(err[i0]) > 1e-3  # the check is not vacuous: e(2 s) ~ 1.2e-2
    assert abs(err[-1]) < 1e-5


def test_without_disturbance_estimate_the_integrator_learns_minus_d():
    """On the surface sigma' = 0 => eta ~ d (the integrator cancels d): |eta - d| <= 1e-2 at 6 s."""
    smc_gains = (2.0, 5.0, 4.0)
    smc = SuperTwistingSMC(*smc_gains)
    x, v = 0.5, 0.0
    n = round(6.0 / DT)
    for i in range(n):
        ti = i * DT
        a = smc.step(-x, -v, 0.0, 0.0, DT)
        d = disturbance(ti + 0.5 * DT)
        x += v * DT + 0.5 * (a + d) * DT**2
        v += (a + d) * DT
    assert smc.eta == pytest.approx(disturbance(n * DT), abs=1e-2)


@pytest.mark.parametrize("reference", ["zero", "sine"])
def test_exact_feed_forward_keeps_sigma_at_zero(reference):
    """d_hat = d (held over the step, as the plant sees it) and start on the surface:
    |sigma| <= 2e-5 over 6 s (measured 4.4e-6: the held acceleration leaves c^2 |e'| dt^2 / 2
    = 2e-6 per step, which the super-twisting term then chatters on)."""
    c, k, w = 2.0, 3.0, 4.0
    ref = None if reference == "zero" else (lambda t: (np.sin(t), np.cos(t), -np.sin(t)))
    xd0, vd0, _ = (0.0, 0.0, 0.0) if ref is None else ref(0.0)
    x0 = 0.5
    v0 = vd0 + c * (xd0 - x0)  # sigma(0) = c (xd - x) + (vd - v) = 0
    _, sigma, _ = regulate(c, k, w, x0=x0, v0=v0, d_hat=disturbance, ref=ref, d_mid=False)
    assert np.abs(sigma).max() <= 2e-5


def test_wrong_sign_estimate_is_not_compensated():
    """Contrast to the test above: with d_hat = -d, sigma leaves the 2e-5 band (max > 1e-4)."""
    _, sigma, _ = regulate(
        2.0, 3.0, 4.0, x0=0.5, v0=-1.0, d_hat=lambda t: -disturbance(t), d_mid=False
    )
    assert np.abs(sigma).max() > 1e-4


def test_one_step_matches_the_law():
    """a = c de + x_d'' - d_hat - (-k sig^(1/2)(sigma) + eta), then eta -= dt w sign(sigma)."""
    c, k, w = 2.0, 3.0, 4.0
    smc = SuperTwistingSMC(c, k, w)
    e, de, acc_ref, d_hat = 0.3, -0.1, 0.7, 0.25
    a = smc.step(e, de, acc_ref, d_hat, DT)
    s = c * e + de
    assert smc.sigma == s
    assert a == pytest.approx(c * de + acc_ref - d_hat + k * sig(s, 0.5), rel=1e-15)
    assert smc.eta == -DT * w
    a2 = smc.step(e, de, acc_ref, d_hat, DT)
    assert a2 == pytest.approx(c * de + acc_ref - d_hat + k * sig(s, 0.5) + DT * w, rel=1e-15)
    smc.reset()
    assert smc.eta == 0.0
    assert smc.sigma == 0.0


def test_batch_equals_single_channels():
    n, steps = 16, 400
    rng = np.random.default_rng(2)
    e, de, ar, dh = (rng.normal(size=(steps, n)) for _ in range(4))
    batch = SuperTwistingSMC(2.0, 3.0, 4.0, shape=(n,))
    out = np.array([batch.step(e[k], de[k], ar[k], dh[k], DT) for k in range(steps)])
    for j in range(n):
        single = SuperTwistingSMC(2.0, 3.0, 4.0)
        ref = [single.step(e[k, j], de[k, j], ar[k, j], dh[k, j], DT) for k in range(steps)]
        np.testing.assert_array_equal(out[:, j], ref)
        assert single.eta == batch.eta[j]


def lagged_regulation(delta, tau=0.05, c=2.0, k=2.0, w=0.5, duration=12.0):
    """Regulation behind a first-order actuator lag ``tau`` (s), with an exact disturbance
    estimate; returns max |sigma| over each 2 s window from 4 s on."""
    smc = SuperTwistingSMC(c, k, w, boundary_layer=delta)
    x, v, applied = 0.5, 0.0, 0.0
    n = round(duration / DT)
    sigma = np.empty(n)
    for i in range(n):
        d = disturbance(i * DT)
        a = smc.step(-x, -v, 0.0, d, DT)
        sigma[i] = smc.sigma
        applied += DT / tau * (a + d - applied)
        x += v * DT + 0.5 * applied * DT**2
        v += applied * DT
    t = DT * np.arange(n)
    return [np.abs(sigma[(t >= s) & (t < s + 2.0)]).max() for s in (4.0, 6.0, 8.0, 10.0)]


def test_behind_a_lag_the_exact_law_cycles_and_the_boundary_layer_settles():
    """The slope of sig^(1/2) is unbounded at 0: behind a 50 ms lag the exact law
    (delta = 0) holds |sigma| at 2.5e-4 from window to window (measured), a limit cycle.
    With delta = 0.01 the law is linear near 0 and sigma decays: 7.6e-11 in [10 s, 12 s)."""
    exact = lagged_regulation(0.0)
    assert exact[-1] > 1e-4
    assert exact[-1] == pytest.approx(exact[1], rel=0.1)
    layered = lagged_regulation(0.01)
    assert layered[-1] < 1e-7
    assert layered[-1] < 1e-2 * layered[0]


def test_inside_the_boundary_layer_the_law_is_pi_on_sigma():
    """|sigma| < delta: a = c de + x_d'' - d_hat + k sigma / sqrt(delta) - eta,
    eta -= dt w sigma / delta; outside it the exact law (test_one_step_matches_the_law)."""
    c, k, w, delta = 2.0, 3.0, 4.0, 0.1
    smc = SuperTwistingSMC(c, k, w, boundary_layer=delta)
    e, de, acc_ref, d_hat = 0.02, -0.01, 0.7, 0.25
    s = c * e + de
    a = smc.step(e, de, acc_ref, d_hat, DT)
    assert a == pytest.approx(c * de + acc_ref - d_hat + k * s / math.sqrt(delta), rel=1e-14)
    assert smc.eta == pytest.approx(-DT * w * s / delta, rel=1e-14)
    smc.reset()
    big = 0.3
    a = smc.step(big, 0.0, 0.0, 0.0, DT)
    assert a == pytest.approx(k * math.sqrt(c * big), rel=1e-15)
    assert smc.eta == -DT * w
