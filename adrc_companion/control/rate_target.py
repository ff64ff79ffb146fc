"""The attitude target an autopilot builds from body-rate setpoints, as the companion models it.

ArduCopter does not track a body-rate setpoint with its rate loop alone: in GUIDED
(ModeGuided::angle_control_run -> AC_AttitudeControl::input_rate_bf_roll_pitch_yaw_rads)
it integrates the rates into its attitude target every loop and flies that target with its
attitude loop. A rates command that closes the attitude error on the *measured* attitude
(``rate_ref + K (att_ref - att)``) then puts a second integrator around the autopilot's
attitude and rate loops' lag: at K = 6/s it was unstable in yaw on ArduCopter SITL (IAE
12.8 on the helix, a growing 0.5 Hz swing). Closing it on the integrated target instead
leaves only a pure integrator inside the loop, where K only fixes the target's drift; a
slow leak (``leak`` 1/s) towards the measured attitude keeps the model from wandering off
the autopilot's own target (which it does not see) without bringing the lag back.

Angles and rates are the paper's (z-up) Euler angles and their derivatives; the body rates
for the wire come from them at the model's attitude, as the autopilot integrates them.
"""

from __future__ import annotations

import math

import numpy as np


class IntegratedTarget:
    """``reset(att)``, then per command ``advance(t, att)`` -> the modelled target, and
    ``hold(euler_rate)`` with the rate sent (held until the next command)."""

    def __init__(self, leak: float) -> None:
        self.leak = leak
        self.att: np.ndarray | None = None
        self._rate = np.zeros(3)
        self._t = 0.0

    def reset(self, att: np.ndarray, t: float) -> None:
        self.att = np.array(att, dtype=float)
        self._rate = np.zeros(3)
        self._t = t

    def advance(self, t: float, att: np.ndarray) -> np.ndarray:
        """The target at ``t``: the last rate held since the last command, plus the leak
        towards the measured ``att`` (yaw error wrapped)."""
        if self.att is None:
            self.reset(att, t)
        dt = max(t - self._t, 0.0)
        towards = np.asarray(att, dtype=float) - self.att
        towards[2] = math.atan2(math.sin(towards[2]), math.cos(towards[2]))
        self.att = self.att + dt * (self._rate + self.leak * towards)
        self.att[2] = math.atan2(math.sin(self.att[2]), math.cos(self.att[2]))
        self._t = t
        return self.att

    def hold(self, euler_rate: np.ndarray) -> None:
        self._rate = np.array(euler_rate, dtype=float)
