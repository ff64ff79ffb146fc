"""Run logs: ground truth at the plant rate (CSV) and the MAVLink traffic (.tlog)."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import numpy as np

TRUTH_COLUMNS = (
    "t_s,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps,phi_rad,theta_rad,psi_rad,"
    "dphi_radps,dtheta_radps,dpsi_radps,u_T_N,tau_phi_Nm,tau_theta_Nm,tau_psi_Nm"
)


class TruthLog:
    """``truth.csv``: one row per plant step, paper frames, ``%.17g`` so values round-trip.

    Each row is the state at ``t_s`` and the wrench held over [t, t + 1 ms].
    Rows are buffered and written every ``flush_every`` rows and on ``close``.
    """

    def __init__(self, path: Path, flush_every: int = 1000) -> None:
        self._file = open(path, "w", encoding="ascii")
        self._file.write("# frame: paper NWU world, FLU body; Euler rates\n" + TRUTH_COLUMNS + "\n")
        self._rows: list[np.ndarray] = []
        self._flush_every = flush_every

    def __call__(self, t: float, state: np.ndarray, wrench: np.ndarray) -> None:
        self._rows.append(np.concatenate(([t], state, wrench)))
        if len(self._rows) >= self._flush_every:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows."""
        if self._rows:
            np.savetxt(self._file, np.vstack(self._rows), fmt="%.17g", delimiter=",")
            self._rows.clear()
            self._file.flush()

    def close(self) -> None:
        """Flush and close."""
        self.flush()
        self._file.close()


class Tlog:
    """MAVLink traffic in MAVProxy's .tlog format: 8-byte big-endian µs timestamp + frame."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, "wb")

    def write(self, frame: bytes) -> None:
        """Append one frame stamped with the wall clock (as MAVProxy does)."""
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + frame)

    def close(self) -> None:
        """Flush and close."""
        self._file.close()
