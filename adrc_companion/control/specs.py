"""Build a ``CascadeSpec`` from the configuration: the parts every controller shares."""

from __future__ import annotations

import numpy as np

from ..config import Config, ISTDConfig, VGFESOConfig
from ._channels import block_params
from .cascade import CascadeSpec, nominal_vector
from .differentiators import N_TD_PARAMS, TD_HAN, TD_ISTD, TD_SIGMOID, istd_params
from .feedback import N_LAW_PARAMS
from .observers import vgfeso_params


def nominal(cfg: Config) -> np.ndarray:
    """The controller's model and limits from ``nominal`` and ``controllers.limits``."""
    lim, opt, nom = cfg.controllers.limits, cfg.controllers.options, cfg.nominal
    return nominal_vector(
        nom.mass,
        nom.gravity,
        nom.inertia,
        (lim.thrust_min, lim.thrust_max),
        lim.torque_max,
        lim.tilt_max,
        lim.vz_min,
        opt.compensate_gravity,
        opt.velocity_from == "measured",
    )


def istd(c: ISTDConfig) -> np.ndarray:
    return istd_params(c.R, c.alpha, c.beta, c.gamma, c.sigma, c.attractor)


def td(cfg: Config, name: str) -> tuple[int, np.ndarray]:
    """(kind, params) of the TD called ``name`` in ``differentiators``."""
    d = cfg.differentiators
    if name == "istd":
        return TD_ISTD, istd(d.istd)
    if name == "han":
        return TD_HAN, block_params(np.array([d.han.R]), N_TD_PARAMS)
    s = d.sigmoid
    return TD_SIGMOID, block_params(np.array([s.R, s.mu0, s.mu1, s.mu2, s.mu3]), N_TD_PARAMS)


def vgfeso(c: VGFESOConfig) -> np.ndarray:
    return vgfeso_params(c.lambda1, c.k, c.epsilon, c.L0, c.L_min, c.rule, c.linear_zone)


def assemble(
    cfg: Config,
    name: str,
    td_kind: int,
    td_params: np.ndarray,
    eso_kind: int,
    eso_params: np.ndarray,
    law_kind: int,
    position_law: np.ndarray,
    attitude_law: np.ndarray,
) -> CascadeSpec:
    """A spec with the same TD and ESO in both loops; laws given per axis, (3, k) each."""
    law = np.zeros((2, 3, N_LAW_PARAMS))
    law[0, :, : position_law.shape[1]] = position_law
    law[1, :, : attitude_law.shape[1]] = attitude_law
    kinds = np.array([td_kind, eso_kind, law_kind] * 2, dtype=np.int64)
    return CascadeSpec(
        name=name,
        kinds=kinds,
        td=np.stack([td_params, td_params]),
        eso=np.stack([eso_params, eso_params]),
        law=law,
        nominal=nominal(cfg),
        td_from_reference=cfg.controllers.options.td_start == "reference",
    )
