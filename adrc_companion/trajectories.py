"""Reference trajectories in the paper's z-up world frame (m, rad)."""

from __future__ import annotations

import math

import numpy as np

from .frames import nearest_branch


def helix(t: float | np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 66's helix and Eq. 65's constant yaw: ``(x, y, z, psi)`` and its time derivative.

    ``x = 0.5 cos(pi t / 10)``, ``y = 0.5 sin(pi t / 10)``, ``z = 0.8 + t / 20``;
    one turn takes 20 s.
    """
    t = np.asarray(t, dtype=float)
    w = math.pi / 10.0
    ref = np.stack(
        [0.5 * np.cos(w * t), 0.5 * np.sin(w * t), 0.8 + t / 20.0, np.full_like(t, yaw)], -1
    )
    rate = np.stack(
        [-0.5 * w * np.sin(w * t), 0.5 * w * np.cos(w * t), np.full_like(t, 0.05), 0.0 * t], -1
    )
    return ref, rate


# ---------------------------------------------------------------------------------------------
# Trajectories for flights (``adrc-companion fly --trajectory``). Each is a callable
# ``traj(t) -> (ref (4,), rate (4,))`` of the time ``t`` (s) since it started, in the paper's
# z-up world frame (x north, y west, z up; yaw psi about +z, rad), with a ``duration`` (s).


class Trajectory:
    """A reference ``(x, y, z, psi)`` and its rate as a function of time; ``name``,
    ``duration`` (s, the default flight length)."""

    name = "trajectory"
    duration = 20.0

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError


class Helix(Trajectory):
    """Eq. 66 (one turn in 20 s) with the constant yaw of Eq. 65."""

    name = "helix"

    def __init__(self, yaw: float, duration: float = 20.0) -> None:
        self.yaw, self.duration = yaw, duration

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        # ``helix`` for one scalar time, without the array machinery (the flight loop's path).
        w = math.pi / 10.0
        c, s = math.cos(w * t), math.sin(w * t)
        ref = np.array([0.5 * c, 0.5 * s, 0.8 + t / 20.0, self.yaw])
        return ref, np.array([-0.5 * w * s, 0.5 * w * c, 0.05, 0.0])


class Hover(Trajectory):
    """Hold ``position`` (m) and ``yaw`` (rad)."""

    name = "hover"

    def __init__(self, position=(0.0, 0.0, 1.0), yaw: float = 0.0, duration: float = 10.0):
        self.position = np.asarray(position, dtype=float)
        self.yaw, self.duration = yaw, duration

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([*self.position, self.yaw]), np.zeros(4)


class FigureEight(Trajectory):
    """A horizontal figure eight (lemniscate of Gerono) about ``center``:
    ``x = a sin(w t)``, ``y = a sin(w t) cos(w t)``, ``w = 2 pi / period``; constant yaw."""

    name = "figure8"

    def __init__(self, center=(0.0, 0.0, 1.0), a: float = 0.5, period: float = 20.0,
                 yaw: float = 0.0, duration: float = 20.0):  # fmt: skip
        self.center = np.asarray(center, dtype=float)
        self.a, self.period, self.yaw, self.duration = a, period, yaw, duration

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        w = 2.0 * math.pi / self.period
        s, c = math.sin(w * t), math.cos(w * t)
        a = self.a
        ref = self.center + np.array([a * s, a * s * c, 0.0])
        rate = np.array([a * w * c, a * w * (c * c - s * s), 0.0, 0.0])
        return np.array([*ref, self.yaw]), rate


class Waypoints(Trajectory):
    """Through timed waypoints ``(t, x, y, z, yaw)``, at rest at each, held after the last.

    Each segment is ``smoothstep5`` (zero velocity and acceleration at both ends), so the
    reference has no velocity step: a piecewise-linear one has, at every corner, and the
    cascade answers those with a saturating attitude transient (offline, the example of
    ``tests/unit/test_trajectories.py``: position rms 0.29 m linear, 0.03 m so).

    ``frame``: ``"world"`` (the paper's z-up frame: x north, y west, z up, yaw about +z)
    or ``"ned"`` (x north, y east, z down, yaw clockwise from north: converted on load).
    """

    name = "waypoints"

    def __init__(self, rows: np.ndarray, frame: str = "world", source: str = "") -> None:
        rows = np.asarray(rows, dtype=float)
        where = f"{source}: " if source else ""
        if rows.ndim != 2 or rows.shape[1] != 5 or len(rows) < 1:
            raise ValueError(f"{where}waypoints need columns t, x, y, z, yaw (at least one row)")
        if not np.all(np.isfinite(rows)):
            raise ValueError(f"{where}waypoints must be finite numbers")
        if np.any(np.diff(rows[:, 0]) <= 0.0) or rows[0, 0] < 0.0:
            raise ValueError(f"{where}waypoint times must start >= 0 and increase")
        if frame not in ("world", "ned"):
            raise ValueError(f"{where}frame must be 'world' (z-up, the paper's) or 'ned'")
        if frame == "ned":
            rows = rows * np.array([1.0, 1.0, -1.0, -1.0, -1.0])
        self.rows, self.frame = rows, frame
        self.duration = float(rows[-1, 0])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        r = self.rows
        if t <= r[0, 0] or len(r) == 1:
            return r[0, 1:].copy(), np.zeros(4)
        if t >= r[-1, 0]:
            return r[-1, 1:].copy(), np.zeros(4)
        k = int(np.searchsorted(r[:, 0], t, side="right")) - 1
        span = r[k + 1, 0] - r[k, 0]
        s, ds = smoothstep5((t - r[k, 0]) / span)
        step = r[k + 1, 1:] - r[k, 1:]
        return r[k, 1:] + step * s, step * (ds / span)


def load_waypoints(path) -> Waypoints:
    """A CSV (``t,x,y,z,yaw`` rows; a ``# frame: world|ned`` comment line, default world;
    an optional header row) or YAML (``frame:``, ``waypoints: [[t, x, y, z, yaw], ...]``)."""
    from pathlib import Path

    import yaml

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read ({exc.strerror})") from None
    if path.suffix.lower() in (".yaml", ".yml"):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not valid YAML ({exc})") from None
        if not isinstance(data, dict) or "waypoints" not in data:
            raise ValueError(f"{path}: needs 'waypoints: [[t, x, y, z, yaw], ...]' and 'frame'")
        unknown = set(data) - {"frame", "waypoints"}
        if unknown:
            first = sorted(map(str, unknown))[0]
            raise ValueError(f"{path}: unknown key {first!r}; allowed: frame, waypoints")
        try:
            rows = np.array(data["waypoints"], dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: waypoints must be rows of 5 numbers") from None
        return Waypoints(rows, str(data.get("frame", "world")), str(path))
    frame, rows = "world", []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue
        if line.startswith("#"):
            if "frame:" in line:
                frame = line.split("frame:", 1)[1].strip().split()[0]
            continue
        cells = [c.strip() for c in line.split(",")]
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            if rows or n > 3:
                raise ValueError(f"{path}:{n}: not a number in {line!r}") from None
    return Waypoints(np.array(rows) if rows else np.zeros((0, 5)), frame, str(path))


def smoothstep5(s: float) -> tuple[float, float]:
    """Quintic 0 -> 1 on s in [0, 1] with zero slope and curvature at both ends; (value, d/ds)."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s), 30.0 * s * s * (1.0 - s) ** 2


class FlightPlan:
    """Take off from ``start`` (x, y, z, psi) to the trajectory's first point along a quintic
    in ``takeoff_s`` seconds, then fly ``trajectory`` for ``duration`` s.

    ``origin`` (x, y, z) is added to the trajectory's positions: the take-off point for a
    trajectory written relative to it, zeros for one in the world frame. Its yaw is put on
    the branch (``+ 2 pi k``) nearest ``start``'s, so the reference is continuous with a
    vehicle whose yaw has been unwrapped past ±pi and takes the short way round.

    ``plan(tau)`` takes the time since the controller engaged; ``segment(tau)`` names the
    part (``"takeoff"``, ``"track"``, ``"done"``). Metrics use the ``"track"`` part only.
    """

    def __init__(
        self,
        trajectory: Trajectory,
        start: np.ndarray,
        takeoff_s: float | None = None,
        duration: float | None = None,
        origin: np.ndarray | None = None,
    ) -> None:
        self.trajectory = trajectory
        self.start = np.asarray(start, dtype=float).copy()
        first, _ = trajectory(0.0)
        self.offset = np.zeros(4)
        if origin is not None:
            self.offset[:3] = origin
        self.offset[3] = nearest_branch(first[3], self.start[3]) - first[3]
        self.delta = np.asarray(first, dtype=float) + self.offset - self.start
        dist = float(np.linalg.norm(self.delta[:3]))
        self.takeoff_s = max(2.0, 2.5 * dist) if takeoff_s is None else float(takeoff_s)
        self.duration = trajectory.duration if duration is None else float(duration)

    @property
    def end(self) -> float:
        return self.takeoff_s + self.duration

    def segment(self, tau: float) -> str:
        if tau < self.takeoff_s:
            return "takeoff"
        return "track" if tau <= self.end + 1e-9 else "done"

    def __call__(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        if tau < self.takeoff_s:
            s, ds = smoothstep5(tau / self.takeoff_s) if self.takeoff_s > 0 else (1.0, 0.0)
            return self.start + s * self.delta, self.delta * ds / self.takeoff_s
        ref, rate = self.trajectory(min(tau, self.end) - self.takeoff_s)
        return ref + self.offset, rate


def make_trajectory(spec: str, yaw: float, duration: float | None = None) -> Trajectory:
    """``helix`` | ``hover`` | ``figure8`` | a ``.csv`` / ``.yaml`` waypoint file."""
    low = spec.lower()
    if low == "helix":
        t = Helix(yaw)
    elif low == "hover":
        t = Hover((0.0, 0.0, 1.0), yaw)
    elif low in ("figure8", "figure-eight", "figure_eight"):
        t = FigureEight((0.0, 0.0, 1.0), yaw=yaw)
    elif low.endswith((".csv", ".yaml", ".yml")):
        t = load_waypoints(spec)
    else:
        raise ValueError(
            f"unknown trajectory {spec!r}; use helix, hover, figure8 or a .csv/.yaml file"
        )
    if duration is not None:
        t.duration = float(duration)
    return t
