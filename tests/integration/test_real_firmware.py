"""The companion flown against real firmware: PX4 1.15 SIH and ArduCopter 4.5.7 SITL
(``../shared/autopilots``; marker ``autopilot``).

All boot at the start of this module, at the same time, in threads (PX4 SIH uses ~13 % of
a core, ArduCopter less), each on an instance number picked free from 3 up: a fresh PX4 for
each of its flights (after a flight its EKF2 may fail the pre-arm checks for minutes) and
one ArduCopter for its two flights in a row. Each flight: ``adrc-companion fly --output
attitude`` as a child process (connect, arm, take-off, the trajectory, land, disarm), with
its run folder's ``metrics.json`` and its ``truth`` (``adrc-companion truth``: PX4's ULog
ground truth, ArduPilot's SIM_STATE in the run's tlog).

Required or skipped: with ``ADRC_AUTOPILOTS`` set (``.ci/run`` sets it whenever
``../shared/autopilots`` exists) a missing or broken launcher FAILS these tests; without
it, a launcher absent from ``<repo>/../shared/autopilots`` skips them with the reason. A
launcher present but failing to boot fails either way.

Measured here on 2026-12-21 (2 shared cores, other vehicles running; rms of the 3-D
position error over the trajectory part; PX4 with its default position loop,
``controllers.proposed.behind_autopilot``):

| flight | rms vs estimate | rms vs truth (horizontal) | estimate - truth | cycle |
|---|---|---|---|---|
| PX4 SIH, helix 20 s | 0.099 m | 1.66 m (0.20 m) | 1.66 m (height) | 0.031 rad |
| PX4 SIH, hover 8 s | 0.119 m | 0.38 m (0.22 m) | 0.33 m | 0.033 rad |
| ArduCopter, helix 20 s | 0.032 m | 0.057 m | 0.030 m | 0.014 rad |
| ArduCopter, hover 8 s | 0.015 m | 0.039 m | 0.026 m | 0.013 rad |

With the paper's position loop PX4 cycled at 0.46-0.59 rad, 1.1-1.25 Hz (0.28-0.57 m rms).
EKF2's height leaves the truth by 0.3-2.7 m in flight, from run to run (baro and the range
sensor in the same ULog follow the truth; EKF2 does not), so PX4's height against truth is
not bounded.

Bounds asserted: PX4 rms vs estimate < 0.25 m, horizontal rms vs truth < 0.5 m, horizontal
estimate error < 0.5 m, attitude-command cycle < 0.08 rad; ArduCopter rms vs estimate
< 0.15 m, vs truth < 0.3 m, estimate - truth < 0.2 m, cycle < 0.05 rad. Both: the vehicle
truly rose >= 0.6 m above where it engaged, came back to within 0.3 m of its pre-flight
true height, and reports disarmed after the companion's exit 0.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import firmware
import pytest
from companion_helpers import run_companion

from adrc_companion.experiments.truth import TruthError, add_truth, read_ulog

pytestmark = [pytest.mark.autopilot, pytest.mark.network, pytest.mark.slow]

#: Companion bounds (s): compile (first run, ~20 s) + connect + take-off + flight + landing.
FLIGHT_TIMEOUT_S = 300.0
RATE_HZ = "250"
#: (trajectory, duration s) flown on each firmware: a PX4 each, one ArduCopter in order.
FLIGHTS = (("helix", 20.0), ("hover", 8.0))
BOUNDS = {
    # rms vs estimate, rms vs truth and estimate-truth (PX4: horizontal; AC: 3-D), cycle rad
    "px4": {"rms": 0.25, "truth_rms": 0.5, "estimate": 0.5, "cycle": 0.08},
    "arducopter": {"rms": 0.15, "truth_rms": 0.3, "estimate": 0.2, "cycle": 0.05},
}
MIN_CLIMB_M = 0.6
ULOG_WAIT_S = 20.0
LANDED_WITHIN_M = 0.3
MAV_MODE_FLAG_SAFETY_ARMED = 128


@pytest.fixture(scope="module")
def booting(tmp_path_factory):
    """The firmwares booting in parallel, a PX4 for each flight (after a flight PX4 SIH's
    EKF2 can stay failing its pre-arm checks: "height estimate not stable", "Yaw estimate
    error", for minutes) and one ArduCopter for all."""
    wanted = [("px4", trajectory) for trajectory, _ in FLIGHTS] + [("arducopter", None)]
    with firmware.booted(wanted, tmp_path_factory.mktemp("firmware")) as boots:
        yield boots


def _firmware(booting, kind: str, trajectory: str) -> firmware.Firmware:
    firmware.require(kind)
    return booting[kind, trajectory if kind == "px4" else None].get()


def fly(fw: firmware.Firmware, folder: Path, trajectory: str, duration: float):
    return run_companion(
        "fly", "--connect", fw.url, "--output", "attitude", "--trajectory", trajectory,
        "--duration", str(duration), "--rate", RATE_HZ, "--log", str(folder),
        timeout=FLIGHT_TIMEOUT_S,
    )  # fmt: skip


def ulog_of(fw: firmware.Firmware, folder: Path) -> Path:
    """The ULog of ``fw`` covering the run in ``folder`` (the newest that does). PX4 logs
    from boot to the first disarm, then from each arming to its disarm; its logger closes
    a flight's file a moment after the disarm, so wait for it (bounded)."""
    import time

    import numpy as np

    with np.load(folder / "log.npz") as z:
        t0, t1 = float(z["t"][0]), float(z["t"][-1])
    spans = []
    deadline = time.monotonic() + ULOG_WAIT_S
    while True:
        spans = []
        for path in reversed(fw.ulogs()):
            try:
                truth = read_ulog(path)
            except TruthError as exc:  # still being written
                spans.append((path.name, str(exc)[:80]))
                continue
            spans.append((path.name, f"{truth.t[0]:.1f}..{truth.t[-1]:.1f}"))
            # A ULog after the first starts at the arming, ~1 s after the first row (the
            # setpoints stream before OFFBOARD and arming); the track rows must be covered.
            if truth.t[0] <= t0 + 5.0 and truth.t[-1] >= t1:
                return path
        if time.monotonic() > deadline:
            break
        time.sleep(1.0)
    raise AssertionError(f"no ULog in {fw.workdir / 'log'} covers {t0:.1f}..{t1:.1f} s: {spans}")


@pytest.mark.parametrize("kind", ["px4", "arducopter"])
@pytest.mark.parametrize(("trajectory", "duration"), FLIGHTS)
def test_fly_real_firmware(booting, kind, trajectory, duration, tmp_path):
    fw = _firmware(booting, kind, trajectory)
    assert fw.alive(), f"{kind} died before the flight:\n{fw.console_tail()}"
    folder = tmp_path / f"{kind}-{trajectory}"
    code, seen = fly(fw, folder, trajectory, duration)
    text = "\n".join(seen)
    assert code == 0, f"exit {code}:\n{text[-3000:]}\n--- {kind} console:\n{fw.console_tail()}"
    assert "disarmed" in text, text[-2000:]
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["companion"]["autopilot"] == ("px4" if kind == "px4" else "ardupilot")

    truth = add_truth(folder, ulog_of(fw, folder) if kind == "px4" else None)
    saved = json.loads((folder / "metrics.json").read_text())["truth"]
    assert saved == json.loads(json.dumps(truth))
    summary = {
        "rms": metrics["rms_error_m"], "truth_rms": truth["rms_error_m"],
        "truth_axes": truth["rms_error_axis_m"], "estimate": truth["estimate_rms_m"],
        "estimate_axes": truth["estimate_rms_axis_m"], "height": truth["height_m"],
        "clock": truth["clock_check_m"], "osc": metrics["attitude_oscillation"],
    }  # fmt: skip
    print(f"{kind} {trajectory}: {json.dumps(summary)}")

    b = BOUNDS[kind]
    assert truth["rows_covered"] >= 0.95 * truth["rows"] > 0, truth
    assert metrics["rms_error_m"] < b["rms"], summary
    assert metrics["attitude_oscillation"]["amplitude_rad"] < b["cycle"], summary
    h = truth["height_m"]
    # From the truth before the flight (ArduCopter's NAV_TAKEOFF climbs before the first row).
    assert h["max"] - h["source_first"] >= MIN_CLIMB_M, f"never climbed (truth): {summary}"
    assert abs(h["source_last"] - h["source_first"]) < LANDED_WITHIN_M, f"not down: {summary}"
    ex, ey, _ = truth["rms_error_axis_m"]
    if kind == "px4":
        # The run's t is PX4's boot clock: the logged estimate equals the ULog's own.
        assert truth["clock_check_m"] < 0.05, summary
        assert math.hypot(ex, ey) < b["truth_rms"], summary
        sx, sy, _ = truth["estimate_rms_axis_m"]
        assert math.hypot(sx, sy) < b["estimate"], summary
    else:
        assert truth["rms_error_m"] < b["truth_rms"], summary
        assert truth["estimate_rms_m"] < b["estimate"], summary

    hb = fw.heartbeat(10.0)
    assert hb is not None, f"{kind}: no HEARTBEAT after the flight"
    assert not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED, f"{kind} still armed after exit 0"
