"""``adrc-companion demo``: exits 0 with the run folder and offline_iae.

Its wall time (target < 30 s) is a figure for docs/results.md, not an assertion here.
"""

from __future__ import annotations

import json

import pytest
import yaml
from companion_helpers import run_companion

pytestmark = pytest.mark.network


def test_demo_runs_and_leaves_the_run_folder(tmp_path):
    run = tmp_path / "demo"
    code, seen = run_companion("demo", "--log", str(run), timeout=60.0)
    text = "\n".join(seen)
    assert code == 0, text
    assert "Traceback" not in text
    assert "IAE (Table 4)" in text and "offline" in text
    metrics = json.loads((run / "metrics.json").read_text())
    for key in ("iae", "offline_iae", "rms_error_m", "max_error_m", "loop", "saturation"):
        assert key in metrics, key
    for axis in ("x", "y", "z", "phi", "theta", "psi", "sum"):
        assert metrics["offline_iae"][axis] == pytest.approx(metrics["iae"][axis], rel=1e-2)
    for name in ("mavlink.tlog", "log.npz", "log.csv", "config.yaml", "path.png",
                 "tracking_errors.png", "inputs.png"):  # fmt: skip
        assert (run / name).stat().st_size > 0, name
    assert metrics["max_error_m"] < 0.1  # the helix is tracked


def test_demo_set_overrides_reach_the_mock_and_the_offline_run(tmp_path):
    """``--set`` changes the world both sides fly: without the disturbances on both, the
    MAVLink flight still equals its offline mirror (with them on one side only it could
    not), and the mock was given the resolved config."""
    run = tmp_path / "demo"
    code, seen = run_companion(
        "demo", "--log", str(run), "--duration", "4",
        "--set", "disturbance.enabled=false", "--set", "vehicle.mass=1.8",
        timeout=60.0,
    )  # fmt: skip
    assert code == 0, "\n".join(seen)
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["iae"]["sum"] == pytest.approx(metrics["offline_iae"]["sum"], rel=1e-9)
    world = yaml.safe_load((run / "sitl_mock_config.yaml").read_text())
    assert world["disturbance"]["enabled"] is False and world["vehicle"]["mass"] == 1.8
    resolved = yaml.safe_load((run / "config_resolved.yaml").read_text())
    assert resolved["vehicle"]["mass"] == 1.8
