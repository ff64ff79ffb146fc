"""ArduCopter specifics: its loop's clock and the GCS failsafe that stands in
for the offboard-loss failsafe GUIDED lacks.

ArduCopter in GUIDED has no failsafe for a silent companion: after ``GUID_TIMEOUT`` (3 s)
without setpoints it levels and holds the altitude, not the position, and stays GUIDED and
armed (measured: 4.9 m of drift in 30 s). Its GCS failsafe does act, when no HEARTBEAT has
come from system ``SYSID_MYGCS`` for ``FS_GCS_TIMEOUT`` s while armed
(GCS_MAVLINK::handle_heartbeat counts any HEARTBEAT from that system id;
Copter::failsafe_gcs_check), and takes the action ``FS_GCS_ENABLE`` names. The companion's
own HEARTBEAT (1 Hz, ``Link.beat``) keeps it quiet for as long as the companion runs, so
making the companion the vehicle's GCS turns its death into a landing.
"""

from __future__ import annotations

import math

#: FS_GCS_ENABLE values by the name ``--gcs-failsafe`` takes (ArduCopter 4.x).
GCS_FAILSAFE_ACTIONS = {"rtl": 1, "smartrtl-rtl": 3, "smartrtl-land": 4, "land": 5,
                        "brake-land": 7}  # fmt: skip
#: ArduCopter's FS_GCS_TIMEOUT range (s).
GCS_TIMEOUT_RANGE = (2.0, 120.0)
FAILSAFE_PARAMS = ["SYSID_MYGCS", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "GUID_TIMEOUT"]
LOOP_RATE_PARAM = "SCHED_LOOP_RATE"


def loop_period_us(params: dict[str, float]) -> float | None:
    """ArduCopter's main loop period (µs) from SCHED_LOOP_RATE, None if unknown."""
    hz = params.get(LOOP_RATE_PARAM)
    return 1e6 / hz if hz is not None and math.isfinite(hz) and hz > 0 else None


def telemetry_rate(params: dict[str, float], wanted_hz: float) -> float:
    """The ATTITUDE + LOCAL_POSITION_NED rate to ask ArduCopter for: a whole fraction of its
    loop, no more than the loop (it cannot send faster). At every loop (400 Hz) it skips one
    in five or so (~330 Hz, ``LoopClock`` times the gaps); every other loop (200 Hz) came
    without a gap, but the 5 ms control period let the position law cycle through
    ArduCopter's attitude loop (0.072 rad at 2.5 Hz against 0.025 rad at 67 Hz at 400 Hz).
    ``wanted_hz`` when the loop rate is unknown."""
    period = loop_period_us(params)
    if period is None:
        return wanted_hz
    loop_hz = 1e6 / period
    return loop_hz / math.ceil(loop_hz / wanted_hz - 1e-9)


def failsafe_wanted(action: str, timeout_s: float, our_sysid: int) -> dict[str, float]:
    """The parameters that make ArduCopter land (or ``action``) when our HEARTBEAT stops."""
    if action not in GCS_FAILSAFE_ACTIONS:
        raise ValueError(f"--gcs-failsafe {action!r}: use one of {', '.join(GCS_FAILSAFE_ACTIONS)}")
    lo, hi = GCS_TIMEOUT_RANGE
    if not lo <= timeout_s <= hi:
        raise ValueError(f"--gcs-failsafe-timeout {timeout_s:g} out of range {lo:g}..{hi:g} s")
    return {
        "SYSID_MYGCS": float(our_sysid),
        "FS_GCS_ENABLE": float(GCS_FAILSAFE_ACTIONS[action]),
        "FS_GCS_TIMEOUT": float(timeout_s),
    }


def failsafe_state(params: dict[str, float], our_sysid: int) -> str | None:
    """Why the companion's death would trigger no failsafe, or None when it would."""
    enable = params.get("FS_GCS_ENABLE")
    mygcs = params.get("SYSID_MYGCS")
    if enable is None or mygcs is None:
        return "FS_GCS_ENABLE / SYSID_MYGCS unreadable"
    if enable == 0:
        return "FS_GCS_ENABLE = 0 (GCS failsafe off)"
    if int(mygcs) != our_sysid:
        return f"SYSID_MYGCS = {int(mygcs)}, not the companion's system id {our_sysid}"
    return None
