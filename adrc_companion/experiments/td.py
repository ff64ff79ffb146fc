"""Section 4.2, Figs. 4-5: tracking differentiators on a noisy square wave (PAPER_NOTES 9)."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..config import Config
from ..control.differentiators import (
    HanTD,
    ImprovedSigmoidTD,
    SigmoidTD,
    TrackingDifferentiator,
)

TD_NAMES = ("TD", "STD", "ISTD")


@dataclasses.dataclass
class TDRun:
    t: np.ndarray
    clean: np.ndarray  # the square wave
    noisy: np.ndarray  # with zero-order-held Gaussian noise
    by_R: dict[float, tuple[np.ndarray, np.ndarray]]  # ISTD (x1, x2) for each R (Fig. 4)
    compared: dict[str, tuple[np.ndarray, np.ndarray]]  # name -> (x1, x2) at R = 30 (Fig. 5)
    measures: dict[str, dict[str, float]]


def square_wave(cfg: Config, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time, clean square wave (+A for the first half-period, then -A...) and the noisy one."""
    ex = cfg.experiments.td
    n = round(ex.duration / ex.dt)
    t = ex.dt * np.arange(n)
    clean = ex.amplitude * np.where((t % ex.period) < 0.5 * ex.period, 1.0, -1.0)
    hold = max(1, round(1.0 / (ex.noise_rate * ex.dt)))
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, np.sqrt(ex.noise_variance), size=n // hold + 1)
    return t, clean, clean + np.repeat(noise, hold)[:n]


def filter_signal(td: TrackingDifferentiator, v: np.ndarray, dt: float):
    td.reset(0.0, 0.0)
    x1, x2 = np.empty_like(v), np.empty_like(v)
    for k, vk in enumerate(v):
        x1[k] = td.step(vk, dt)
        x2[k] = td.rate
    return x1, x2


def measures(t: np.ndarray, clean: np.ndarray, x1: np.ndarray, x2: np.ndarray, period: float):
    """Rise time (10-90 % of the first edge, s), overshoot (% of the edge), derivative noise
    (RMS of x2 over the second half of each half-period, where the true derivative is 0)."""
    first = t < 0.5 * period
    amp = clean[0]
    lo, hi = np.flatnonzero(x1[first] >= 0.1 * amp), np.flatnonzero(x1[first] >= 0.9 * amp)
    rise = float(t[hi[0]] - t[lo[0]]) if lo.size and hi.size else float("nan")
    overshoot = float(max(0.0, (x1[first].max() - amp) / abs(amp)) * 100.0)
    phase = (t % (0.5 * period)) / (0.5 * period)
    quiet = phase > 0.5
    return {
        "rise_s": rise,
        "overshoot_pct": overshoot,
        "deriv_noise_rms": float(np.sqrt(np.mean(x2[quiet] ** 2))),
        "tracking_rms": float(np.sqrt(np.mean((x1[quiet] - clean[quiet]) ** 2))),
    }


def run_td_comparison(cfg: Config) -> TDRun:
    ex = cfg.experiments.td
    d = cfg.differentiators
    t, clean, noisy = square_wave(cfg, cfg.experiments.seed)
    istd = dict(
        alpha=d.istd.alpha,
        beta=d.istd.beta,
        gamma=d.istd.gamma,
        sigma=d.istd.sigma,
        attractor=d.istd.attractor,
    )
    by_r = {r: filter_signal(ImprovedSigmoidTD(R=r, **istd), noisy, ex.dt) for r in ex.R_values}
    s = d.sigmoid
    tds = {
        "TD": HanTD(d.han.R),
        "STD": SigmoidTD(s.R, s.mu0, s.mu1, s.mu2, s.mu3),
        "ISTD": ImprovedSigmoidTD(R=d.istd.R, **istd),
    }
    compared = {name: filter_signal(td, noisy, ex.dt) for name, td in tds.items()}
    meas = {name: measures(t, clean, *xs, ex.period) for name, xs in compared.items()}
    return TDRun(t, clean, noisy, by_r, compared, meas)
