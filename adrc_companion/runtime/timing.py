"""The controller's time and yaw from the samples themselves: ``dt``, gaps, the measured
rate, and a yaw that does not wrap.

Pure: nothing here reads a clock; the flight loop feeds each sample's own timestamp.

* ``SampleClock``: ``dt`` is the difference of two samples' timestamps, clamped to
  ``[min_dt_s, gap_s]``. A step longer than ``gap_s`` is a gap: the controller is told to
  restart its observers (an ESO integrating over a 0.3 s hole takes the whole error as a
  disturbance), and steps with the typical period instead. The typical period is the median
  of the last ``window`` intervals: the rate the autopilot really sends (PX4 sends ODOMETRY
  at its EKF's 125 Hz whatever rate is asked), which the loop's deadlines count against.
* ``YawUnwrapper``: telemetry yaw wraps at ±π; the controller's references and errors are
  continuous. Each new yaw is put on the branch nearest the previous one.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from ..frames import nearest_branch


@dataclass(frozen=True)
class Tick:
    """``dt`` (s) to step with; ``gap`` (s) the hole before this sample, 0.0 if none."""

    dt: float
    gap: float


class SampleClock:
    """``dt`` from sample timestamps (µs), clamped; gaps; the measured period."""

    def __init__(
        self,
        nominal_period_s: float,
        gap_s: float = 0.05,
        min_dt_s: float = 1e-4,
        window: int = 64,
    ) -> None:
        if not 0.0 < min_dt_s <= nominal_period_s <= gap_s:
            raise ValueError(
                f"need 0 < min_dt_s <= nominal_period_s <= gap_s, got "
                f"{min_dt_s}, {nominal_period_s}, {gap_s}"
            )
        self.nominal_period_s = nominal_period_s
        self.gap_s, self.min_dt_s = gap_s, min_dt_s
        self._intervals: deque[float] = deque(maxlen=window)
        self._last_us: int | None = None
        self.gaps = 0
        #: The median of the recent intervals (gaps left out), or the nominal period; kept
        #: up to date by ``tick`` (the loop reads it for every sample's deadline).
        self.period_s = nominal_period_s

    def tick(self, t_us: int) -> Tick | None:
        """The step for a sample stamped ``t_us`` (the nominal period for the first), or None
        for one not newer than the last (a repeat or reordered sample is never stepped)."""
        last = self._last_us
        if last is not None and t_us <= last:
            return None
        self._last_us = t_us
        if last is None:
            return Tick(self.nominal_period_s, 0.0)
        step = (t_us - last) * 1e-6
        if step > self.gap_s:
            self.gaps += 1
            return Tick(min(self.period_s, self.gap_s), step)
        self._intervals.append(step)
        self.period_s = sorted(self._intervals)[len(self._intervals) // 2]
        return Tick(max(step, self.min_dt_s), 0.0)


class YawUnwrapper:
    """A continuous yaw (rad) from wrapped ones: each on the branch nearest the last."""

    def __init__(self) -> None:
        self.last: float | None = None

    def __call__(self, yaw: float) -> float:
        """``yaw`` (finite: the decoder rejects non-finite samples) made continuous."""
        self.last = yaw if self.last is None else nearest_branch(yaw, self.last)
        return self.last
