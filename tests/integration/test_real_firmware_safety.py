"""The companion's safety cases against real firmware: PX4 1.15 SIH and ArduCopter 4.5.7 SITL
(``../shared/autopilots``; marker ``autopilot``, required in CI as in test_real_firmware.py).

* SIGINT in flight: the companion lands the vehicle (NAV_LAND / LAND), the autopilot's land
  detector disarms it, the companion exits 0 saying so.
* kill -9 in flight: the autopilot's own failsafe takes the vehicle and lands it without
  RC. PX4: ``--offboard-loss land`` (COM_OBL_RC_ACT = 4; its default, Position mode, needs
  a pilot). ArduCopter has no offboard-loss failsafe in GUIDED: ``--gcs-failsafe land``
  makes the companion the vehicle's GCS (SYSID_MYGCS, FS_GCS_ENABLE), whose lost HEARTBEAT
  lands it.
* Started before PX4 is ready (the companion launched with the firmware): it waits, naming
  what is missing, and flies once the pre-arm checks pass.

A fresh PX4 for each case (its EKF2 can fail the pre-arm checks for minutes after a flight);
one ArduCopter for its two cases, in order. Measured figures: docs/companion.md,
"The real firmware in the tests".
"""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import firmware
import pytest
from companion_helpers import Companion, finish, run_companion, stop, wait_line

pytestmark = [pytest.mark.autopilot, pytest.mark.network, pytest.mark.slow]

FLIGHT_TIMEOUT_S = 300.0
MAV_MODE_FLAG_SAFETY_ARMED = 128
PX4_AUTO_LAND = (4, 6)
COPTER_LAND = 9
#: After a kill -9: the failsafe must act within this many s (PX4 COM_OF_LOSS_T 1 s;
#: ArduCopter FS_GCS_TIMEOUT 3 s with GUID_TIMEOUT 3 s) and the vehicle be down and
#: disarmed within this many.
FAILSAFE_WITHIN_S, DISARMED_WITHIN_S = 8.0, 60.0


@pytest.fixture(scope="module")
def booting(tmp_path_factory):
    """A PX4 for each of SIGINT and kill -9, one ArduCopter for both, booting together."""
    wanted = [("px4", "sigint"), ("px4", "kill"), ("arducopter", None)]
    with firmware.booted(wanted, tmp_path_factory.mktemp("firmware-safety")) as boots:
        yield boots


def _firmware(booting, kind: str, case: str) -> firmware.Firmware:
    firmware.require(kind)
    return booting[kind, case if kind == "px4" else None].get()


def _companion(fw: firmware.Firmware, folder: Path, *extra: str) -> Companion:
    return Companion(
        "fly", "--connect", fw.url, "--output", "attitude", "--trajectory", "helix",
        "--duration", "40", "--rate", "250", "--log", str(folder), *extra,
    )  # fmt: skip


def _mode(kind: str, hb) -> tuple[int, int] | int:
    if kind == "px4":
        return (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF
    return hb.custom_mode


def _watch_until_disarmed(fw: firmware.Firmware, since: float) -> dict:
    """Heartbeats after the companion is gone: when the mode first changed to the landing
    mode, and when the vehicle disarmed (s after ``since``; None if not in the bound)."""
    land = PX4_AUTO_LAND if fw.kind == "px4" else COPTER_LAND
    seen: dict = {"land_s": None, "disarmed_s": None, "modes": []}
    while time.monotonic() - since < DISARMED_WITHIN_S:
        hb = fw.heartbeat(3.0)
        if hb is None:
            continue
        now = time.monotonic() - since
        mode = _mode(fw.kind, hb)
        if not seen["modes"] or seen["modes"][-1][1] != mode:
            seen["modes"].append((round(now, 1), mode))
        if mode == land and seen["land_s"] is None:
            seen["land_s"] = now
        if not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED:
            seen["disarmed_s"] = now
            return seen
    return seen


@pytest.mark.parametrize("kind", ["px4", "arducopter"])
def test_sigint_lands_and_the_autopilot_disarms(booting, kind, tmp_path):
    fw = _firmware(booting, kind, "sigint")
    proc = _companion(fw, tmp_path / "run")
    seen: list[str] = []
    try:
        assert wait_line(proc, "flying:", FLIGHT_TIMEOUT_S, seen), "\n".join(seen)
        time.sleep(8.0)  # into the helix, well off the ground
        proc.send_signal(signal.SIGINT)
        code = finish(proc, 90.0, seen)
    finally:
        stop(proc)
    text = "\n".join(seen)
    assert code == 0, f"{text[-3000:]}\n--- {kind} console:\n{fw.console_tail()}"
    assert "SIGINT: landing" in text and "landed and disarmed" in text, text[-2000:]
    hb = fw.heartbeat(10.0)
    assert hb is not None and not hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED


@pytest.mark.parametrize("kind", ["px4", "arducopter"])
def test_kill9_the_autopilots_failsafe_lands_without_rc(booting, kind, tmp_path):
    fw = _firmware(booting, kind, "kill")
    option = ("--offboard-loss", "land") if kind == "px4" else ("--gcs-failsafe", "land")
    proc = _companion(fw, tmp_path / "run", *option)
    seen: list[str] = []
    try:
        assert wait_line(proc, "flying:", FLIGHT_TIMEOUT_S, seen), "\n".join(seen)
        time.sleep(8.0)
        os.kill(proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        proc.wait(10)
    finally:
        stop(proc)
    watched = _watch_until_disarmed(fw, killed)
    print(f"{kind} kill -9: {watched}")
    text = "\n".join(seen)
    what = f"{watched}\n{text[-1500:]}\n--- {kind} console:\n{fw.console_tail()}"
    assert watched["land_s"] is not None and watched["land_s"] < FAILSAFE_WITHIN_S, what
    assert watched["disarmed_s"] is not None, what


def test_started_with_px4_it_waits_until_ready_then_flies(tmp_path):
    """The companion launched a second after PX4 itself: it waits (pre-arm checks, no
    estimate yet), names what is missing, and flies once PX4 is ready; before, it was
    refused six times and exited 1 with no reason."""
    firmware.require("px4")
    fw = firmware.start_px4(base=tmp_path, wait=False)
    try:
        time.sleep(1.0)
        code, seen = run_companion(
            "fly", "--connect", fw.url, "--output", "attitude", "--trajectory", "hover",
            "--duration", "5", "--rate", "250", "--ready-timeout", "170",
            "--log", str(tmp_path / "run"), timeout=FLIGHT_TIMEOUT_S,
        )  # fmt: skip
    finally:
        fw.stop()
    text = "\n".join(seen)
    assert code == 0, f"{text[-3000:]}\n--- console:\n{fw.console_tail()}"
    assert "waiting for the vehicle:" in text and "the vehicle is ready" in text, text
    assert text.index("the vehicle is ready") < text.index("OFFBOARD accepted"), text
