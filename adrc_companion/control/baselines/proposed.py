"""The paper's controller: ISTD + VGFESO + STW-SMC in both loops (Table 3, "Proposed")."""

from __future__ import annotations

import numpy as np

from ...config import Config
from .. import specs
from ..cascade import CascadeSpec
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
