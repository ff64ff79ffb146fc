"""References: waypoint files (frames, smooth segments, errors), the analytic ones' rates,
and the flight plan's take-off segment."""

from __future__ import annotations

import numpy as np
import pytest

from adrc_companion.config import load_config
from adrc_companion.experiments.tracking import simulate_tracking
from adrc_companion.trajectories import (
    FigureEight,
    FlightPlan,
    Helix,
    Waypoints,
    load_waypoints,
    make_trajectory,
)

#: NED rows t, north, east, down, yaw (clockwise): up to 1.2 m, east, back, hold.
NED_ROWS = np.array([[0, 0, 0, -1.0, 0], [2, 0.5, 0.3, -1.2, 0.3], [4, 0, 0.6, -1.0, 0],
                     [6, 0, 0.6, -1.0, 0]])  # fmt: skip


def numerical_rate(traj, t: float, h: float = 1e-6) -> np.ndarray:
    return (traj(t + h)[0] - traj(t - h)[0]) / (2 * h)


def test_waypoints_are_reached_at_rest_at_their_times():
    wp = Waypoints(NED_ROWS, "ned")
    for t, x, y, z, yaw in NED_ROWS:
        ref, rate = wp(t)
        np.testing.assert_allclose(ref, [x, -y, -z, -yaw], atol=1e-15)  # NED -> world
        np.testing.assert_allclose(rate, 0.0, atol=1e-15)
    for t in np.linspace(0.01, 5.99, 57):
        np.testing.assert_allclose(wp(t)[1], numerical_rate(wp, t), atol=1e-6)
    # Velocity is continuous across a waypoint (zero on both sides), and held after the end.
    np.testing.assert_allclose(wp(2.0 - 1e-4)[1], 0.0, atol=1e-6)
    np.testing.assert_allclose(wp(2.0 + 1e-4)[1], 0.0, atol=1e-6)
    np.testing.assert_array_equal(wp(9.0)[0], wp(6.0)[0])
    assert wp.duration == 6.0


def test_the_cascade_follows_smooth_waypoints_and_not_corners():
    """Why the segments are quintic: the same waypoints joined by straight lines have a
    velocity step at each corner, which the Proposed cascade answers with a saturating
    attitude transient."""

    class Linear(Waypoints):
        def __call__(self, t):
            r = self.rows
            k = min(int(np.searchsorted(r[:, 0], t, side="right")) - 1, len(r) - 2)
            rate = (r[k + 1, 1:] - r[k, 1:]) / (r[k + 1, 0] - r[k, 0])
            return r[k, 1:] + rate * (t - r[k, 0]), rate

    cfg = load_config()
    rms = {}
    for name, traj in (
        ("quintic", Waypoints(NED_ROWS, "ned")),
        ("linear", Linear(NED_ROWS, "ned")),
    ):
        run = simulate_tracking(cfg, "Proposed", duration=6.0, trajectory=traj)
        rms[name] = float(np.sqrt(np.mean(np.sum(run.error[:, :3] ** 2, axis=1))))
    assert rms["quintic"] < 0.05 < 0.2 < rms["linear"], rms


def test_waypoint_files_csv_and_yaml(tmp_path):
    csv = tmp_path / "w.csv"
    csv.write_text(
        "# frame: ned\nt,x,y,z,yaw\n" + "\n".join(",".join(map(str, r)) for r in NED_ROWS)
    )
    yml = tmp_path / "w.yaml"
    yml.write_text(
        "frame: ned\nwaypoints:\n" + "".join(f"  - {list(map(float, r))}\n" for r in NED_ROWS)
    )
    a, b = load_waypoints(csv), make_trajectory(str(yml), yaw=0.0)
    np.testing.assert_array_equal(a.rows, b.rows)
    assert a.frame == b.frame == "ned"
    assert make_trajectory(str(csv), 0.0, duration=9.0).duration == 9.0


BAD_FILES = [
    ("bad.csv", "t,x,y,z,yaw\n0,0,0,1,0\n1,0,x,1,0\n", "bad.csv:3: not a number"),
    ("short.csv", "0,0,0,1\n", "columns t, x, y, z, yaw"),
    ("back.csv", "0,0,0,1,0\n2,0,0,1,0\n1,0,0,1,0\n", "times must start >= 0 and increase"),
    ("nan.csv", "0,0,0,1,0\n1,nan,0,1,0\n", "finite"),
    ("frame.csv", "# frame: enu\n0,0,0,1,0\n", "frame must be"),
    (
        "key.yaml",
        "frame: world\nwaypoints: [[0, 0, 0, 1, 0]]\nspeed: 2\n",
        "unknown key 'speed'",
    ),
    ("none.yaml", "frame: world\n", "needs 'waypoints"),
]


@pytest.mark.parametrize(("name", "text", "message"), BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_waypoint_files_name_the_file_and_the_fault(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        load_waypoints(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_unknown_trajectory_lists_the_choices():
    with pytest.raises(ValueError, match="helix, hover, figure8"):
        make_trajectory("spiral", 0.0)


@pytest.mark.parametrize("traj", [Helix(0.3), FigureEight()], ids=["helix", "figure8"])
def test_analytic_rates_are_the_derivatives(traj):
    for t in np.linspace(0.1, 19.9, 41):
        np.testing.assert_allclose(traj(t)[1], numerical_rate(traj, t), atol=1e-6)


def test_flight_plan_takes_off_smoothly_into_the_trajectory():
    wp = Waypoints(NED_ROWS, "ned")
    plan = FlightPlan(wp, np.array([0.0, 0.0, 0.0, 0.0]), takeoff_s=3.0)
    np.testing.assert_allclose(plan(0.0)[0], [0, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(plan(3.0)[0], wp(0.0)[0], atol=1e-15)
    np.testing.assert_allclose(plan(1.5)[1], numerical_rate(plan, 1.5), atol=1e-6)
    assert [plan.segment(t) for t in (0.0, 2.9, 3.0, 9.0, 9.1)] == [
        "takeoff", "takeoff", "track", "track", "done",
    ]  # fmt: skip
    assert plan.end == 9.0
