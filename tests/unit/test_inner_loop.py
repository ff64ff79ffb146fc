"""The position loop behind an autopilot's attitude loop (``controllers.proposed.behind_autopilot``,
``experiments.inner_loop``; docs/tuning.md, "Real autopilots: the inner loop").

Measured through the model of PX4 1.15 SIH's inner loop (0.16 s delay, 0.05 s lag, 8 ms
period; 20 s of the helix, no disturbances): the paper's position loop cycles, 0.18 rad at
0.9 Hz, rms 0.044 m; ``behind_autopilot`` 0.0012 rad, rms 0.025 m, max 0.035 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from adrc_companion.config import ConfigError, load_config, override
from adrc_companion.control.baselines.proposed import behind_autopilot, build
from adrc_companion.control.cascade import N_VEL_MEAS
from adrc_companion.control.smc import super_twisting_params
from adrc_companion.experiments.inner_loop import fly_behind_lag


@pytest.fixture(scope="module")
def cfg():
    return load_config(None)


def test_only_the_position_loop_changes(cfg):
    paper = build(cfg)
    spec = behind_autopilot(cfg, paper)
    b = cfg.controllers.proposed.behind_autopilot
    np.testing.assert_array_equal(spec.law[1], paper.law[1])
    np.testing.assert_array_equal(spec.eso[1], paper.eso[1])
    np.testing.assert_array_equal(spec.td, paper.td)
    want = super_twisting_params(b.c, b.k, b.w, True, b.boundary_layer)
    for axis in range(3):
        np.testing.assert_array_equal(spec.law[0, axis, : want.size], want)
    assert spec.eso[0, 6] == b.linear_zone
    assert spec.nominal[N_VEL_MEAS] == 0.0  # e' from the observer
    changed = np.flatnonzero(spec.nominal != paper.nominal)
    assert list(changed) == [N_VEL_MEAS]
    # The paper's spec itself is untouched (reproduce and --output actuator fly it).
    np.testing.assert_array_equal(build(cfg).law, paper.law)


def test_config_is_validated(cfg):
    assert cfg.controllers.proposed.behind_autopilot.apply == "px4"
    with pytest.raises(ConfigError, match=r"behind_autopilot\.apply"):
        override(cfg, {"controllers.proposed.behind_autopilot.apply": "sometimes"})
    with pytest.raises(ConfigError, match=r"behind_autopilot\.linear_zone"):
        override(cfg, {"controllers.proposed.behind_autopilot.linear_zone": -1.0})


def test_the_paper_loop_cycles_behind_px4s_lag_and_the_schedule_does_not(cfg):
    yaw = cfg.experiments.tracking.yaw
    paper = fly_behind_lag(build(cfg), yaw)
    assert paper.oscillation["amplitude_rad"] > 0.1, paper.oscillation
    lagged = fly_behind_lag(behind_autopilot(cfg, build(cfg)), yaw)
    assert lagged.oscillation["amplitude_rad"] < 0.005, lagged.oscillation
    assert lagged.rms_error_m < 0.04, lagged.rms_error_m
    assert lagged.max_error_m < 0.06, lagged.max_error_m
