"""PX4 SIH: the inner loop the companion's position loop sees, and PX4's own helix beside it.

Four subcommands (docs/tuning.md, "Real autopilots: the inner loop"):

``identify RUN [RUN ...]``
    Fits ``attitude = e^(-L s) / (tau s + 1) * command`` (roll and pitch) to a run folder's
    ``log.csv``: the attitude setpoint sent against the attitude in the ODOMETRY that came
    back, so the fit holds everything between the companion and the state it sees (link,
    PX4's attitude and rate loops, SIH, EKF2). Least squares over a grid of L and tau, on a
    4 ms grid.
``steps --connect udpin:0.0.0.0:14541 --out DIR``
    Climbs to 2 m in OFFBOARD attitude mode (SET_ATTITUDE_TARGET at 100 Hz, thrust from
    a height P-D about MPC_THR_HOVER), then commands roll and pitch square waves of
    +-0.1 rad (0.8 s per level) and lands; fits the same model to the ATTITUDE messages
    (asked at 250 Hz) against the commands, per axis. Writes ``steps.json``, ``steps.npz``.
``own --connect udpin:0.0.0.0:14541 --out DIR [--trajectory helix|hover]``
    Flies the same helix (Eq. 66, from its first point, after a climb there; or the hover
    at 1 m) with PX4's own position controller: SET_POSITION_TARGET_LOCAL_NED with
    position, velocity and acceleration at 50 Hz, then lands. Writes ``own.json`` (rms and
    max against the estimate, LOCAL_POSITION_NED) and ``own.npz``.
``truth ULOG_OR_LOG_DIR RUN_OR_OWN_DIR``
    Error against SIH's truth (``vehicle_local_position_groundtruth``) and the estimate's
    own error over the tracking of a companion run folder or an ``own`` folder, from the
    ULog of that flight (a folder: the ULog in it, searched recursively, that covers the
    run; PX4's clock in both).

Needs ``pyulog`` and ``scipy`` (not the package's dependencies). Run with MAVLINK20=1.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from adrc_companion.frames import quat_from_euler

os.environ.setdefault("MAVLINK20", "1")


def _first_order_delay(cmd: np.ndarray, meas: np.ndarray, dt: float) -> tuple[float, float, float]:
    from scipy.signal import lfilter

    best = (math.inf, 0.0, 0.0)
    for k in range(0, int(0.3 / dt)):
        delayed = np.concatenate([np.full(k, cmd[0]), cmd[: len(cmd) - k]])
        for tau in np.arange(0.01, 0.4, 0.005):
            a = math.exp(-dt / tau)
            model = lfilter([1 - a], [1, -a], delayed, zi=[a * meas[0]])[0]
            err = float(np.sqrt(np.mean((model - meas) ** 2)))
            if err < best[0]:
                best = (err, k * dt, float(tau))
    return best


def identify(runs: list[str]) -> None:
    dt = 0.004
    for run in runs:
        d = np.genfromtxt(Path(run) / "log.csv", delimiter=",", names=True)
        t = d["t_s"]
        grid = np.arange(t[0], t[-1], dt)
        # FRD roll = the paper's phi, FRD pitch = -theta (docs/architecture.md, frames).
        for axis, cmd, meas in (
            ("roll", d["sp_roll_rad"], d["phi_rad"]),
            ("pitch", -d["sp_pitch_rad"], d["theta_rad"]),
        ):
            c, y = np.interp(grid, t, cmd), np.interp(grid, t, meas)
            err, delay, tau = _first_order_delay(c, y, dt)
            print(
                f"{run} {axis}: delay {delay:.3f} s, tau {tau:.3f} s, fit rms {err:.4f} rad "
                f"of {np.std(y):.4f} rad"
            )


def steps(url: str, out: Path) -> None:
    from pymavlink import mavutil

    out.mkdir(parents=True, exist_ok=True)
    m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    m.wait_heartbeat(timeout=30)
    cmd = m.mav.command_long_send
    cmd(m.target_system, m.target_component, 511, 0, 30, 4000, 0, 0, 0, 0, 0)  # ATTITUDE
    cmd(m.target_system, m.target_component, 511, 0, 32, 20000, 0, 0, 0, 0, 0)
    hover, amp, half = 0.5, 0.1, 0.8
    start = time.monotonic()
    z = vz = 0.0
    yaw, sent, att, phase, t_phase = None, [], [], "idle", 0.0
    while True:
        now = time.monotonic() - start
        while (
            msg := m.recv_match(type=["ATTITUDE", "LOCAL_POSITION_NED"], blocking=False)
        ) is not None:
            if msg.get_type() == "ATTITUDE":
                yaw = msg.yaw if yaw is None else yaw
                att.append((msg.time_boot_ms / 1e3, now, msg.roll, msg.pitch))
            else:
                z, vz = msg.z, msg.vz
        roll = pitch = 0.0
        if phase == "idle" and now > 1.5:
            cmd(m.target_system, m.target_component, 176, 0, 1, 6, 0, 0, 0, 0, 0)
            cmd(m.target_system, m.target_component, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            phase, t_phase = "climb", now
        elif phase == "climb" and now - t_phase > 8.0:
            phase, t_phase = "roll", now
        elif phase in ("roll", "pitch"):
            k = int((now - t_phase) / half)
            level = (0.0, amp, -amp, amp, -amp, 0.0)[min(k, 5)]
            roll, pitch = (level, 0.0) if phase == "roll" else (0.0, level)
            if k >= 6:
                if phase == "pitch":
                    cmd(m.target_system, m.target_component, 21, 0, 0, 0, 0, 0, 0, 0, 0)
                    break
                phase, t_phase = "pitch", now
        thrust = 0.0 if phase == "idle" else min(max(hover + 0.08 * (z + 2.0) + 0.1 * vz, 0.1), 0.9)
        q = quat_from_euler(roll, pitch, yaw or 0.0).tolist()
        m.mav.set_attitude_target_send(
            0, m.target_system, m.target_component, 7, q, 0, 0, 0, thrust
        )
        sent.append((now, roll, pitch))
        time.sleep(0.01)
    a, c = np.array(att), np.array(sent)
    dt = 0.004
    res = {}
    for axis, j in (("roll", 1), ("pitch", 2)):
        keep = np.abs(c[:, j]) > 0  # the square wave's span
        t0, t1 = c[keep, 0][0] - half, c[keep, 0][-1] + half
        grid = np.arange(t0, t1, dt)
        # Each ATTITUDE is placed at its arrival (the companion's view); the setpoint at its send.
        cmd_u = c[np.searchsorted(c[:, 0], grid, side="right") - 1, j]
        meas = np.interp(grid, a[:, 1], a[:, 1 + j])
        err, delay, tau = _first_order_delay(cmd_u, meas, dt)
        res[axis] = {
            "delay_s": delay,
            "tau_s": tau,
            "fit_rms_rad": err,
            "signal_rms_rad": float(np.std(meas)),
        }
    np.savez(out / "steps.npz", attitude=a, sent=c)
    (out / "steps.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res))
    time.sleep(15)


def _helix_ned(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 66 in NED (x north, y east, z down): position, velocity, acceleration."""
    w = math.pi / 10.0
    c, s = math.cos(w * t), math.sin(w * t)
    pos = np.array([0.5 * c, -0.5 * s, -(0.8 + t / 20.0)])
    vel = np.array([-0.5 * w * s, -0.5 * w * c, -0.05])
    acc = np.array([-0.5 * w * w * c, 0.5 * w * w * s, 0.0])
    return pos, vel, acc


def _hover_ned(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``--trajectory hover``: (0, 0, 1 m up) in NED, at rest."""
    return np.array([0.0, 0.0, -1.0]), np.zeros(3), np.zeros(3)


def own(url: str, out: Path, duration: float, climb: float, trajectory: str) -> None:
    from pymavlink import mavutil

    out.mkdir(parents=True, exist_ok=True)
    m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
    m.wait_heartbeat(timeout=30)
    m.mav.command_long_send(
        m.target_system, m.target_component, 511, 0, 32, 20000, 0, 0, 0, 0, 0
    )  # LOCAL_POSITION_NED at 50 Hz
    yaw = -math.pi / 3.0  # Eq. 65's yaw (pi/3 about +z up) in NED
    start = time.monotonic()
    path = _helix_ned if trajectory == "helix" else _hover_ned
    rows, t_track0, phase = [], None, "idle"

    def send(pos, vel, acc) -> None:
        m.mav.set_position_target_local_ned_send(
            0, m.target_system, m.target_component, 1, 0, *pos, *vel, *acc, yaw, 0.0
        )

    while True:
        now = time.monotonic() - start
        if phase in ("idle", "climb"):
            p0, _, _ = path(0.0)
            send(p0, np.zeros(3), np.zeros(3))
            if phase == "idle" and now > 1.5:
                m.mav.command_long_send(
                    m.target_system, m.target_component, 176, 0, 1, 6, 0, 0, 0, 0, 0
                )  # OFFBOARD
                m.mav.command_long_send(
                    m.target_system, m.target_component, 400, 0, 1, 0, 0, 0, 0, 0, 0
                )  # arm
                phase, t_climb = "climb", now
            elif phase == "climb" and now - t_climb > climb:
                phase, t_track0 = "track", now
        elif phase == "track":
            tau = now - t_track0
            if tau > duration:
                m.mav.command_long_send(
                    m.target_system, m.target_component, 21, 0, 0, 0, 0, 0, 0, 0, 0
                )  # NAV_LAND
                break
            send(*path(tau))
        while (msg := m.recv_match(type="LOCAL_POSITION_NED", blocking=False)) is not None:
            if phase == "track":
                tau = now - t_track0
                rows.append((msg.time_boot_ms / 1e3, tau, msg.x, msg.y, msg.z))
        time.sleep(0.02)
    a = np.array(rows)
    ref = np.array([path(t)[0] for t in a[:, 1]])
    err = np.linalg.norm(a[:, 2:5] - ref, axis=1)
    res = {
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
        "max_error_m": float(err.max()),
        "samples": len(a),
        "px4_t0_s": float(a[0, 0] - a[0, 1]),
    }
    np.savez(out / "own.npz", t_px4=a[:, 0], tau=a[:, 1], pos=a[:, 2:5], ref=ref)
    (out / "own.json").write_text(json.dumps(res, indent=2))
    print(json.dumps(res))
    time.sleep(15)  # let it land before the next flight


def truth(ulog: str, run: str) -> None:
    from pyulog import ULog

    r = Path(run)
    if (r / "own.npz").exists():
        o = np.load(r / "own.npz")
        t, ref = o["t_px4"], o["ref"]
    else:
        lg = np.load(r / "log.npz")
        seg = np.load(r / "segment.npy", allow_pickle=True)
        keep = np.asarray(seg) == "track"
        t = lg["t"][keep]
        ref = lg["reference"][keep, :3] * np.array([1.0, -1.0, -1.0])  # world -> NED
    files = sorted(Path(ulog).rglob("*.ulg")) if Path(ulog).is_dir() else [Path(ulog)]
    for f in files:
        u = ULog(str(f), ["vehicle_local_position", "vehicle_local_position_groundtruth"])
        d = {x.name: x.data for x in u.data_list}
        est, gt = d["vehicle_local_position"], d["vehicle_local_position_groundtruth"]
        ts, tg = est["timestamp"] / 1e6, gt["timestamp"] / 1e6
        if tg[0] <= t[0] and t[-1] <= tg[-1]:
            break
    else:
        raise SystemExit(f"no ULog in {ulog} covers {run}")
    e = np.stack([np.interp(t, ts, est[k]) for k in "xyz"], -1)
    g = np.stack([np.interp(t, tg, gt[k]) for k in "xyz"], -1)
    res = {}
    for name, a, b in (("vs_estimate", e, ref), ("vs_truth", g, ref), ("estimate_vs_truth", e, g)):
        err = np.linalg.norm(a - b, axis=1)
        res[name] = {
            "rms_m": float(np.sqrt(np.mean(err**2))),
            "max_m": float(err.max()),
            "rms_vertical_m": float(np.sqrt(np.mean((a[:, 2] - b[:, 2]) ** 2))),
        }
    print(json.dumps(res, indent=2))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("identify").add_argument("runs", nargs="+")
    st = sub.add_parser("steps")
    st.add_argument("--connect", default="udpin:0.0.0.0:14541")
    st.add_argument("--out", type=Path, required=True)
    o = sub.add_parser("own")
    o.add_argument("--connect", default="udpin:0.0.0.0:14541")
    o.add_argument("--out", type=Path, required=True)
    o.add_argument("--duration", type=float, default=20.0)
    o.add_argument("--climb", type=float, default=10.0, help="s to reach the first point")
    o.add_argument("--trajectory", choices=("helix", "hover"), default="helix")
    t = sub.add_parser("truth")
    t.add_argument("ulog")
    t.add_argument("run")
    a = ap.parse_args(argv)
    if a.cmd == "identify":
        identify(a.runs)
    elif a.cmd == "steps":
        steps(a.connect, a.out)
    elif a.cmd == "own":
        own(a.connect, a.out, a.duration, a.climb, a.trajectory)
    else:
        truth(a.ulog, a.run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
