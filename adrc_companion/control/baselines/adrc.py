"""The paper's ADRC baseline: TD + LESO (poles at -omega0) + PD in both loops (Table 3)."""

from __future__ import annotations

import numpy as np

from ...config import Config
from .. import specs
from .._channels import block_params
from ..cascade import CascadeSpec
from ..feedback import LAW_PD
from ..observers import ESO_LINEAR, N_ESO_PARAMS


def build(cfg: Config) -> CascadeSpec:
    c = cfg.controllers.adrc
    w0 = c.omega0
    td_kind, td_params = specs.td(cfg, c.td)
    return specs.assemble(
        cfg,
        "ADRC",
        td_kind,
        td_params,
        ESO_LINEAR,
        block_params(np.array([3 * w0, 3 * w0**2, w0**3]), N_ESO_PARAMS),
        LAW_PD,
        np.column_stack([c.position_kp, c.position_kd, np.zeros(3)]),
        np.tile([c.attitude_kp, c.attitude_kd, 0.0], (3, 1)),
    )
