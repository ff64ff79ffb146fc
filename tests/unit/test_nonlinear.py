"""The shared nonlinearities of Section 3.1 / Eq. 18: sign, sig^a, isig, tanh, sat."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adrc_companion.control.nonlinear import fal, isig, sat, sig, sign, tanh, zone_slope

XS = np.concatenate([-np.logspace(-8, 2, 41), [0.0], np.logspace(-8, 2, 41)])


def test_sign_of_zero_is_zero():
    assert sign(0.0) == 0
    assert sign(-0.0) == 0


@pytest.mark.parametrize("x", [1e-300, 1e-12, 0.5, 3.0, 1e12, math.inf])
def test_sign_is_plus_minus_one_away_from_zero(x):
    assert sign(x) == 1
    assert sign(-x) == -1


@pytest.mark.parametrize("a", [0.2, 0.5, 0.6, 0.9, 1.0, 1.2, 2.0])
def test_sig_is_odd_with_magnitude_abs_x_to_the_a(a):
    """sig^a(x) = sign(x) |x|^a: odd, |sig^a(x)| = |x|^a (rtol 1e-14), sign preserved."""
    for x in XS:
        value = sig(float(x), a)
        assert sig(float(-x), a) == -value
        assert abs(value) == pytest.approx(abs(x) ** a, rel=1e-14, abs=0.0)
        assert np.sign(value) == np.sign(x)


def test_sig_at_zero_is_zero_for_any_exponent():
    for a in (0.0, 0.2, 0.5, 1.0, 2.0):
        assert sig(0.0, a) == 0.0


def test_sig_with_exponent_one_is_identity_and_zero_exponent_is_sign():
    for x in XS:
        assert sig(float(x), 1.0) == pytest.approx(x, rel=1e-15, abs=0.0)
        assert sig(float(x), 0.0) == sign(float(x))


@pytest.mark.parametrize("bound", [1e-6, 0.625, 3.0, 30.0])
def test_tanh_within_one_and_a_half_ulp_of_extended_precision(bound):
    """Against tanh in x87 extended precision on 20000 points of |x| <= bound: at most 1.5 ulp
    (both sides of the rational range's edge 0.625 included); libm's tanh is 1.2 here."""
    x = np.random.default_rng(3).uniform(-bound, bound, 20000)
    exact = np.tanh(x.astype(np.longdouble))
    got = np.array([tanh(float(v)) for v in x])
    ulp = np.abs((got - exact) / np.spacing(np.abs(exact).astype(float))).astype(float)
    assert ulp.max() <= 1.5


def test_tanh_special_values():
    assert tanh(0.0) == 0.0
    assert tanh(math.inf) == 1.0 and tanh(-math.inf) == -1.0
    assert tanh(800.0) == 1.0 and tanh(-800.0) == -1.0
    assert math.isnan(tanh(math.nan))


def test_isig_equals_eq18_form():
    """isig(x) = 2 / (1 + exp(-x)) - 1 to 1e-15 absolute on |x| <= 30."""
    for x in np.linspace(-30.0, 30.0, 601):
        reference = 2.0 / (1.0 + math.exp(-x)) - 1.0
        assert isig(float(x)) == pytest.approx(reference, abs=1e-15, rel=0.0)


def test_isig_is_odd_bounded_and_increasing():
    xs = np.linspace(-50.0, 50.0, 2001)
    values = np.array([isig(float(x)) for x in xs])
    np.testing.assert_array_equal([isig(float(-x)) for x in xs], -values)
    assert np.all(np.abs(values) <= 1.0)
    assert np.all(np.diff(values) >= 0.0)
    assert np.all(np.diff(values[900:1101]) > 0.0)  # strictly increasing near 0
    assert isig(0.0) == 0.0


def test_isig_saturates_without_overflow_for_huge_arguments():
    assert isig(1e6) == 1.0
    assert isig(-1e6) == -1.0
    assert isig(math.inf) == 1.0


def test_isig_near_zero_is_half_x():
    """isig(x) = x/2 - x^3/24 + ...: |isig(x) - x/2| <= |x|^3/24 for |x| <= 0.1."""
    for x in np.linspace(-0.1, 0.1, 41):
        assert abs(isig(float(x)) - 0.5 * x) <= abs(x) ** 3 / 24.0 + 1e-17


@pytest.mark.parametrize(
    ("x", "expected"),
    [(-5.0, -1.0), (-1.0, -1.0), (-0.3, -0.3), (0.0, 0.0), (0.7, 0.7), (2.0, 2.0), (9.0, 2.0)],
)
def test_sat_clamps_to_interval(x, expected):
    assert sat(x, -1.0, 2.0) == expected


def test_sat_with_infinite_bounds_is_identity():
    for x in XS:
        assert sat(float(x), -math.inf, math.inf) == x


@pytest.mark.parametrize("a", [0.0, 0.2, 0.5, 0.6])
def test_fal_is_sig_outside_the_zone_a_chord_inside_and_continuous(a):
    delta = 1e-3
    slope = zone_slope(a, delta)
    assert slope == delta ** (a - 1.0)
    outside = XS[np.abs(XS) >= delta]
    assert all(fal(x, a, delta, slope) == (sign(x) if a == 0.0 else sig(x, a)) for x in outside)
    inside = XS[np.abs(XS) < delta]
    np.testing.assert_allclose([fal(x, a, delta, slope) for x in inside], inside * slope, rtol=0)
    below = np.nextafter(delta, 0.0)
    assert fal(below, a, delta, slope) == pytest.approx(fal(delta, a, delta, slope), rel=1e-12)
    assert fal(-below, a, delta, slope) == pytest.approx(-fal(delta, a, delta, slope), rel=1e-12)


@pytest.mark.parametrize("a", [0.0, 0.2, 0.5])
def test_fal_without_a_zone_is_sig_bit_for_bit(a):
    assert zone_slope(a, 0.0) == 0.0
    assert all(fal(x, a, 0.0, 0.0) == (sign(x) if a == 0.0 else sig(x, a)) for x in XS)
