"""The limit cycle of the attitude command (issue 2, PAPER_NOTES 5): gone with the chosen
config, back as soon as either of its two remedies is taken away.

The Table 4 scenario (20 s of the helix), Proposed; the measure is the largest spectral
peak of the desired roll/pitch above 1 Hz over the second half of the run
(``spectrum.attitude_oscillation``). Measured (rad, 1 ms control period; the VGFESO's
linear zone, the position STW's boundary layer):

    linear zone  boundary layer  peak               Proposed IAE sum
    1e-4         0.1             0.0016 at 1.1 Hz   0.939  (configs/paper.yaml)
    0            0.1             0.0172 at 5.7 Hz   0.941
    1e-4         0               0.0218 at 2.1 Hz   0.946
    0            0               0.0177 at 5.8 Hz   0.972  (Eqs. 29 and 50-51 exactly)

At the demo's 2 ms period the chosen config gives 0.0026 rad (0.0400 with neither).
"""

from __future__ import annotations

import pytest

from adrc_companion.config import load_config, override
from adrc_companion.experiments.spectrum import attitude_oscillation
from adrc_companion.experiments.tracking import simulate_tracking

pytestmark = pytest.mark.slow

ZONE = "observers.vgfeso.linear_zone"
LAYER = "controllers.proposed.position.boundary_layer"


def oscillation(control_period: float | None = None, **changes: float) -> float:
    cfg = override(load_config(), {ZONE if k == "zone" else LAYER: v for k, v in changes.items()})
    run = simulate_tracking(cfg, "Proposed", control_period=control_period)
    return attitude_oscillation(run)["amplitude_rad"]


@pytest.mark.parametrize("control_period", [None, 0.002], ids=["1ms", "2ms"])
def test_the_chosen_config_has_no_limit_cycle(control_period):
    assert load_config().observers.vgfeso.linear_zone > 0.0
    assert load_config().controllers.proposed.position.boundary_layer > 0.0
    assert oscillation(control_period) < 0.005


@pytest.mark.parametrize(
    "removed",
    [{"zone": 0.0}, {"layer": 0.0}, {"zone": 0.0, "layer": 0.0}],
    ids=["no_linear_zone", "no_boundary_layer", "neither"],
)
def test_without_either_remedy_the_cycle_returns(removed):
    assert oscillation(**removed) > 0.01
