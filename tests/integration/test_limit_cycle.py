"""The limit cycle of the attitude command (issue 2, PAPER_NOTES 5): gone with the chosen
config, back as soon as either of its two remedies is taken away.

Proposed on the Table 4 scenario (20 s of the helix) and hovering at its start point
under the same disturbances. The measure is the largest spectral peak of the desired
roll/pitch over the second half of the run (``spectrum.attitude_oscillation``), above
0.3 Hz and above 1 Hz. Measured (rad, 1 ms control period; the VGFESO's linear zone,
the position STW's boundary layer):

    zone  layer  helix > 0.3 Hz     helix > 1 Hz        hover > 0.3 Hz     helix IAE sum
    1e-4  0.1    0.0072 at 0.7 Hz   0.0016 at 1.1 Hz    0.00078 at 0.8 Hz  0.939 (paper.yaml)
    0     0.1    0.0170 at 5.7 Hz   0.0170 at 5.7 Hz    0.0171 at 5.7 Hz   0.940
    1e-4  0      0.0218 at 2.1 Hz   0.0218 at 2.1 Hz    0.0202 at 2.1 Hz   0.946
    0     0      0.0187 at 5.7 Hz   0.0187 at 5.7 Hz    0.0121 at 5.7 Hz   1.035 (Eqs. 29, 50-51)

A cycle is the same in hover as on the helix. The chosen config's 0.7 Hz peak on the
helix is not one: it is the loop ringing after the position ISTD's kinks at the helix's
velocity reversals, and it is not there in hover; the cycles are at 2-6 Hz, so the
helix cases are judged above 1 Hz. Without the remedies the figures are chaotic: a
last-bit change of the arithmetic moves them by tens of percent (0.0149 at 2.5 Hz and
0.0167 in hover with libm's functions, before the lanes kernel), the chosen config's by
less than 1e-10. At the demo's 2 ms period the chosen config gives 0.0071 rad on the
helix (0.0026 above 1 Hz; 0.036 at 4.2 Hz with neither remedy).
"""

from __future__ import annotations

import math

import pytest

from adrc_companion.config import load_config, override
from adrc_companion.experiments.spectrum import CYCLE_MIN_HZ, attitude_oscillation
from adrc_companion.experiments.tracking import TrackingRun, simulate_tracking
from adrc_companion.trajectories import Hover

pytestmark = pytest.mark.slow

ZONE = "observers.vgfeso.linear_zone"
LAYER = "controllers.proposed.position.boundary_layer"
HOVER = Hover((0.5, 0.0, 0.8), math.pi / 3)
#: The cycles without the remedies are at 2-6 Hz, the helix's ringing at 0.7 Hz (Hz).
CYCLE_BAND_HZ = 1.0


def flown(control_period=None, trajectory=None, **changes) -> TrackingRun:
    cfg = override(load_config(), {ZONE if k == "zone" else LAYER: v for k, v in changes.items()})
    return simulate_tracking(cfg, "Proposed", control_period=control_period, trajectory=trajectory)


def oscillation(run: TrackingRun, min_hz: float = CYCLE_MIN_HZ) -> float:
    return attitude_oscillation(run, min_hz)["amplitude_rad"]


@pytest.mark.parametrize(
    ("control_period", "trajectory", "bound"),
    [(None, None, 0.01), (0.002, None, 0.01), (None, HOVER, 0.002)],
    ids=["helix_1ms", "helix_2ms", "hover_1ms"],
)
def test_the_chosen_config_has_no_limit_cycle(control_period, trajectory, bound):
    cfg = load_config()
    assert cfg.observers.vgfeso.linear_zone > 0.0
    assert cfg.controllers.proposed.position.boundary_layer > 0.0
    run = flown(control_period, trajectory)
    assert oscillation(run) < bound
    if trajectory is None:
        assert oscillation(run, CYCLE_BAND_HZ) < 0.004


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
    assert oscillation(flown(trajectory=trajectory, **removed), CYCLE_BAND_HZ) > 0.01
