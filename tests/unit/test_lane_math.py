"""The branch-free elementary functions against numpy's (glibc's libm), in ulps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from adrc_companion.control import lane_math

RNG = np.random.default_rng(7)
#: Magnitudes the controller meets: errors down to 1e-12, angles and gains up to 1e2.
SPREAD = RNG.choice([-1.0, 1.0], 20000) * 10 ** RNG.uniform(-12, 2, 20000)


def ulps(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want) / np.spacing(np.abs(want))))


@njit(error_model="numpy")
def _unary(kind, x, out):
    for i in range(x.shape[0]):
        if kind == 0:
            out[i] = lane_math.exp(x[i])
        elif kind == 2:
            out[i] = lane_math.sincos(x[i])[0]
        elif kind == 3:
            out[i] = lane_math.sincos(x[i])[1]
        else:
            out[i] = lane_math.tanh(x[i])


def unary(kind: int, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    _unary(kind, x, out)
    return out


@njit(error_model="numpy")
def _binary(kind, x, y, out):
    for i in range(x.shape[0]):
        out[i] = lane_math.pow_abs(x[i], y[i]) if kind == 0 else lane_math.atan2(x[i], y[i])


def binary(kind: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    _binary(kind, x, y, out)
    return out


def test_exp_within_one_ulp_and_clamped():
    x = RNG.uniform(-700.0, 700.0, 20000)
    assert ulps(unary(0, x), np.exp(x)) <= 1.0
    assert ulps(unary(0, SPREAD), np.exp(SPREAD)) <= 1.0
    assert unary(0, np.array([0.0]))[0] == 1.0
    assert np.isfinite(unary(0, np.array([1e4]))[0])


def test_sin_and_cos_within_two_ulps_in_every_quadrant():
    x = np.concatenate([SPREAD, RNG.uniform(-1e3, 1e3, 20000)])
    assert ulps(unary(2, x), np.sin(x)) <= 2.0
    assert ulps(unary(3, x), np.cos(x)) <= 2.0


def test_tanh_within_one_ulp_on_both_sides_of_the_rational_range():
    x = np.concatenate([SPREAD, RNG.uniform(-0.7, 0.7, 20000), RNG.uniform(-30, 30, 2000)])
    assert ulps(unary(4, x), np.tanh(x)) <= 1.0


@pytest.mark.parametrize("a", [0.2, 0.5, 0.6, 0.9, 1.0, 1.6, 2.0 / 3.0])
def test_pow_abs_within_two_ulps_and_zero_at_zero(a):
    x = np.abs(SPREAD)
    assert ulps(binary(0, x, np.full_like(x, a)), x**a) <= 2.0
    assert binary(0, np.array([0.0, -0.0, 1e-301]), np.full(3, a)).tolist() == [0.0, 0.0, 0.0]
    assert binary(0, np.array([-4.0]), np.array([0.5]))[0] == 2.0


def test_atan2_within_two_ulps_in_every_octant_and_at_the_axes():
    y, x = SPREAD, RNG.permutation(SPREAD)
    assert ulps(binary(1, y, x), np.arctan2(y, x)) <= 2.0
    axes = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 0.0], [2.0, 2.0]])
    got = binary(1, axes[:, 0].copy(), axes[:, 1].copy())
    assert got.tolist() == pytest.approx(
        [0.0, math.pi / 2, math.pi, -math.pi / 2, 0.0, math.pi / 4], rel=2.3e-16
    )


@njit(error_model="numpy")
def _select_load_store(a, flags):
    for i in range(a.shape[0]):
        lane_math.store(a, i, lane_math.select(flags[i], lane_math.load(a, i), -1.0))


def test_select_load_and_store_do_what_their_python_forms_do():
    a = np.arange(6.0)
    _select_load_store(a, np.array([True, False, True, False, True, False]))
    assert a.tolist() == [0.0, -1.0, 2.0, -1.0, 4.0, -1.0]
