"""The simulated world stepped in fixed 1 ms steps: plant + ground + autopilot + commander.

No sockets and no clocks: time is an integer count of microseconds, so two
runs fed the same setpoints at the same simulated times are bit-identical.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .autopilot import Autopilot
from .config import DisturbanceConfig, VehicleConfig
from .frames import NedState, plant_to_ned
from .params import ParamTable
from .plant import QuadrotorPlant
from .vehicle import Nav, Vehicle

#: Plant integration step (µs); every exchange period is a multiple of it.
STEP_US = 1000
#: Below this height (m) and vertical speed (m/s) the vehicle counts as landed.
LANDED_ALT_M, LANDED_SPEED = 0.05, 0.5

#: One ground-truth row: t (s), the 12 plant states at t, the wrench held over [t, t + 1 ms].
TruthSink = Callable[[float, np.ndarray, np.ndarray], None]


class Simulation:
    """Plant (paper frames) driven by the commander and the onboard loops (PX4 frames).

    The ground is the plane z = 0 of the paper's frame: a plant step that ends
    below it puts the vehicle back on it at rest (level, same x, y and yaw).
    Above the ground the plant is integrated untouched.
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        disturbance: DisturbanceConfig | None,
        params: ParamTable,
        commander: Vehicle,
        truth: TruthSink | None = None,
    ) -> None:
        self.plant = QuadrotorPlant(vehicle, disturbance)
        # Load the compiled kernels now, not in the first exchange.
        self.plant.step(np.zeros(4), 0.0, STEP_US * 1e-6)
        self.plant.reset()
        self.params = params
        self.commander = commander
        self.autopilot = Autopilot(params)
        self.truth = truth
        self.t_us = 0
        self.wrench = np.zeros(4)
        self._refresh()

    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return self.t_us * 1e-6

    @property
    def state(self) -> np.ndarray:
        """Plant state (12,) in the paper's frames."""
        return self.plant.state

    def _refresh(self) -> None:
        s = self.plant.state
        self.ned: NedState = plant_to_ned(s)
        z, vz = float(s[2]), float(s[5])
        landed = z <= LANDED_ALT_M and abs(vz) < LANDED_SPEED
        roll, pitch, yaw = self.ned.euler
        tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
        self.nav = Nav(self.ned.position, self.ned.velocity, yaw, tilt, landed)

    def advance(self, until_us: int) -> None:
        """Step the world in 1 ms steps until ``t_us >= until_us``."""
        dt = STEP_US * 1e-6
        while self.t_us < until_us:
            t = self.t
            sp = self.commander.update(t, self.nav)
            self.wrench = self.autopilot.wrench(sp, self.ned, self.nav.landed, dt)
            if self.truth is not None:
                self.truth(t, self.plant.state, self.wrench)
            state = self.plant.step(self.wrench, t, dt)
            if state[2] < 0.0:
                self._ground(state)
            self.t_us += STEP_US
            self._refresh()

    def _ground(self, state: np.ndarray) -> None:
        rest = np.zeros(12)
        rest[0], rest[1], rest[8] = state[0], state[1], state[8]
        self.plant.reset(rest)
