"""How much the attitude command oscillates: the measure of the limit cycle (PAPER_NOTES 5).

The helix asks for a slow attitude command (one turn in 20 s); a limit cycle
shows as a peak of a few Hz on top of it. Both are read from the second half
of a run, after the start-up transient. The same measure is in a flight's
``metrics.json`` (``attitude_oscillation``), for tuning on a real vehicle.
"""

from __future__ import annotations

import numpy as np

from ..control.cascade import COLUMN
from .tracking import TrackingRun

#: Below this are the helix and the disturbances (<= 0.08 Hz); the cycles of PAPER_NOTES 5
#: were at 0.44-6 Hz (the slowest with the torque limit saturating).
CYCLE_MIN_HZ = 0.3
COMMANDS = ("cmd_phi", "cmd_theta")
_COMMAND_COLUMNS = [COLUMN[name] for name in COMMANDS]
#: Fewer samples than this in the analysed half give no measure (None).
MIN_SAMPLES = 64


def amplitude_spectrum(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies in Hz, amplitudes in x's unit) of ``x`` at the increasing times ``t``
    (s): a Hann-windowed FFT scaled so that a sine of amplitude A peaks at A, after a
    cubic fitted over the window is removed (the slow command). Samples at uneven times
    (a real-time flight's) are first interpolated onto an even grid."""
    steps = np.diff(t)
    if not np.allclose(steps, steps.mean(), rtol=1e-6, atol=0.0):
        even = np.linspace(t[0], t[-1], t.size)
        t, x = even, np.interp(even, t, x)
    slow = np.polyval(np.polyfit(t - t[0], x, 3), t - t[0])
    window = np.hanning(x.size)
    amplitude = 2.0 * np.abs(np.fft.rfft((x - slow) * window)) / window.sum()
    return np.fft.rfftfreq(x.size, t[1] - t[0]), amplitude


def second_half(t: np.ndarray) -> np.ndarray:
    """The rows after half the time span of ``t``."""
    return t > t[0] + 0.5 * (t[-1] - t[0])


def largest_oscillation(
    t: np.ndarray, internals: np.ndarray, min_hz: float = CYCLE_MIN_HZ
) -> dict[str, float | str] | None:
    """The largest spectral peak above ``min_hz`` of the desired roll and pitch (Eq. 14,
    ``cmd_phi``/``cmd_theta`` of the cascade's ``internals`` rows at times ``t``) over the
    second half: ``{"amplitude_rad", "frequency_hz", "command"}``; None if that half has
    too few samples (or non-finite ones) to tell."""
    rows = second_half(t) if len(t) else np.zeros(0, dtype=bool)
    commands = internals[:, _COMMAND_COLUMNS][rows]
    if len(commands) < MIN_SAMPLES or not np.isfinite(commands).all():
        return None
    peaks = []
    for name, x in zip(COMMANDS, commands.T, strict=True):
        f, a = amplitude_spectrum(t[rows], x)
        above = f > min_hz
        f, a = f[above], a[above]
        k = int(np.argmax(a))
        peaks.append({"amplitude_rad": float(a[k]), "frequency_hz": float(f[k]), "command": name})
    return max(peaks, key=lambda peak: peak["amplitude_rad"])


def attitude_oscillation(
    run: TrackingRun, min_hz: float = CYCLE_MIN_HZ
) -> dict[str, float | str] | None:
    """``largest_oscillation`` of an offline run."""
    return largest_oscillation(run.t, run.internals, min_hz)
