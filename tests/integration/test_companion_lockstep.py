"""Lockstep over MAVLink equals the offline replay of the same flight (the link layer's test).

The companion flies the helix with the torque-level pipeline against ``sitl-mock
--lockstep`` (separate processes, free ports); ``experiments.mirror.mirror_flight`` flies
the same config, engagement time, plan, control period, float32 telemetry and
normalisation round trip without MAVLink. Expected: the controller saw bit-identical
states, the plant's positions agree within 1 mm throughout (they agree exactly), and the
IAE within 1 % (exactly).
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from companion_helpers import CONFIG, flight_normalisation, load_log, run_companion

from adrc_companion.config import load_config
from adrc_companion.experiments.mirror import mirror_flight, mirror_log
from adrc_companion.runtime.runlog import compute_metrics
from adrc_companion.trajectories import make_trajectory

pytestmark = pytest.mark.network

PERIOD = "0.002"
DURATION = 8.0


def read_truth(path):
    with open(path) as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith(("#", "t_s"))]
    return np.array(rows, dtype=float)


@pytest.mark.parametrize("wait", [[], ["--busy-poll"]], ids=["select", "busy-poll"])
def test_lockstep_flight_equals_offline(mock_factory, tmp_path, wait):
    mock = mock_factory(
        "--config", str(CONFIG), "--lockstep", "--period", PERIOD, "--lockstep-timeout", "5",
        *wait, log_dir=tmp_path / "mock",
    )  # fmt: skip
    run = tmp_path / "run"
    code, seen = run_companion(
        "fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--lockstep",
        "--rate", "500", "--duration", str(DURATION), "--log", str(run), "--config", str(CONFIG),
        *wait, timeout=90.0,
    )  # fmt: skip
    assert code == 0, "\n".join(seen)
    assert not any("Traceback" in line for line in seen)
    mock_code, err = mock.stop()
    assert mock_code == 0, err

    log = load_log(run)
    metrics = json.loads((run / "metrics.json").read_text())
    segment = np.load(run / "segment.npy")
    cfg = load_config(CONFIG)
    norm = flight_normalisation(metrics, cfg)
    assert norm.thrust_fs == metrics["companion"]["normalisation"]["thrust_fs_N"]
    traj = make_trajectory("helix", cfg.experiments.tracking.yaw, DURATION)
    engage_us = round(log["t"][0] * 1e6)
    mirror = mirror_flight(cfg, traj, norm, 2000, engage_us=engage_us)

    # Same rows, same sample times, same segments.
    assert len(mirror.t) == len(log["t"])
    np.testing.assert_array_equal(mirror.t, log["t"])
    np.testing.assert_array_equal(mirror.segment, segment)
    # The controller saw the same states (float32 telemetry decoded the same way) ...
    np.testing.assert_array_equal(mirror.observed, log["state"])
    np.testing.assert_array_equal(mirror.wrench, log["wrench"])
    # ... and the mock's plant flew where the offline plant flew: within 1 mm throughout.
    truth = read_truth(tmp_path / "mock" / "truth.csv")
    times = np.round(truth[:, 0] * 1e6).astype(int)
    index = {t: i for i, t in enumerate(times)}
    rows = [index[round(t * 1e6)] for t in mirror.t]
    gap = np.abs(truth[rows, 1:4] - mirror.truth[:, :3]).max()
    assert gap < 1e-3, f"positions differ by up to {gap} m"
    assert gap == 0.0  # in fact bit for bit (lockstep, float32 on the wire both ways)
    # The IAE within 1 % (in fact equal).
    track = mirror.segment == "track"
    offline = compute_metrics(cfg, mirror_log(mirror).select(track), 500.0)["iae"]
    for axis, value in metrics["iae"].items():
        assert value == pytest.approx(offline[axis], rel=1e-2), axis
    assert metrics["iae"]["sum"] == pytest.approx(offline["sum"], rel=1e-12)
    # An offline run on float64 states (what ODOMETRY's float32 rounds away) is within
    # 1 mm too, but not bit for bit (6 um over the demo's 20 s helix). Without the limit-cycle
    # remedies (docs/paper-notes.md, point 5) the cycle amplifies that rounding to 29 mm.
    exact = mirror_flight(cfg, traj, norm, 2000, engage_us=engage_us, telemetry="exact")
    k = min(len(exact.t), len(mirror.t))
    drift = np.abs(exact.truth[:k, :3] - mirror.truth[:k, :3]).max()
    assert 0.0 < drift < 1e-3, drift
    # The run folder.
    for name in ("mavlink.tlog", "log.npz", "log.csv", "metrics.json", "config.yaml"):
        assert (run / name).stat().st_size > 0, name
    assert metrics["loop"]["rate_hz"] == pytest.approx(500.0)


def test_lockstep_is_refused_against_a_vehicle_whose_time_does_not_wait(mock_factory, tmp_path):
    """``--lockstep`` against a real-time vehicle (here sitl-mock without ``--lockstep``,
    MOCK_LOCKSTEP = 0) is a usage error before anything is armed: against real PX4 it once
    ran at 31 Hz with the attitude TD diverging to 1e21."""
    mock = mock_factory("--config", str(CONFIG))
    code, seen = run_companion(
        "fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--lockstep",
        "--trajectory", "hover", "--log", str(tmp_path / "run"), timeout=60.0,
    )  # fmt: skip
    assert code == 2, "\n".join(seen)
    assert any("--lockstep needs sitl-mock --lockstep" in line for line in seen), seen
    assert not any("armed" in line for line in seen)
