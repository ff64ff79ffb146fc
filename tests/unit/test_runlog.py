"""The run folder: metrics of a FlightLog and the files written.

The synthetic flight is the offline run of ``simulate_tracking`` logged as the runtime logs
it: row k holds the state the controller saw at t_k (the initial state, then the state
step k - 1 produced), the reference at t_k and step k's output and internals.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from adrc_companion.config import load_config
from adrc_companion.control.cascade import COLUMN, INTERNALS
from adrc_companion.experiments.tracking import AXES, initial_state, simulate_tracking
from adrc_companion.runtime.runlog import (
    FlightLog,
    compute_metrics,
    csv_columns,
    default_run_folder,
    format_summary,
    write_run,
)
from adrc_companion.trajectories import helix

CFG = load_config()
YAW = CFG.experiments.tracking.yaw
FULL_SCALE = np.array([32.373, 2.0, 2.0, 0.5])  # N, N m: the mock's MOCK_THR_FS, MOCK_TRQ_FS_*
SECONDS, PERIOD = 2.0, 0.001
N = 2001  # samples t = 0 .. 2 s: 2000 steps of the offline run, plus the last step's output


def offline_flight_log() -> FlightLog:
    """2 s of Proposed at 1 ms as a FlightLog, with loop figures known in closed form."""
    run = simulate_tracking(CFG, "Proposed", duration=SECONDS + PERIOD)
    ref0, _ = helix(0.0, YAW)
    raw = run.wrench / FULL_SCALE
    setpoint = np.clip(raw, [0.0, -1.0, -1.0, -1.0], 1.0)
    saturated = np.zeros((N, 4), dtype=bool)
    saturated[:100, 0] = True  # thrust clipped in 100 rows
    saturated[100:150, 1] = True  # roll in 50 more
    return FlightLog(
        t=np.concatenate([[0.0], run.t[:-1]]),
        state=np.vstack([initial_state(CFG), run.state[:-1]]),
        reference=np.vstack([ref0, run.reference[:-1]]),
        wrench=run.wrench,
        setpoint=setpoint,
        internals=run.internals,
        period_s=np.linspace(0.001, 0.003, N),
        latency_s=np.linspace(0.0, 0.001, N),
        missed=np.arange(N) % 50 == 0,
        saturated=saturated,
    )


LOG = offline_flight_log()


def test_iae_equals_the_offline_runs():
    offline = simulate_tracking(CFG, "Proposed", duration=SECONDS)
    m = compute_metrics(CFG, LOG, rate_hz=1000.0)
    assert set(m["iae"]) == {*AXES, "sum"}
    for axis in (*AXES, "sum"):
        assert m["iae"][axis] == pytest.approx(offline.iae[axis], rel=1e-9), axis
    norm = np.linalg.norm(offline.error[:, :3], axis=1)
    assert m["rms_error_m"] == pytest.approx(np.sqrt(np.mean(norm**2)), rel=1e-12)
    assert m["max_error_m"] == pytest.approx(norm.max(), rel=1e-12)
    assert m["iae_against"] == {"position": "raw", "attitude": "filtered"}
    assert (m["samples"], m["duration_s"], m["nan_rows"]) == (N, pytest.approx(2.0), 0)


def test_loop_percentiles_and_shares():
    loop = compute_metrics(CFG, LOG, rate_hz=1000.0)["loop"]
    assert loop["rate_hz"] == 1000.0
    assert loop["period_p50_ms"] == pytest.approx(2.0)  # linspace 1..3 ms
    assert loop["period_p99_ms"] == pytest.approx(2.98)
    assert loop["latency_p50_ms"] == pytest.approx(0.5)
    assert loop["latency_p99_ms"] == pytest.approx(0.99)
    assert loop["missed_deadlines_pct"] == pytest.approx(100.0 * 41 / N)  # rows 0, 50, .., 2000


def test_superseded_samples_count_among_the_deadlines():
    # Every 10th row follows a sample superseded before it was read (201 of them); every
    # other one of those went out late, on top of the 41 late rows of LOG.
    rows = np.arange(N)
    skipped = (rows % 10 == 0).astype(int)
    missed = LOG.missed.astype(int) + (rows % 20 == 0)
    loop = compute_metrics(CFG, dataclasses.replace(LOG, missed=missed, skipped=skipped), 1e3)
    assert loop["loop"]["samples_skipped"] == 201
    assert loop["loop"]["missed_deadlines_pct"] == pytest.approx(100.0 * (41 + 101) / (N + 201))
    assert compute_metrics(CFG, LOG, 1e3)["loop"]["samples_skipped"] == 0


def test_saturation_percentages():
    sat = compute_metrics(CFG, LOG, rate_hz=1000.0)["saturation"]
    assert sat == {
        "thrust_pct": pytest.approx(100.0 * 100 / N),
        "roll_pct": pytest.approx(100.0 * 50 / N),
        "pitch_pct": 0.0,
        "yaw_pct": 0.0,
        "any_pct": pytest.approx(100.0 * 150 / N),
    }


#: The config the flight ran with: an override the verbatim copy does not hold.
RUN_CFG = CFG.replace(experiments=dataclasses.replace(CFG.experiments, seed=7))
OFFLINE_IAE = simulate_tracking(CFG, "Proposed", duration=SECONDS).iae


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The run folder of LOG (written once for the tests that read it)."""
    folder = tmp_path_factory.mktemp("run") / "run"
    metrics = compute_metrics(RUN_CFG, LOG, rate_hz=1000.0)
    paths = write_run(folder, RUN_CFG, LOG, metrics, extra={"offline_iae": OFFLINE_IAE})
    return folder, paths, metrics


def test_files_are_written_and_read_back(written):
    folder, paths, metrics = written
    names = {p.name for p in paths}
    assert names == {
        "config.yaml",
        "config_resolved.yaml",
        "log.npz",
        "log.csv",
        "metrics.json",
        "path.png",
        "tracking_errors.png",
        "inputs.png",
    }
    assert all(p.parent == folder and p.stat().st_size > 0 for p in paths)
    for png in ("path.png", "tracking_errors.png", "inputs.png"):
        assert (folder / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    with np.load(folder / "log.npz") as npz:
        for f in dataclasses.fields(FlightLog):
            np.testing.assert_array_equal(npz[f.name], getattr(LOG, f.name))
        assert list(npz["internals_columns"]) == list(INTERNALS)

    with open(folder / "log.csv") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header == list(csv_columns("actuator"))
    assert header[:4] == ["t_s", "x_m", "y_m", "z_m"]
    assert len(header) == len(set(header)) == 1 + 12 + 4 + 4 + 4 + 8 + len(INTERNALS)
    table = np.array(rows[1:], dtype=float)
    assert table.shape == (N, len(header))
    np.testing.assert_allclose(table[:, header.index("phi_rad")], LOG.state[:, 6], rtol=1e-9)
    np.testing.assert_allclose(table[:, header.index("u_T_N")], LOG.wrench[:, 0], rtol=1e-9)
    np.testing.assert_array_equal(table[:, header.index("clip_thrust")], LOG.saturated[:, 0])
    col = header.index("sigma_phi")
    np.testing.assert_allclose(table[:, col], LOG.internals[:, COLUMN["sigma_phi"]], rtol=1e-9)

    doc = json.loads((folder / "metrics.json").read_text())
    assert set(doc) >= {"iae", "rms_error_m", "max_error_m", "loop", "saturation", "offline_iae"}
    assert doc["iae"] == pytest.approx(metrics["iae"])
    assert doc["offline_iae"] == pytest.approx(OFFLINE_IAE)
    assert set(doc["loop"]) == {
        "rate_hz",
        "period_p50_ms",
        "period_p99_ms",
        "latency_p50_ms",
        "latency_p99_ms",
        "missed_deadlines_pct",
        "samples_skipped",
    }
    assert set(doc["saturation"]) == {"thrust_pct", "roll_pct", "pitch_pct", "yaw_pct", "any_pct"}


def test_config_is_copied_verbatim_and_resolved(written):
    folder, _, _ = written
    text = (folder / "config.yaml").read_text()
    assert text.startswith("# Config of this run: ")
    first = text.splitlines()[0]
    assert str(Path(CFG.source).resolve()) in first and first.endswith("copied verbatim below.")
    assert text.endswith(Path(CFG.source).read_text())
    resolved = load_config(folder / "config_resolved.yaml")
    assert resolved.replace(source=RUN_CFG.source) == RUN_CFG  # with the override


def nan_log() -> FlightLog:
    log = LOG.select(slice(None))
    log.state = log.state.copy()
    log.internals = log.internals.copy()
    log.wrench = log.wrench.copy()
    log.period_s = log.period_s.copy()
    log.state[10:20, 0] = np.nan  # 10 rows: x
    log.internals[30, COLUMN["att_ref_theta"]] = np.nan  # 1 row: the filtered theta command
    log.wrench[40, 1] = np.inf  # 1 row: not used by the IAE
    log.period_s[0] = np.nan  # unmeasured first period: not a NaN row
    return log


def test_nan_rows_are_counted_and_their_metrics_are_null(tmp_path):
    log = nan_log()
    metrics = compute_metrics(CFG, log, rate_hz=1000.0)
    assert metrics["nan_rows"] == 12
    assert metrics["iae"]["x"] is None and metrics["iae"]["theta"] is None
    assert metrics["iae"]["sum"] is None
    assert metrics["rms_error_m"] is None and metrics["max_error_m"] is None
    for axis in ("y", "z", "phi", "psi"):
        assert metrics["iae"][axis] == pytest.approx(compute_metrics(CFG, LOG, 1e3)["iae"][axis])
    assert metrics["loop"]["period_p50_ms"] == pytest.approx(2.0005)  # the finite ones
    write_run(tmp_path, CFG, log, metrics, extra={"note": float("nan")})
    doc = json.loads((tmp_path / "metrics.json").read_text())
    assert doc["iae"]["x"] is None and doc["note"] is None and doc["nan_rows"] == 12
    assert "NaN" not in (tmp_path / "metrics.json").read_text()
    assert "n/a" in format_summary(metrics)
    assert "rows with NaN or Inf: 12" in format_summary(metrics)


@pytest.mark.parametrize("rows", [0, 1])
def test_an_empty_or_one_row_log_has_null_tracking_metrics(rows):
    metrics = compute_metrics(CFG, LOG.select(slice(0, rows)), rate_hz=500.0)
    assert metrics["iae"] == dict.fromkeys((*AXES, "sum"))
    assert metrics["rms_error_m"] is None and metrics["loop"]["rate_hz"] == 500.0
    assert metrics["samples"] == rows and "n/a" in format_summary(metrics)


@pytest.mark.parametrize("kind", ["empty", "all NaN"])
def test_a_log_without_a_finite_row_still_writes(tmp_path, kind):
    log = LOG.select(slice(0, 0 if kind == "empty" else 100))
    log.state = np.full_like(log.state, np.nan)
    metrics = compute_metrics(CFG, log, rate_hz=1000.0)
    assert metrics["nan_rows"] == len(log)
    assert len(write_run(tmp_path, CFG, log, metrics)) == 8
    assert json.loads((tmp_path / "metrics.json").read_text())["samples"] == len(log)


def test_summary_puts_the_offline_iae_beside_the_flights():
    metrics = compute_metrics(CFG, LOG, rate_hz=1000.0)
    text = format_summary({**metrics, "offline_iae": metrics["iae"]})
    lines = text.splitlines()
    assert lines[0].split()[-7:] == [*AXES, "sum"]
    assert lines[1].split()[:2] == ["this", "run"] and lines[2].split()[0] == "offline"
    assert lines[1].split()[2:] == lines[2].split()[1:]
    assert f"{metrics['iae']['sum']:.4f}" in lines[1]
    assert "loop 1000 Hz measured:" in text and "missed deadlines 2.05 %" in text
    metrics["loop"]["requested_hz"] = 500.0
    assert "loop 1000 Hz measured (500 asked)" in format_summary(metrics)
    assert "thrust 5.0 %" in text and "NaN" not in text


def test_flight_log_checks_shapes_and_output():
    fields = {f.name: getattr(LOG, f.name) for f in dataclasses.fields(FlightLog)}
    with pytest.raises(ValueError, match=r"FlightLog\.internals must have shape \(2001, 57\)"):
        FlightLog(**{**fields, "internals": LOG.internals[:, :10]})
    with pytest.raises(ValueError, match=r"FlightLog\.output"):
        FlightLog(**{**fields, "output": "torque"})
    assert csv_columns("attitude")[21:25] == (
        "sp_thrust_norm",
        "sp_roll_rad",
        "sp_pitch_rad",
        "sp_yaw_rad",
    )
    assert len(LOG.select(LOG.t < 1.0)) == 1000


def test_default_run_folders_are_unique(tmp_path):
    first = default_run_folder(tmp_path / "runs")
    second = default_run_folder(tmp_path / "runs")
    assert first != second and first.is_dir() and second.is_dir()
    assert re.fullmatch(r"\d{8}-\d{6}", first.name)
    assert re.fullmatch(r"\d{8}-\d{6}(-\d+)?", second.name)


def with_command_sine(log: FlightLog, amplitude: float, hz: float, jitter: float = 0.0):
    """``log`` with a sine of ``amplitude`` rad at ``hz`` added to cmd_theta, and its times
    moved by up to ``jitter`` s (a real-time flight's uneven samples)."""
    out = log.select(slice(None))
    rng = np.random.default_rng(5)
    out.t = log.t + jitter * rng.uniform(-1.0, 1.0, len(log.t)) * (np.arange(len(log.t)) > 0)
    out.internals = log.internals.copy()
    out.internals[:, COLUMN["cmd_theta"]] += amplitude * np.sin(2 * np.pi * hz * out.t)
    return out


@pytest.mark.parametrize("jitter", [0.0, 2e-4], ids=["even", "uneven"])
def test_metrics_measure_a_cycle_in_the_attitude_command(jitter):
    """A 0.1 rad, 5 Hz sine added to theta_d reads as such (the 2 s Proposed run's own
    command, still in its start-up transient, peaks at 0.013 rad); unevenly timed samples
    are interpolated first."""
    osc = compute_metrics(CFG, with_command_sine(LOG, 0.1, 5.0, jitter), 1e3)[
        "attitude_oscillation"
    ]
    assert osc["command"] == "cmd_theta"
    assert osc["frequency_hz"] == pytest.approx(5.0, abs=1.0)
    assert osc["amplitude_rad"] == pytest.approx(0.1, rel=0.15)
    base = compute_metrics(CFG, LOG, 1e3)["attitude_oscillation"]
    assert base["amplitude_rad"] < 0.2 * osc["amplitude_rad"]
    assert "largest oscillation 0.1004 rad at 5.0 Hz (cmd_theta" in format_summary(
        compute_metrics(CFG, with_command_sine(LOG, 0.1, 5.0), 1e3)
    )


def test_no_oscillation_measure_on_too_few_or_non_finite_rows():
    assert compute_metrics(CFG, LOG.select(slice(0, 100)), 1e3)["attitude_oscillation"] is None
    log = LOG.select(slice(None))
    log.internals = log.internals.copy()
    log.internals[-1, COLUMN["cmd_phi"]] = np.nan
    assert compute_metrics(CFG, log, 1e3)["attitude_oscillation"] is None
