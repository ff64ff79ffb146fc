"""``--output attitude`` (and ``rates``) through the mock's PX4-like attitude/rate loops.

Bound reached (lockstep, 500 Hz, paper config with its disturbances, 10 s of helix after a
2.4 s take-off): position error against the raw helix rms ~0.026 m, max ~0.04 m; asserted
with margin: rms < 0.04 m, max < 0.06 m.

The position loop for a real autopilot's lag (``behind_autopilot.apply=always``) on the same
flight: rms 0.133 m, max 0.234 m, oscillation 0.0007 rad. Its loop is about a third as fast
(crossover 2.3 rad/s): it rejects the paper's disturbances (Eqs. 65-66) and the take-off's
last error more slowly (docs/tuning.md, "Real autopilots: the inner loop"); asserted: rms
< 0.2 m, no cycle.
"""

from __future__ import annotations

import json

import pytest
from companion_helpers import CONFIG, run_companion

pytestmark = pytest.mark.network


def fly(mock_factory, tmp_path, output, trajectory, duration, *extra):
    mock = mock_factory("--config", str(CONFIG), "--lockstep", "--period", "0.002",
                        "--lockstep-timeout", "5")  # fmt: skip
    run = tmp_path / output
    code, seen = run_companion(
        "fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--config", str(CONFIG),
        "--lockstep", "--output", output, "--trajectory", trajectory,
        "--duration", str(duration), "--log", str(run), *extra,
        timeout=60.0,
    )  # fmt: skip
    assert code == 0, "\n".join(seen)
    assert "Traceback" not in "\n".join(seen)
    return json.loads((run / "metrics.json").read_text())


def test_attitude_output_tracks_the_helix(mock_factory, tmp_path):
    m = fly(mock_factory, tmp_path, "attitude", "helix", 10.0)
    assert m["output"] == "attitude"
    assert m["rms_error_m"] < 0.04, m["rms_error_m"]
    assert m["max_error_m"] < 0.06, m["max_error_m"]
    assert m["saturation"]["any_pct"] < 1.0
    assert m["companion"]["behind_autopilot"] is False  # sitl-mock: the paper's loop


def test_behind_autopilot_gains_track_on_the_mock_too(mock_factory, tmp_path):
    m = fly(mock_factory, tmp_path, "attitude", "helix", 10.0,
            "--set", "controllers.proposed.behind_autopilot.apply=always")  # fmt: skip
    assert m["companion"]["behind_autopilot"] is True
    assert m["rms_error_m"] < 0.2, m["rms_error_m"]
    assert m["attitude_oscillation"]["amplitude_rad"] < 0.01, m["attitude_oscillation"]


def test_rates_output_holds_a_hover(mock_factory, tmp_path):
    m = fly(mock_factory, tmp_path, "rates", "hover", 4.0)
    assert m["output"] == "rates"
    assert m["max_error_m"] < 0.1, m["max_error_m"]
