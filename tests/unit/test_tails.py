"""The ``tails=False`` forms (what the cascade kernel runs for a block whose arguments all
stay where the rare part is not needed) against the full forms, bit for bit: ``tanh``
within its rational range, ``fal`` inside its linear zone, a TD step where
``td_tail_reach`` is in range. Beyond those ranges the two differ, so each comparison can
fail."""

from __future__ import annotations

import numpy as np
from numba import njit

from adrc_companion.control.differentiators import (
    TD_HAN,
    TD_ISTD,
    TD_SIGMOID,
    ImprovedSigmoidTD,
    SigmoidTD,
    td_tail_reach,
    td_update,
)
from adrc_companion.control.lane_math import TANH_RATIONAL_MAX, tanh
from adrc_companion.control.nonlinear import fal, zone_slope

RNG = np.random.default_rng(11)


@njit(error_model="numpy")
def _tanh_both(x, full, fast):
    for i in range(x.shape[0]):
        full[i] = tanh(x[i])
        fast[i] = tanh(x[i], False)


@njit(error_model="numpy")
def _fal_both(x, a, delta, slope, full, fast):
    for i in range(x.shape[0]):
        full[i] = fal(x[i], a, delta, slope)
        fast[i] = fal(x[i], a, delta, slope, False)


@njit(error_model="numpy")
def _td_both(kind, p, x1, x2, v, full, fast, reach):
    for i in range(x1.shape[0]):
        full[i] = td_update(kind, p, x1[i], x2[i], v[i], 1e-3)[1]
        fast[i] = td_update(kind, p, x1[i], x2[i], v[i], 1e-3, False)[1]
        reach[i] = td_tail_reach(kind, p, x1[i], x2[i], v[i])


def test_tanh_without_tails_is_tanh_in_its_rational_range():
    x = RNG.uniform(-2.0, 2.0, 20000)
    full, fast = np.empty_like(x), np.empty_like(x)
    _tanh_both(x, full, fast)
    inside = np.abs(x) <= TANH_RATIONAL_MAX
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(fast[inside], full[inside])
    far = np.abs(x) > 1.0  # next to the range's end the rational form is still exact
    assert np.all(fast[far] != full[far])


def test_fal_without_tails_is_fal_inside_its_zone():
    delta, a = 1e-4, 0.6
    x = RNG.choice([-1.0, 1.0], 20000) * 10 ** RNG.uniform(-8, -2, 20000)
    full, fast = np.empty_like(x), np.empty_like(x)
    _fal_both(x, a, delta, zone_slope(a, delta), full, fast)
    inside = np.abs(x) < delta
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(fast[inside], full[inside])
    assert np.all(fast[~inside] != full[~inside])


def test_td_step_without_tails_is_the_step_where_its_reach_is_in_range():
    n = 20000
    for kind, params in (
        (TD_ISTD, ImprovedSigmoidTD().params),
        (TD_SIGMOID, SigmoidTD().params),
        (TD_HAN, ImprovedSigmoidTD().params),
    ):
        x1, v = RNG.normal(0.0, 0.2, n), RNG.normal(0.0, 0.2, n)
        x2 = RNG.normal(0.0, 30.0, n)
        full, fast, reach = np.empty(n), np.empty(n), np.empty(n)
        _td_both(kind, params, x1, x2, v, full, fast, reach)
        inside = reach <= TANH_RATIONAL_MAX
        assert inside.any()
        np.testing.assert_array_equal(fast[inside], full[inside])
        if kind == TD_HAN:
            assert not (~inside).any()  # no sigmoid: always in range
        else:
            assert (~inside).any() and np.any(fast[~inside] != full[~inside])
