"""Section 4.3 and Table 2: four ESOs on the attitude channels of Eq. 65.

The true attitude follows Eq. 65 exactly (PAPER_NOTES 10, ``prescribed``):
each channel is ``y'' = bu + n(t)`` with ``bu = y''_true - n`` known to the
observer, so the true extended state is the disturbance ``n`` (rad/s^2;
a torque disturbance is divided by the inertia). All observers start at zero.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sitl_mock.disturbances import SinusoidalDisturbance

from ..config import Config
from ..control.observers import (
    ExtendedStateObserver,
    FiniteTimeESO,
    FixedTimeESO,
    LinearESO,
    VariableGainESO,
)

ESO_NAMES = ("LESO", "FTESO", "FXESO", "VGFESO")
#: Table 2's columns: estimate of the angle, its rate and the disturbance, per axis.
COLUMNS = ("phi", "theta", "psi", "dphi", "dtheta", "dpsi", "n_phi", "n_theta", "n_psi")


def observers(cfg: Config) -> dict[str, ExtendedStateObserver]:
    """The four observers of Table 1, each over the three attitude channels."""
    o = cfg.observers
    return {
        "LESO": LinearESO(o.leso.v1, o.leso.v2, o.leso.v3, shape=(3,)),
        "FTESO": FiniteTimeESO(o.fteso.k1, o.fteso.k2, o.fteso.k3, o.fteso.a, shape=(3,)),
        "FXESO": FixedTimeESO(
            o.fxeso.mu1,
            o.fxeso.mu2,
            o.fxeso.mu3,
            o.fxeso.alpha,
            o.fxeso.beta,
            o.fxeso.gamma,
            shape=(3,),
        ),
        "VGFESO": VariableGainESO(
            o.vgfeso.lambda1,
            o.vgfeso.k,
            o.vgfeso.epsilon,
            o.vgfeso.L0,
            o.vgfeso.L_min,
            o.vgfeso.rule,
            shape=(3,),
            linear_zone=o.vgfeso.linear_zone,
        ),
    }


def attitude_truth(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 65's attitude, its rate and acceleration, each (n, 3)."""
    a = np.array([2.0, 3.0, 0.0])
    w = np.array([math.pi / 8, math.pi / 6, 0.0])
    p = np.array([0.0, math.pi / 12, 0.0])
    ph = w * t[:, None] + p
    angle = a * np.sin(ph) + np.array([0.0, 0.0, math.pi / 3])
    return angle, a * w * np.cos(ph), -a * w * w * np.sin(ph)


@dataclasses.dataclass
class ESORun:
    t: np.ndarray
    truth: np.ndarray  # (n, 9) in COLUMNS order
    estimate: dict[str, np.ndarray]  # name -> (n, 9)
    settling: dict[str, dict[str, float]]  # name -> column -> s


def disturbance_acceleration(cfg: Config, t: np.ndarray) -> np.ndarray:
    """Eq. 65's n(t) as angular acceleration (rad/s^2), (n, 3)."""
    n = SinusoidalDisturbance(cfg.disturbance)(t)[:, 3:6]
    if cfg.disturbance.attitude_units == "torque":
        n = n / np.asarray(cfg.nominal.inertia)
    return n


def settling_time(t: np.ndarray, error: np.ndarray, band: float) -> float:
    """The last time |error| is outside ``band`` (0 if never; the duration if at the end)."""
    outside = np.flatnonzero(np.abs(error) > band)
    if outside.size == 0:
        return 0.0
    return float(t[min(outside[-1] + 1, t.size - 1)])


def run_eso_comparison(cfg: Config, duration: float | None = None) -> ESORun:
    """Run the four observers on the same data; settling times per Table 2 column."""
    ex = cfg.experiments.eso
    dt = ex.dt
    n = round((ex.duration if duration is None else duration) / dt)
    t = dt * np.arange(n + 1)
    angle, rate, acc = attitude_truth(t)
    dist = disturbance_acceleration(cfg, t)
    truth = np.concatenate([angle, rate, dist], axis=1)[1:]
    bu = acc - dist
    estimate = {}
    for name, eso in observers(cfg).items():
        out = np.empty((n, 9))
        for k in range(n):
            eso.step(angle[k], bu[k], dt)
            out[k, 0:3], out[k, 3:6], out[k, 6:9] = eso.estimate, eso.rate, eso.disturbance
        estimate[name] = out
    peak = np.abs(truth).max(axis=0)
    band = np.maximum(ex.settle_band * peak, ex.settle_floor)
    settling = {
        name: {
            col: settling_time(t[1:], est[:, j] - truth[:, j], band[j])
            for j, col in enumerate(COLUMNS)
        }
        for name, est in estimate.items()
    }
    return ESORun(t[1:], truth, estimate, settling)
