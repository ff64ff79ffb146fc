"""The companion on real ArduCopter SITL: tracking per output mode against the estimate and
SITL's truth, and the failsafe when the companion is killed.

One ArduCopter (``/work/shared/autopilots/arducopter-sitl``, instance ``--instance``) is
started in a fresh working folder and reused for every run asked for; the companion flies
on SERIAL0 (TCP 5760+10N); this script watches on SERIAL1 (5762+10N) as sysid 250 (it sends
no HEARTBEAT, so it never counts as the vehicle's GCS) and records SIM_STATE (truth),
ATTITUDE, LOCAL_POSITION_NED and HEARTBEAT.

  python benchmarks/ardupilot_sitl.py --runs attitude rates thrust [--out runs/ap-bench]
  python benchmarks/ardupilot_sitl.py --runs kill --gcs-failsafe land
  python benchmarks/ardupilot_sitl.py --runs attitude --pythonpath /tmp/main   # "before"

Run names: ``attitude`` / ``rates`` (GUID_OPTIONS 0: thrust field = climb rate),
``thrust`` (attitude output, GUID_OPTIONS 8), ``rates-thrust``; ``kill``: fly the helix,
``kill -9`` the companion ``--kill-after`` s into it and watch ``--watch`` s (``--gcs-failsafe``
goes to this run only); ``hold``: a NaN command 5 s into the helix, the companion's hold
(exit 4), then ``--watch`` s of what the vehicle does.
Prints one JSON document per run and writes ``summary.json`` in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from pymavlink import mavutil

SITL = "/work/shared/autopilots/arducopter-sitl"
EARTH_R = 6378137.0
RUNS = {
    "attitude": ("attitude", 0),
    "rates": ("rates", 0),
    "thrust": ("attitude", 8),
    "rates-thrust": ("rates", 8),
    "kill": ("attitude", 0),
    "hold": ("attitude", 0),
}


class Monitor(threading.Thread):
    """Reads SERIAL1 in the background: truth (SIM_STATE), estimate, modes."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(url, source_system=250, source_component=190)
        self.lock = threading.Lock()
        self.t_ms = 0
        self.truth: list[tuple] = []  # (t_s, wall, lat, lon, alt)
        self.estimate: list[tuple] = []  # (t_s, wall, x, y, z)
        self.modes: list[tuple] = []  # (wall, custom_mode, armed)
        self.origin: tuple | None = None
        self.params: dict[str, float] = {}
        self.texts: list[tuple] = []
        self.stop = False

    def run(self) -> None:
        while not self.stop:
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            kind, now = m.get_type(), time.monotonic()
            with self.lock:
                if kind == "ATTITUDE":
                    self.t_ms = m.time_boot_ms
                elif kind == "SIM_STATE":
                    # lat_int/lon_int (degE7) where the dialect has them, else the float fields
                    lat = getattr(m, "lat_int", 0) * 1e-7 or m.lat
                    lon = getattr(m, "lon_int", 0) * 1e-7 or m.lon
                    if abs(lat) > 1000.0:  # SITL's float fields in degE7
                        lat, lon = lat * 1e-7, lon * 1e-7
                    self.truth.append((self.t_ms * 1e-3, now, lat, lon, m.alt))
                elif kind == "LOCAL_POSITION_NED":
                    self.estimate.append((m.time_boot_ms * 1e-3, now, m.x, m.y, m.z))
                elif kind == "HEARTBEAT" and m.get_srcComponent() == 1:
                    armed = bool(m.base_mode & 128)
                    if not self.modes or self.modes[-1][1:] != (m.custom_mode, armed):
                        self.modes.append((now, m.custom_mode, armed))
                elif kind == "GPS_GLOBAL_ORIGIN":
                    self.origin = (m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3)
                elif kind == "PARAM_VALUE":
                    self.params[m.param_id] = m.param_value
                elif kind == "STATUSTEXT":
                    self.texts.append((now, m.text))

    def command(self, cmd: int, *p: float) -> None:
        p = [*p, *[0.0] * (7 - len(p))]
        self.conn.mav.command_long_send(1, 1, cmd, 0, *p)

    def interval(self, msg_id: int, hz: float) -> None:
        self.command(511, msg_id, 1e6 / hz)

    def set_param(self, name: str, value: float) -> None:
        self.params.pop(name, None)
        for _ in range(10):
            self.conn.mav.param_set_send(1, 1, name.encode(), value, 9)
            t0 = time.monotonic()
            while time.monotonic() - t0 < 0.5:
                if self.params.get(name) == value:
                    return
                time.sleep(0.02)
        raise RuntimeError(f"could not set {name}")

    def truth_ned(self) -> np.ndarray:
        """(t_s, wall, north, east, down) relative to the EKF origin."""
        lat0, lon0, alt0 = self.origin
        with self.lock:
            a = np.array(self.truth, dtype=float)
        if not len(a):
            return np.zeros((0, 5))
        north = np.radians(a[:, 2] - lat0) * EARTH_R
        east = np.radians(a[:, 3] - lon0) * EARTH_R * math.cos(math.radians(lat0))
        down = -(a[:, 4] - alt0)
        return np.column_stack([a[:, 0], a[:, 1], north, east, down])


def start_sitl(instance: int, workdir: Path) -> subprocess.Popen:
    log = open(workdir / "sitl.log", "wb")
    return subprocess.Popen(
        [SITL, "-I", str(instance), "-w", str(workdir / "ap")], stdout=log, stderr=log,
        start_new_session=True,
    )  # fmt: skip


def wait_ready(mon: Monitor, timeout: float = 90.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for mid, hz in ((33, 2), (30, 50), (32, 50), (108, 50)):
            mon.interval(mid, hz)
        mon.command(512, 49)  # GPS_GLOBAL_ORIGIN
        time.sleep(2.0)
        if mon.origin is not None and mon.estimate and mon.truth:
            return
    raise RuntimeError("ArduCopter did not get an EKF origin in time")


def truth_offset(mon: Monitor) -> np.ndarray:
    """Estimate - truth on the ground (the EKF's and SITL's altitude references differ)."""
    tr = mon.truth_ned()[-20:, 2:].mean(axis=0)
    with mon.lock:
        est = np.array(mon.estimate[-20:], dtype=float)[:, 2:].mean(axis=0)
    return est - tr


def fly(args, name: str, mon: Monitor, out: Path, offset: np.ndarray) -> dict:
    output, guid = RUNS[name]
    mon.set_param("GUID_OPTIONS", guid)
    folder = out / name
    cmd = [
        sys.executable, "-m", "adrc_companion.cli", "fly",
        "--connect", f"tcp:127.0.0.1:{5760 + 10 * args.instance}", "--autopilot", "ardupilot",
        "--trajectory", args.trajectory, "--output", output, "--rate", str(args.rate),
        "--log", str(folder), *args.extra,
    ]  # fmt: skip
    if args.gcs_failsafe and name == "kill":
        cmd += ["--gcs-failsafe", args.gcs_failsafe]
    if name == "hold":  # a persistent fault 5 s into the helix: the companion asks to hold
        cmd += ["--inject-nan-at", "5"]
    print(" ".join(cmd), flush=True)
    t_start = time.monotonic()
    env = dict(os.environ)
    if args.pythonpath:  # another checkout of the companion (e.g. main, for "before" figures)
        env["PYTHONPATH"] = str(args.pythonpath)
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    )
    lines: list[str] = []
    killed_at = None
    kill_pos = None
    for line in proc.stdout:
        lines.append(line.rstrip())
        print("  " + line.rstrip(), flush=True)
        if name == "kill" and line.startswith("adrc-companion: flying"):
            time.sleep(args.kill_after)
            kill_pos = mon.truth_ned()[-1, 2:].copy()
            killed_at = time.monotonic()
            os.kill(proc.pid, signal.SIGKILL)
            print(f"  -- kill -9 {proc.pid}", flush=True)
            break
    proc.wait()
    if name == "hold":
        killed_at, kill_pos = time.monotonic(), mon.truth_ned()[-1, 2:].copy()
    result: dict = {"run": name, "output": output, "guid_options": guid, "exit": proc.returncode}
    if name in ("kill", "hold"):
        result.update(watch_failsafe(args, mon, killed_at, kill_pos))
        return result
    if not (folder / "metrics.json").exists():  # refused (exit 2) or failed before flying
        result["message"] = lines[-1] if lines else ""
        return result
    np.save(folder / "truth_ned.npy", mon.truth_ned())
    metrics = json.loads((folder / "metrics.json").read_text())
    log = np.load(folder / "log.npz")
    seg = np.load(folder / "segment.npy")
    track = seg == "track"
    t = log["t"][track]
    ref = log["reference"][track][:, :3]  # paper frame: x north, y west, z up
    tr = mon.truth_ned()
    tr = tr[(tr[:, 0] >= t[0] - 0.1) & (tr[:, 0] <= t[-1] + 0.1)]
    truth_paper = np.column_stack([tr[:, 2], -tr[:, 3], -tr[:, 4]]) + offset * [1, -1, -1]
    ti = np.column_stack([np.interp(t, tr[:, 0], truth_paper[:, i]) for i in range(3)])
    err_truth = np.linalg.norm(ti - ref, axis=1)
    sp = log["setpoint"][track][:, 1:3]
    chatter = np.sqrt(np.mean(np.sum(np.diff(sp, axis=0) ** 2, axis=1)))
    dt = np.diff(t)
    osc = metrics["attitude_oscillation"]
    result.update(
        {
            "rms_est_m": metrics["rms_error_m"],
            "max_est_m": metrics["max_error_m"],
            "rms_truth_m": float(np.sqrt(np.mean(err_truth**2))),
            "max_truth_m": float(err_truth.max()),
            "attitude_oscillation_rad": osc.get("amplitude_rad"),
            "oscillation_hz": osc.get("frequency_hz"),
            "chatter_rms_rad": float(chatter),
            "yaw_iae": metrics["iae"]["psi"] if isinstance(metrics["iae"], dict) else None,
            "iae": metrics["iae"],
            "sample_dt_ms": dict(zip(*(a.tolist() for a in np.unique(
                np.round(dt * 1e3, 1), return_counts=True)), strict=True)),
            "rate_hz": float(1.0 / np.mean(dt)),
            "wall_s": time.monotonic() - t_start,
        }
    )  # fmt: skip
    return result


def mode_name(m: int) -> str:
    return {0: "STABILIZE", 4: "GUIDED", 5: "LOITER", 6: "RTL", 9: "LAND", 17: "BRAKE",
            21: "SMART_RTL"}.get(m, str(m))  # fmt: skip


def watch_failsafe(args, mon: Monitor, killed_at: float, kill_pos: np.ndarray) -> dict:
    t_end = killed_at + args.watch
    while time.monotonic() < t_end:
        time.sleep(0.5)
        with mon.lock:
            last = mon.modes[-1] if mon.modes else None
        if last is not None and not last[2] and time.monotonic() - last[0] > 2.0:
            break  # disarmed on the ground
    tr = mon.truth_ned()
    after = tr[tr[:, 1] >= killed_at]
    horiz = np.linalg.norm(after[:, 2:4] - kill_pos[:2], axis=1)
    with mon.lock:
        modes = [(round(w - killed_at, 2), mode_name(m), a) for w, m, a in mon.modes
                 if w >= killed_at - 1.0]  # fmt: skip
        texts = [(round(w - killed_at, 2), s) for w, s in mon.texts if w >= killed_at]
    first_change = next((w for w, m, _a in modes if w > 0 and m != "GUIDED"), None)
    return {
        "modes_after_kill": modes,
        "texts_after_kill": texts[:12],
        "time_to_failsafe_s": first_change,
        "drift_max_m": float(horiz.max()) if len(horiz) else None,
        "drift_final_m": float(horiz[-1]) if len(horiz) else None,
        "height_final_m": float(-after[-1, 4]) if len(after) else None,
        "watched_s": float(after[-1, 1] - killed_at) if len(after) else None,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", nargs="+", choices=list(RUNS), default=["attitude"])
    p.add_argument("--instance", type=int, default=1)
    p.add_argument("--trajectory", default="helix")
    p.add_argument("--rate", type=float, default=500.0)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--gcs-failsafe", default=None)
    p.add_argument("--kill-after", type=float, default=5.0)
    p.add_argument("--watch", type=float, default=40.0)
    p.add_argument("--pythonpath", type=Path, default=None, help="fly this checkout")
    p.add_argument("--extra", nargs=argparse.REMAINDER, default=[], help="more fly options")
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="ap-bench-"))
    out.mkdir(parents=True, exist_ok=True)
    sitl = start_sitl(args.instance, out)
    print(f"arducopter-sitl pid {sitl.pid}, folder {out}", flush=True)
    results = []
    try:
        time.sleep(3.0)
        mon = Monitor(f"tcp:127.0.0.1:{5762 + 10 * args.instance}")
        mon.start()
        wait_ready(mon)
        time.sleep(5.0)
        offset = truth_offset(mon)
        print(f"estimate - truth on the ground (NED): {offset.round(3).tolist()}", flush=True)
        for name in args.runs:
            result = fly(args, name, mon, out, offset)
            print(json.dumps(result), flush=True)
            results.append(result)
            time.sleep(3.0)
        mon.stop = True
    finally:
        os.killpg(sitl.pid, signal.SIGINT)
        try:
            sitl.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(sitl.pid, signal.SIGTERM)
            sitl.wait(10)
    (out / "summary.json").write_text(json.dumps(results, indent=2) + "\n")
    print(f"summary: {out / 'summary.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
