"""How much the attitude command oscillates: the measure of the limit cycle (PAPER_NOTES 5).

The helix asks for a slow attitude command (one turn in 20 s); a limit cycle
shows as a peak of a few Hz on top of it. Both are read from the second half
of a run, after the start-up transient.
"""

from __future__ import annotations

import numpy as np

from ..control.cascade import COLUMN
from .tracking import TrackingRun

#: Below this are the helix and the disturbances (<= 0.08 Hz); the cycles of PAPER_NOTES 5
#: were at 0.44-6 Hz (the slowest with the torque limit saturating).
CYCLE_MIN_HZ = 0.3
COMMANDS = ("cmd_phi", "cmd_theta")


def amplitude_spectrum(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies in Hz, amplitudes in x's unit) of ``x`` sampled at the uniform times
    ``t`` (s): a Hann-windowed FFT scaled so that a sine of amplitude A peaks at A, after
    a cubic fitted over the window is removed (the slow command)."""
    slow = np.polyval(np.polyfit(t - t[0], x, 3), t - t[0])
    window = np.hanning(x.size)
    amplitude = 2.0 * np.abs(np.fft.rfft((x - slow) * window)) / window.sum()
    return np.fft.rfftfreq(x.size, t[1] - t[0]), amplitude


def second_half(run: TrackingRun) -> np.ndarray:
    """The rows of ``run`` after half its duration."""
    return run.t > 0.5 * run.t[-1]


def attitude_oscillation(run: TrackingRun, min_hz: float = CYCLE_MIN_HZ) -> dict[str, float | str]:
    """The largest spectral peak above ``min_hz`` of the desired roll and pitch (Eq. 14)
    over the second half of ``run``: ``{"amplitude_rad", "frequency_hz", "command"}``."""
    rows = second_half(run)
    best = {"amplitude_rad": 0.0, "frequency_hz": 0.0, "command": COMMANDS[0]}
    for name in COMMANDS:
        f, a = amplitude_spectrum(run.t[rows], run.internals[rows, COLUMN[name]])
        above = f > min_hz
        k = int(np.argmax(a[above]))
        if a[above][k] > best["amplitude_rad"]:
            best = {
                "amplitude_rad": float(a[above][k]),
                "frequency_hz": float(f[above][k]),
                "command": name,
            }
    return best
