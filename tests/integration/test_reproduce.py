"""``adrc-companion reproduce --quick`` end to end, as a separate process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from adrc_companion.experiments.eso import COLUMNS, ESO_NAMES
from adrc_companion.experiments.paper_values import TABLE4
from adrc_companion.experiments.reproduce import format_tables
from adrc_companion.experiments.tracking import AXES

FIGURES = (
    "fig4_istd_R.png",
    "fig5_td_compare.png",
    "fig6_eso_attitude.png",
    "fig7_eso_rate_dist.png",
    "fig8_tracking.png",
    "fig9a_inputs.png",
    "fig9b_path3d.png",
    "attitude_command_spectrum.png",
)


def run_cli(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "adrc_companion.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.mark.slow
def test_reproduce_quick_writes_results_tables_and_figures(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    proc = run_cli("reproduce", "--out", str(out), "--quick")
    assert proc.returncode == 0, proc.stderr
    results = json.loads((out / "results.json").read_text())
    assert set(results["table2"]) == set(ESO_NAMES)
    for name in ESO_NAMES:
        assert set(results["table2"][name]) == set(COLUMNS)
        assert all(0.0 <= v <= 10.0 for v in results["table2"][name].values())
    for name in ("Proposed", "ADRC"):
        iae = results["table4"][name]
        assert set(iae) == {*AXES, "sum"}
        assert iae["sum"] == pytest.approx(sum(iae[a] for a in AXES))
        assert all(v >= 0.0 for v in iae.values())
    assert results["paper"]["table4"]["Proposed"]["sum"] == TABLE4["Proposed"][-1]
    assert results["settings"]["quick"] is True
    assert results["settings"]["experiments"]["tracking"]["start"] == "on_reference"
    assert results["settings"]["controllers"]["proposed"]["position"]["w"] == 0.5
    assert "Table 2" in proc.stdout and "Table 4" in proc.stdout
    for name in ("Proposed", "ADRC"):
        osc = results["attitude_oscillation"][name]
        assert osc["command"] in ("cmd_phi", "cmd_theta") and osc["frequency_hz"] > 0.3
        assert f"{osc['amplitude_rad']:8.4f} rad at" in proc.stdout
    # A run whose commands went non-finite has no oscillation measure: the table says so.
    results["attitude_oscillation"]["ADRC"] = None
    assert "ADRC          n/a" in format_tables(results)
    assert "Section 4.4" in proc.stderr
    for name in FIGURES:
        assert (out / name).stat().st_size > 10_000, name


def test_help_shows_examples() -> None:
    for args in ((), ("reproduce",), ("bench",)):
        proc = run_cli(*args, "--help", timeout=60)
        assert proc.returncode == 0
        assert "example" in proc.stdout


def test_bench_json_has_the_documented_figures() -> None:
    """``bench --json`` (short measurements): one JSON object on stdout with the single-vehicle
    and batch figures the docs quote, each the best of its ``--repeat`` runs, and every run;
    no figure is asserted (a benchmark, not a test)."""
    proc = run_cli(
        "bench", "--json", "--seconds", "0.05", "--repeat", "2", "--spread", "0.05", timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["repeat"] == 2 and result["spread"] == 0.05
    runs = result["runs"]
    assert len(runs["single_us_per_step"]) == 2
    assert result["single_us_per_step"] == min(runs["single_us_per_step"]) > 0.0
    assert result["realtime_factor"] == pytest.approx(1e3 / result["single_us_per_step"])
    assert set(result["batch_vehicle_steps_per_s"]) == {"1", "100", "1000", "10000"}
    for n, best in result["batch_vehicle_steps_per_s"].items():
        assert len(runs["batch_vehicle_steps_per_s"][n]) == 2
        assert best == max(runs["batch_vehicle_steps_per_s"][n]) > 0.0
    split = result["split_ns_per_vehicle_step"]
    assert split["batch"] == 100 and split["controller"] > 0.0 and split["plant"] > 0.0


def test_bench_rejects_a_repeat_below_one_and_a_negative_spread() -> None:
    proc = run_cli("bench", "--repeat", "0", timeout=60)
    assert proc.returncode == 2
    assert "--repeat: must be at least 1" in proc.stderr
    proc = run_cli("bench", "--spread", "-1", timeout=60)
    assert proc.returncode == 2
    assert "--spread: must be a number >= 0, got -1" in proc.stderr


def test_batch_speed_over_time_reports_its_runs_and_their_summary() -> None:
    """``benchmarks/batch_speed_over_time.py --json`` with no time to repeat: one run, and a
    summary that counts it against the target (no speed asserted)."""
    script = Path(__file__).parents[2] / "benchmarks" / "batch_speed_over_time.py"
    args = ["--minutes", "0", "--batch", "100", "--seconds", "0.05", "--target", "1", "--json"]
    proc = subprocess.run(
        [sys.executable, str(script), *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    (run,) = result["runs"]
    assert run["vehicle_steps_per_s"] > 0.0 and 0.0 <= run["steal_share"] <= 1.0
    summary = result["summary"]
    assert summary["runs"] == 1 and summary["batch"] == 100
    assert summary["median"] == summary["min"] == summary["max"] == run["vehicle_steps_per_s"]
    assert summary["at_or_above_target"] == 1
    assert "M vehicle-steps/s" in proc.stderr  # the progress line


def test_bad_config_is_a_clear_error_not_a_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("nominal:\n  mass: -1\n")
    proc = run_cli("reproduce", "--out", str(tmp_path / "x"), "--config", str(bad), timeout=60)
    assert proc.returncode == 2
    assert "nominal.mass" in proc.stderr and "out of range" in proc.stderr
    assert "Traceback" not in proc.stderr
