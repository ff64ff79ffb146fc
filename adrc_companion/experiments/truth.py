"""Ground truth for a flown run: the simulator's true position against the estimate the
companion flew on and against the reference (``adrc-companion truth RUN_DIR``).

Sources:

* PX4 (SIH or any simulator that logs it): ``vehicle_local_position_groundtruth`` in the
  flight's ULog (``--ulog FILE.ulg``, read with pyulog). Its ``timestamp`` is PX4's boot
  clock in µs, the clock of ODOMETRY ``time_usec``, i.e. the run's ``t`` (s). The truth's
  NED is moved from its own reference point to the estimator's (``vehicle_local_position``
  ``ref_lat/ref_lon/ref_alt``), so both are in the frame the companion flew in. The same
  ULog's ``vehicle_local_position`` at the run's times is compared with the logged
  estimate (``clock_check_m``): millimetres when the clocks are the same.
* ArduPilot SITL (no ``--ulog``): SIM_STATE (108: lat/lon, altitude, NED velocity) from
  the run's own ``mavlink.tlog`` (the companion asks for it at 50 Hz; ArduCopter 4.5.7 sends
  it and SIMSTATE (164, no altitude) on request). Its latitude/longitude/altitude become
  NED about the EKF origin (GPS_GLOBAL_ORIGIN, also asked for). SIM_STATE has no
  timestamp: each is timed by the tlog's receive time mapped onto the autopilot's boot
  clock through the ATTITUDE messages around it (the least-delayed of each second).

Everything is written in the paper's frame (x north, y west, z up) like ``log.npz``. The
result is added to ``RUN_DIR/metrics.json`` as ``truth`` (module function
``truth_metrics``; the keys in its docstring).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: WGS-84 equatorial radius (m); the flat-earth conversions here span metres.
EARTH_RADIUS_M = 6378137.0


class TruthError(RuntimeError):
    """The truth cannot be read (message: which file, what is missing)."""


@dataclass
class Truth:
    """True positions, paper frame (x north, y west, z up), about the estimator's origin."""

    t: np.ndarray  # (n,) s, the autopilot's boot clock (the run's ``t``)
    pos: np.ndarray  # (n, 3) m
    source: str
    estimate_t: np.ndarray | None = None  # the autopilot's own estimate, for the clock check
    estimate_pos: np.ndarray | None = None

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Truth interpolated at ``t``; (positions (m, 3), bool mask of ``t`` covered)."""
        inside = (t >= self.t[0]) & (t <= self.t[-1])
        pos = np.column_stack([np.interp(t, self.t, self.pos[:, k]) for k in range(3)])
        return pos, inside


def _paper(ned: np.ndarray) -> np.ndarray:
    """NED -> the paper's world frame (x north, y west, z up)."""
    return ned * np.array([1.0, -1.0, -1.0])


def _ned_offset(lat0: float, lon0: float, alt0: float, lat: np.ndarray, lon: np.ndarray,
                alt: np.ndarray) -> np.ndarray:  # fmt: skip
    """NED (m) of (lat, lon, alt) (deg, deg, m) about (lat0, lon0, alt0), flat earth."""
    north = np.radians(lat - lat0) * EARTH_RADIUS_M
    east = np.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return np.column_stack([north, east, -(alt - alt0)])


# ---------------------------------------------------------------------------- PX4 ULog


def read_ulog(path: Path) -> Truth:
    """PX4's ``vehicle_local_position_groundtruth`` from a ULog, in the estimator's frame."""
    try:
        from pyulog import ULog
    except ImportError as exc:  # pragma: no cover - a dependency
        raise TruthError("pyulog is not installed (pip install pyulog)") from exc
    try:
        ulog = ULog(str(path), ["vehicle_local_position_groundtruth", "vehicle_local_position"])
    except (OSError, ValueError, IndexError) as exc:
        raise TruthError(f"{path}: not a readable ULog ({exc})") from exc
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    if "vehicle_local_position_groundtruth" not in topics:
        raise TruthError(
            f"{path}: no vehicle_local_position_groundtruth topic (a simulator that logs "
            "ground truth, such as PX4 SIH, writes it)"
        )
    gt = topics["vehicle_local_position_groundtruth"]
    t = gt["timestamp"] * 1e-6
    ned = np.column_stack([gt["x"], gt["y"], gt["z"]]).astype(float)
    est_t = est_pos = None
    if "vehicle_local_position" in topics:
        lp = topics["vehicle_local_position"]
        est_t = lp["timestamp"] * 1e-6
        est_pos = _paper(np.column_stack([lp["x"], lp["y"], lp["z"]]).astype(float))
        # The two topics' reference points: move the truth into the estimator's frame.
        ok_gt = np.flatnonzero(gt["xy_global"].astype(bool)) if "xy_global" in gt else []
        ok_lp = np.flatnonzero(lp["xy_global"].astype(bool)) if "xy_global" in lp else []
        if len(ok_gt) and len(ok_lp):
            i, j = ok_gt[-1], ok_lp[-1]
            offset = _ned_offset(
                float(lp["ref_lat"][j]), float(lp["ref_lon"][j]), float(lp["ref_alt"][j]),
                np.array([gt["ref_lat"][i]]), np.array([gt["ref_lon"][i]]),
                np.array([gt["ref_alt"][i]]),
            )[0]  # fmt: skip
            ned = ned + offset
    order = np.argsort(t, kind="stable")
    return Truth(t[order], _paper(ned[order]), f"ulog:{path}", est_t, est_pos)


# ---------------------------------------------------------------------------- ArduPilot tlog


def _boot_clock(wall: np.ndarray, boot: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Map receive times ``at`` (wall s) onto the autopilot's clock through pairs (wall,
    boot) of timestamped messages: per second, the least-delayed pair (the largest boot -
    wall) gives the offset, interpolated between seconds."""
    d = boot - wall
    bins = np.floor(wall - wall[0]).astype(int)
    centre, offset = [], []
    for b in np.unique(bins):
        sel = bins == b
        k = np.argmax(d[sel])
        centre.append(wall[sel][k])
        offset.append(d[sel][k])
    return at + np.interp(at, np.array(centre), np.array(offset))


def read_tlog(path: Path) -> Truth:
    """ArduPilot SITL's SIM_STATE from a tlog, NED about the EKF origin, on the boot clock."""
    from pymavlink import mavutil

    if not path.is_file():
        raise TruthError(f"{path}: no such tlog")
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    att_wall, att_boot, sim_wall, sims = [], [], [], []
    origin = home = None
    types = ["ATTITUDE", "SIM_STATE", "GPS_GLOBAL_ORIGIN", "HOME_POSITION"]
    try:
        while (msg := conn.recv_match(type=types)) is not None:
            kind = msg.get_type()
            if kind == "ATTITUDE":
                att_wall.append(msg._timestamp)
                att_boot.append(msg.time_boot_ms * 1e-3)
            elif kind == "SIM_STATE":
                lat = msg.lat_int * 1e-7 if msg.lat_int else msg.lat
                lon = msg.lon_int * 1e-7 if msg.lon_int else msg.lon
                sim_wall.append(msg._timestamp)
                sims.append((lat, lon, msg.alt))
            elif kind == "GPS_GLOBAL_ORIGIN" and origin is None:
                origin = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
            elif kind == "HOME_POSITION" and home is None:
                home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
    finally:
        conn.close()
    if not sims:
        raise TruthError(
            f"{path}: no SIM_STATE messages (ArduPilot SITL sends them on request; a real "
            "vehicle has no truth to send)"
        )
    if len(att_wall) < 2:
        raise TruthError(f"{path}: too few ATTITUDE messages to time SIM_STATE by")
    ref = origin or home
    if ref is None:
        raise TruthError(f"{path}: neither GPS_GLOBAL_ORIGIN nor HOME_POSITION (the EKF origin)")
    s = np.array(sims, dtype=float)
    t = _boot_clock(np.array(att_wall), np.array(att_boot), np.array(sim_wall))
    ned = _ned_offset(*ref, s[:, 0], s[:, 1], s[:, 2])
    order = np.argsort(t, kind="stable")
    which = "GPS_GLOBAL_ORIGIN" if origin else "HOME_POSITION"
    return Truth(t[order], _paper(ned[order]), f"tlog:{path} (SIM_STATE about {which})")


# ---------------------------------------------------------------------------- metrics


def _rms(v: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(v**2))) if v.size else None


def _norm_rms_max(d: np.ndarray) -> tuple[float | None, float | None]:
    if not len(d):
        return None, None
    n = np.linalg.norm(d, axis=1)
    return float(np.sqrt(np.mean(n**2))), float(n.max())


def truth_metrics(run_dir: Path, truth: Truth) -> dict:
    """The ``truth`` section of ``metrics.json`` for ``run_dir`` (log.npz, segment.npy).

    Keys: ``source``; ``rows``/``rows_covered`` (track rows, and those inside the truth's
    time span); against the reference over the trajectory (segment "track", as
    ``rms_error_m``): ``rms_error_m``, ``max_error_m``, ``rms_error_axis_m`` (x, y, z);
    the estimate the companion flew on against truth: ``estimate_rms_m``,
    ``estimate_max_m``, ``estimate_rms_axis_m``, ``estimate_mean_axis_m`` (its bias, m,
    estimate - truth) over the trajectory, ``estimate_rms_flight_m`` over every row;
    ``height_m`` (truth z, m up): ``first_row``, ``max``, ``last_row`` (the run's rows),
    ``source_first``/``source_last`` (the truth's first and last sample: on the ground
    before and after when the source spans the flight); ``clock_check_m`` (ULog only: rms
    of the logged estimate minus the ULog's own estimate at the run's times; near 0 when
    the run's ``t`` is PX4's boot clock).
    """
    with np.load(run_dir / "log.npz") as z:
        t, state, ref = z["t"], z["state"], z["reference"]
    seg_path = run_dir / "segment.npy"
    segment = np.load(seg_path) if seg_path.is_file() else np.full(len(t), "track")
    if len(t) == 0:
        raise TruthError(f"{run_dir}: the log has no rows")
    pos, inside = truth.at(t)
    if not inside.any():
        raise TruthError(
            f"{truth.source}: truth spans {truth.t[0]:.2f}..{truth.t[-1]:.2f} s, the run "
            f"{t[0]:.2f}..{t[-1]:.2f} s: not the same flight, or another clock"
        )
    track = (segment == "track") & inside
    est = state[:, :3]
    rms, mx = _norm_rms_max(pos[track] - ref[track, :3])
    e_rms, e_max = _norm_rms_max(est[track] - pos[track])
    e_flight, _ = _norm_rms_max(est[inside] - pos[inside])
    out = {
        "source": truth.source,
        "frame": "paper world frame (x north, y west, z up) about the estimator's origin",
        "rows": int((segment == "track").sum()),
        "rows_covered": int(track.sum()),
        "rms_error_m": rms,
        "max_error_m": mx,
        "rms_error_axis_m": [_rms(pos[track, k] - ref[track, k]) for k in range(3)],
        "estimate_rms_m": e_rms,
        "estimate_max_m": e_max,
        "estimate_rms_axis_m": [_rms(est[track, k] - pos[track, k]) for k in range(3)],
        "estimate_mean_axis_m": [
            float(np.mean(est[track, k] - pos[track, k])) if track.any() else None for k in range(3)
        ],
        "estimate_rms_flight_m": e_flight,
        "height_m": {
            "first_row": float(pos[inside][0, 2]),
            "max": float(pos[inside][:, 2].max()),
            "last_row": float(pos[inside][-1, 2]),
            "source_first": float(truth.pos[0, 2]),
            "source_last": float(truth.pos[-1, 2]),
        },
        "clock_check_m": None,
    }
    if truth.estimate_t is not None and len(truth.estimate_t) > 1:
        own = np.column_stack(
            [np.interp(t, truth.estimate_t, truth.estimate_pos[:, k]) for k in range(3)]
        )
        cover = inside & (t >= truth.estimate_t[0]) & (t <= truth.estimate_t[-1])
        out["clock_check_m"] = _norm_rms_max(est[cover] - own[cover])[0]
    return out


def add_truth(run_dir: Path, ulog: Path | None = None) -> dict:
    """Compute the truth metrics of ``run_dir`` (from ``ulog``, else its own tlog) and
    write them into its ``metrics.json`` under ``truth``; returns them."""
    metrics_path = run_dir / "metrics.json"
    if not metrics_path.is_file():
        raise TruthError(f"{run_dir}: no metrics.json (not a run folder of `fly`?)")
    truth = read_ulog(ulog) if ulog is not None else read_tlog(run_dir / "mavlink.tlog")
    section = truth_metrics(run_dir, truth)
    metrics = json.loads(metrics_path.read_text())
    metrics["truth"] = section
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    return section


def format_truth(section: dict) -> str:
    def f(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.3f}"

    axes = " ".join(f(v) for v in section["estimate_rms_axis_m"])
    h = section["height_m"]
    lines = [
        f"truth: {section['source']}",
        f"  position error against truth: rms {f(section['rms_error_m'])} m, "
        f"max {f(section['max_error_m'])} m ({section['rows_covered']} of {section['rows']} "
        "trajectory rows)",
        f"  estimate - truth: rms {f(section['estimate_rms_m'])} m (x y z {axes}), "
        f"whole flight {f(section['estimate_rms_flight_m'])} m",
        f"  true height: {f(h['first_row'])} m at engagement, max {f(h['max'])} m, "
        f"{f(h['last_row'])} m at the last row",
    ]
    if section.get("clock_check_m") is not None:
        lines.append(f"  clock check (logged estimate - ULog estimate): rms "
                     f"{f(section['clock_check_m'])} m")  # fmt: skip
    return "\n".join(lines)
