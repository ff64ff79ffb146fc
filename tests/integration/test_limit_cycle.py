"""The limit cycle of the attitude command (issue 2, PAPER_NOTES 5): gone with the chosen
config, back as soon as either of its two remedies is taken away.

Proposed on the Table 4 scenario (20 s of the helix) and hovering at its start point
under the same disturbances. The measure is the largest spectral peak of the desired
roll/pitch above 0.3 Hz over the second half of the run
(``spectrum.attitude_oscillation``). Measured (rad, 1 ms control period; the VGFESO's
linear zone, the position STW's boundary layer):

    linear zone  boundary layer  helix              hover               helix IAE sum
    1e-4         0.1             0.0072 at 0.7 Hz   0.00078 at 0.8 Hz   0.939  (paper.yaml)
    0            0.1             0.0172 at 5.7 Hz   0.0180 at 5.7 Hz    0.941
    1e-4         0               0.0218 at 2.1 Hz   0.0202 at 2.1 Hz    0.946
    0            0               0.0177 at 5.8 Hz   0.0184 at 5.8 Hz    0.972  (Eqs. 29, 50-51)

A cycle is the same in hover as on the helix. The chosen config's 0.7 Hz peak on the
helix is not one: it is the loop ringing after the position ISTD's kinks at the helix's
velocity reversals, and it is not there in hover. At the demo's 2 ms period the chosen
config gives 0.0071 rad on the helix (0.0400 at 4.2 Hz with neither remedy).
"""

from __future__ import annotations

import math

import pytest

from adrc_companion.config import load_config, override
from adrc_companion.experiments.spectrum import attitude_oscillation
from adrc_companion.experiments.tracking import simulate_tracking
from adrc_companion.trajectories import Hover

pytestmark = pytest.mark.slow

ZONE = "observers.vgfeso.linear_zone"
LAYER = "controllers.proposed.position.boundary_layer"
HOVER = Hover((0.5, 0.0, 0.8), math.pi / 3)


def oscillation(control_period=None, trajectory=None, **changes: float) -> float:
    cfg = override(load_config(), {ZONE if k == "zone" else LAYER: v for k, v in changes.items()})
    run = simulate_tracking(cfg, "Proposed", control_period=control_period, trajectory=trajectory)
    return attitude_oscillation(run)["amplitude_rad"]


@pytest.mark.parametrize(
    ("control_period", "trajectory", "bound"),
    [(None, None, 0.01), (0.002, None, 0.01), (None, HOVER, 0.002)],
    ids=["helix_1ms", "helix_2ms", "hover_1ms"],
)
def test_the_chosen_config_has_no_limit_cycle(control_period, trajectory, bound):
    cfg = load_config()
    assert cfg.observers.vgfeso.linear_zone > 0.0
    assert cfg.controllers.proposed.position.boundary_layer > 0.0
    assert oscillation(control_period, trajectory) < bound


@pytest.mark.parametrize(
    ("removed", "trajectory"),
    [
        ({"zone": 0.0}, None),
        ({"layer": 0.0}, None),
        ({"zone": 0.0, "layer": 0.0}, None),
        ({"zone": 0.0, "layer": 0.0}, HOVER),
    ],
    ids=["no_linear_zone", "no_boundary_layer", "neither", "neither_hover"],
)
def test_without_either_remedy_the_cycle_returns(removed, trajectory):
    assert oscillation(trajectory=trajectory, **removed) > 0.015
