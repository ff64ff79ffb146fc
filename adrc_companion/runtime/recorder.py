"""What the flight keeps per control step, for the run folder (``runlog``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Recorder:
    """Per control step, from engagement to the end of the flight (lists -> arrays)."""

    t: list = field(default_factory=list)
    state: list = field(default_factory=list)
    reference: list = field(default_factory=list)
    wrench: list = field(default_factory=list)
    setpoint: list = field(default_factory=list)
    internals: list = field(default_factory=list)
    period_s: list = field(default_factory=list)
    latency_s: list = field(default_factory=list)
    missed: list = field(default_factory=list)
    skipped: list = field(default_factory=list)
    saturated: list = field(default_factory=list)
    segment: list = field(default_factory=list)
    safe: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """Each list as an array of shape (rows, *the FlightLog field's shape)."""
        from .runlog import FIELD_SHAPES

        shapes = {**FIELD_SHAPES, "segment": (), "safe": ()}
        dtypes = {"saturated": bool, "safe": bool, "missed": int, "skipped": int, "segment": "U8"}
        return {
            name: np.array(values, dtype=dtypes.get(name, float)).reshape(-1, *shapes[name])
            for name, values in vars(self).items()
        }
