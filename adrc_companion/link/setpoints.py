"""Setpoint encoding: the controller's wrench / attitude -> MAVLink messages.

Units inside are SI (N, N m, rad); normalised values exist only here.

* ``--output actuator``: SET_ACTUATOR_CONTROL_TARGET group 0 in PX4's control-group
  order, ``controls = [tau_x / FS_R, tau_y / FS_P, tau_z / FS_Y, u_T / THR_FS]`` with the
  torques in FRD (``frames.torques_frd``) and the full scales from the autopilot's
  MOCK_TRQ_FS_R/_P/_Y and MOCK_THR_FS (else the config's limits). Torques are clipped to
  [-1, 1] and throttle to [0, 1]; every clip is reported per channel (``saturated``).
* ``--output attitude``: SET_ATTITUDE_TARGET with the quaternion of the desired attitude
  (FRD -> NED) and the collective thrust normalised by ``ThrustModel``.
* ``--output rates``: SET_ATTITUDE_TARGET with ATTITUDE_IGNORE, FRD body rates + thrust.

The thrust model (``ThrustModel``) is the one PX4's hover-thrust parameter implies:
piecewise linear through (0, 0), (MPC_THR_HOVER, m g) and (1, T_max); ``T_max`` is
MOCK_THR_FS when the autopilot has it, else ``m g / MPC_THR_HOVER`` (the straight line
through the hover point). ArduPilot's MOT_THST_HOVER plays MPC_THR_HOVER's part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .. import frames

#: Commands beyond this multiple of full scale are out of the envelope, not merely saturated.
ENVELOPE_FACTOR = 1.5
#: ATTITUDE_TARGET_TYPEMASK bits.
IGNORE_RATES = 0b0000_0111
IGNORE_ATTITUDE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


@dataclass(frozen=True)
class ThrustModel:
    """Collective thrust N <-> normalised 0..1 (see the module docstring)."""

    hover: float  # normalised hover thrust (MPC_THR_HOVER)
    weight: float  # N, m g of the controller's nominal model
    full_scale: float  # N at 1

    def normalise(self, thrust: float) -> float:
        """N -> normalised, *not* clipped (the caller reports saturation)."""
        if thrust <= self.weight:
            return thrust / self.weight * self.hover
        return self.hover + (thrust - self.weight) / (self.full_scale - self.weight) * (
            1.0 - self.hover
        )

    def newtons(self, u: float) -> float:
        """Normalised -> N (inverse of ``normalise``)."""
        if u <= self.hover:
            return u / self.hover * self.weight
        return self.weight + (u - self.hover) / (1.0 - self.hover) * (self.full_scale - self.weight)


@dataclass(frozen=True)
class Normalisation:
    """Full scales of the actuator path and the thrust model of the attitude path."""

    thrust_fs: float  # N at throttle 1 (MOCK_THR_FS)
    torque_fs: tuple[float, float, float]  # N m at control 1 (MOCK_TRQ_FS_R, _P, _Y), FRD axes
    thrust: ThrustModel
    source: str = "config"

    @classmethod
    def from_params(
        cls, params: dict[str, float], weight: float, torque_max: tuple[float, float, float],
        thrust_max: float,
    ) -> Normalisation:  # fmt: skip
        """From the autopilot's parameters where present, else the config's limits."""
        hover = params.get("MPC_THR_HOVER", params.get("MOT_THST_HOVER", 0.5))
        have_mock = "MOCK_THR_FS" in params
        thrust_fs = params.get("MOCK_THR_FS", thrust_max)
        torque = tuple(
            params.get(f"MOCK_TRQ_FS_{a}", d) for a, d in zip("RPY", torque_max, strict=True)
        )
        full = thrust_fs if have_mock else weight / hover
        return cls(
            float(thrust_fs),
            (float(torque[0]), float(torque[1]), float(torque[2])),
            ThrustModel(float(hover), float(weight), float(max(full, weight * 1.0001))),
            "autopilot" if have_mock else "config",
        )

    def actuator_controls(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Wrench (paper frames) -> (controls (4,) clipped, saturated (4,) bool, in envelope)."""
        u, tx, ty, tz = wrench.tolist()
        fs = self.torque_fs
        # FLU torques -> FRD (frames.torques_frd): (tau_phi, -tau_theta, -tau_psi).
        raw = (tx / fs[0], -ty / fs[1], -tz / fs[2], u / self.thrust_fs)
        clipped = [min(max(raw[0], -1.0), 1.0), min(max(raw[1], -1.0), 1.0),
                   min(max(raw[2], -1.0), 1.0), min(max(raw[3], 0.0), 1.0)]  # fmt: skip
        saturated = np.array([c != r for c, r in zip(clipped, raw, strict=True)])
        ok = all(abs(r) <= ENVELOPE_FACTOR for r in raw)  # False for NaN and Inf too
        return np.array(clipped), saturated, ok

    def wrench_from_controls(self, controls: np.ndarray) -> np.ndarray:
        """What the vehicle applies for ``controls`` (float32 on the wire): inverse of
        ``actuator_controls`` with the same clipping (the offline round trip)."""
        c = np.asarray(np.float32(controls), dtype=float)
        c = np.clip(c, [-1.0, -1.0, -1.0, 0.0], 1.0)
        tau_frd = c[:3] * np.array(self.torque_fs)
        return np.concatenate([[c[3] * self.thrust_fs], frames.flip(tau_frd)])

    def thrust_normalised(self, thrust: float) -> tuple[float, bool, bool]:
        """N -> (normalised clipped to [0, 1], saturated, in envelope)."""
        raw = self.thrust.normalise(thrust)
        clipped = min(max(raw, 0.0), 1.0)
        ok = math.isfinite(raw) and -0.5 <= raw <= ENVELOPE_FACTOR
        return clipped, clipped != raw, ok


def actuator_message(mav, t_us: int, controls: np.ndarray, target: tuple[int, int]):
    """SET_ACTUATOR_CONTROL_TARGET naming sample ``t_us``."""
    c = np.asarray(controls, dtype=float)[:4].tolist() + [0.0] * 4
    return mav.set_actuator_control_target_encode(t_us, 0, target[0], target[1], c)


def attitude_message(mav, t_us: int, q: np.ndarray, thrust: float, target: tuple[int, int],
                     yaw_rate_frd: float | None = None):  # fmt: skip
    """SET_ATTITUDE_TARGET with a quaternion; ``time_boot_ms`` names the sample."""
    mask = IGNORE_RATES
    rates = [0.0, 0.0, 0.0]
    if yaw_rate_frd is not None:
        mask = 0b0000_0011
        rates[2] = float(yaw_rate_frd)
    return mav.set_attitude_target_encode(
        t_us // 1000, target[0], target[1], mask, [float(v) for v in q], *rates, float(thrust)
    )


def rates_message(mav, t_us: int, rates_frd: np.ndarray, thrust: float, target: tuple[int, int]):
    """SET_ATTITUDE_TARGET with body rates only (ATTITUDE_IGNORE)."""
    return mav.set_attitude_target_encode(
        t_us // 1000, target[0], target[1], IGNORE_ATTITUDE, [1.0, 0.0, 0.0, 0.0],
        *(float(v) for v in rates_frd), float(thrust),
    )  # fmt: skip
