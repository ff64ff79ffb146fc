"""The paper's controller: ISTD + VGFESO + STW-SMC in both loops (Table 3, "Proposed")."""

from __future__ import annotations

import dataclasses

import numpy as np

from ...config import Config
from .. import specs
from ..cascade import N_VEL_MEAS, CascadeSpec
from ..differentiators import TD_ISTD
from ..feedback import LAW_SUPER_TWISTING
from ..observers import ESO_VARIABLE_GAIN
from ..smc import super_twisting_params


def build(cfg: Config) -> CascadeSpec:
    p, a = cfg.controllers.proposed.position, cfg.controllers.proposed.attitude
    return specs.assemble(
        cfg,
        "Proposed",
        TD_ISTD,
        specs.istd(cfg.differentiators.istd),
        ESO_VARIABLE_GAIN,
        specs.vgfeso(cfg.observers.vgfeso),
        LAW_SUPER_TWISTING,
        np.tile(super_twisting_params(p.c, p.k, p.w, p.feedforward, p.boundary_layer), (3, 1)),
        np.tile(super_twisting_params(a.c, a.k, a.w, a.feedforward, a.boundary_layer), (3, 1)),
    )


def behind_autopilot(cfg: Config, spec: CascadeSpec) -> CascadeSpec:
    """``spec`` (built by ``build``) with the position loop of
    ``controllers.proposed.behind_autopilot``: for an autopilot whose attitude loop, not the
    companion's, follows the attitude command.

    Three changes, each for a measured cause (docs/tuning.md, "Real autopilots: the inner
    loop"): the law's gains (Eqs. 48-51) put the loop's crossover below what the inner
    loop's lag (about 0.2 s on PX4) allows; the position VGFESO (Eq. 29) is linear over a
    wide zone, since in its default zone of 1e-4 m its gains are far too high to be stepped
    at a telemetry period of 8 ms and amplify the estimate's noise; and the surface's
    ``e'`` comes from the observer's ``z2`` (consistent with the measured position) rather
    than the autopilot's velocity, which disagrees with its own position estimate. The
    attitude loop is left as it is (the autopilot flies it); the velocity choice is one
    flag for both loops, and the attitude loop's is not flown.
    """
    b = cfg.controllers.proposed.behind_autopilot
    law = spec.law.copy()
    law[0, :, :] = 0.0
    stw = super_twisting_params(
        b.c, b.k, b.w, cfg.controllers.proposed.position.feedforward, b.boundary_layer
    )
    law[0, :, : stw.size] = stw
    eso = spec.eso.copy()
    eso[0] = specs.vgfeso(dataclasses.replace(cfg.observers.vgfeso, linear_zone=b.linear_zone))
    nominal = spec.nominal.copy()
    nominal[N_VEL_MEAS] = b.velocity_from == "measured"
    return dataclasses.replace(spec, law=law, eso=eso, nominal=nominal)
