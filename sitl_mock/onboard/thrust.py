"""The normalised-thrust curve: PX4's collective thrust 0..1 <-> newtons."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ThrustCurve:
    """Piecewise-linear map through (0, 0), (hover, weight) and (1, full_scale).

    ``hover`` is MPC_THR_HOVER (normalised), ``weight`` = m g (N),
    ``full_scale`` = MOCK_THR_FS (N), which must exceed the weight. With the
    defaults (hover 0.5, full scale 2 m g) it is the straight line
    ``T = 2 m g u``.
    """

    hover: float
    weight: float
    full_scale: float

    def newtons(self, u: float) -> float:
        """Thrust (N) for normalised thrust ``u``, clipped to [0, 1]."""
        u = min(max(u, 0.0), 1.0)
        if u <= self.hover:
            return self.weight * u / self.hover
        top = max(self.full_scale, self.weight)
        return self.weight + (top - self.weight) * (u - self.hover) / (1.0 - self.hover)

    def normalised(self, thrust: float) -> float:
        """Inverse of ``newtons`` (N -> 0..1), clipped."""
        if thrust <= self.weight:
            return max(thrust, 0.0) / self.weight * self.hover
        top = max(self.full_scale, self.weight)
        if top <= self.weight:
            return 1.0
        span = (thrust - self.weight) / (top - self.weight)
        return min(self.hover + span * (1.0 - self.hover), 1.0)
