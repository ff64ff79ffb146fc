"""The companion's configuration: the paper's parameters as typed, validated objects.

``load_config(path)`` reads a YAML file such as ``configs/paper.yaml``. The
true vehicle (``vehicle``, ``disturbance``: the simulated world) is read with
``sitl_mock``'s schema; the controller's nominal model (``nominal``) is a
separate section so that a robustness study can make the two differ.
Every error names the file, the key and what is allowed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from sitl_mock.config import (
    ConfigError,
    DisturbanceConfig,
    VehicleConfig,
    field,
    read_yaml,
    section,
)

__all__ = [
    "Config",
    "ConfigError",
    "add_config_arguments",
    "default_config_path",
    "load_config",
    "override",
    "parse_set",
    "resolved_yaml",
]

PI = math.pi


@dataclasses.dataclass(frozen=True)
class NominalModel:
    """What the controller believes about the vehicle (Section 4.4: m, g, J)."""

    mass: float = field(1.65, lo=0.01, hi=100.0, doc="kg")
    gravity: float = field(9.81, lo=0.0, hi=30.0, doc="m/s^2")
    inertia: tuple[float, float, float] = field((0.1782, 0.1782, 0.03191), lo=1e-6, hi=100.0)


@dataclasses.dataclass(frozen=True)
class Limits:
    """Actuator and command saturation of the controller (Section 4.4 gives none)."""

    thrust_min: float = field(0.0, lo=0.0, hi=1e4, doc="N")
    thrust_max: float = field(40.0, lo=0.0, hi=1e4, doc="N")
    torque_max: tuple[float, float, float] = field((2.0, 2.0, 0.5), lo=0.0, hi=1e3, doc="N m")
    tilt_max: float = field(0.6, lo=0.01, hi=1.5, doc="rad, bound on the thrust tilt")
    vz_min: float = field(1.0, lo=0.01, hi=100.0, doc="m/s^2, floor of V_z in Eq. 14")


@dataclasses.dataclass(frozen=True)
class ISTDConfig:
    """Eq. 22 constants (Section 4.1) and the attractor reading (PAPER_NOTES 1)."""

    R: float = field(30.0, lo=1e-3, hi=1e4)
    alpha: float = field(8.0, lo=1e-6, hi=1e4)
    beta: float = field(10.0, lo=1e-6, hi=1e4)
    gamma: float = field(10.0, lo=1e-6, hi=1e4)
    sigma: float = field(0.9, lo=0.01, hi=0.999, doc="p/q < 1")
    attractor: str = field("sigmoid", choices=("sigmoid", "terminal"))


@dataclasses.dataclass(frozen=True)
class HanTDConfig:
    """Eq. 60 (Section 4.2: R = 30, h = 0.001 is the caller's step)."""

    R: float = field(30.0, lo=1e-3, hi=1e6)


@dataclasses.dataclass(frozen=True)
class SigmoidTDConfig:
    """Eq. 61 (Section 4.2)."""

    R: float = field(30.0, lo=1e-3, hi=1e4)
    mu0: float = field(5.0, lo=1e-6, hi=1e4)
    mu1: float = field(5.0, lo=1e-6, hi=1e4)
    mu2: float = field(2.0, lo=1e-6, hi=1e4)
    mu3: float = field(2.0, lo=1e-6, hi=1e4)


@dataclasses.dataclass(frozen=True)
class Differentiators:
    istd: ISTDConfig = field(ISTDConfig())
    han: HanTDConfig = field(HanTDConfig())
    sigmoid: SigmoidTDConfig = field(SigmoidTDConfig())


@dataclasses.dataclass(frozen=True)
class LESOConfig:
    """Eq. 62, Table 1."""

    v1: float = field(5.0, lo=0.0, hi=1e9)
    v2: float = field(20.0, lo=0.0, hi=1e9)
    v3: float = field(50.0, lo=0.0, hi=1e9)


@dataclasses.dataclass(frozen=True)
class FTESOConfig:
    """Eq. 63, Table 1."""

    k1: float = field(5.0, lo=0.0, hi=1e9)
    k2: float = field(20.0, lo=0.0, hi=1e9)
    k3: float = field(50.0, lo=0.0, hi=1e9)
    a: float = field(0.4, lo=0.01, hi=1.0)


@dataclasses.dataclass(frozen=True)
class FXESOConfig:
    """Eq. 64, Table 1 (its mu1, mu1, mu1 read as mu1, mu2, mu3)."""

    mu1: float = field(5.0, lo=0.0, hi=1e9)
    mu2: float = field(20.0, lo=0.0, hi=1e9)
    mu3: float = field(50.0, lo=0.0, hi=1e9)
    alpha: float = field(0.8, lo=0.67, hi=1.0, doc="3 alpha - 2 must stay > 0")
    beta: float = field(1.2, lo=1.0, hi=3.0)
    gamma: float = field(2.0, lo=0.0, hi=1e6)


@dataclasses.dataclass(frozen=True)
class VGFESOConfig:
    """Eqs. 29-30, Table 1, and the reading of the adaptive gain (PAPER_NOTES 3)."""

    lambda1: float = field(0.6, lo=0.5001, hi=0.9999)
    k: float = field(50.0, lo=0.0, hi=1e9)
    epsilon: float = field(0.1, lo=1e-9, hi=1e6)
    L0: float = field(0.0, lo=0.0, hi=1e9, doc="L(0)")
    L_min: float = field(0.0, lo=0.0, hi=1e9, doc="floor of L(t)")
    rule: str = field("inside", choices=("inside", "outside", "closed_form"))
    linear_zone: float = field(
        0.0, lo=0.0, hi=1e3, doc="|e1| below which the powers are linear (m or rad; 0: none)"
    )


@dataclasses.dataclass(frozen=True)
class Observers:
    """Table 1."""

    leso: LESOConfig = field(LESOConfig())
    fteso: FTESOConfig = field(FTESOConfig())
    fxeso: FXESOConfig = field(FXESOConfig())
    vgfeso: VGFESOConfig = field(VGFESOConfig())


@dataclasses.dataclass(frozen=True)
class SuperTwistingGains:
    """Eqs. 48-51."""

    c: float = field(2.0, lo=0.0, hi=1e6)
    k: float = field(2.0, lo=0.0, hi=1e6)
    w: float = field(5.5625, lo=0.0, hi=1e6)
    feedforward: bool = field(True, doc="c e' + x_d'' in the law (PAPER_NOTES 5)")
    boundary_layer: float = field(
        0.0, lo=0.0, hi=1e6, doc="|sigma| below which the law is linear (0: none)"
    )


@dataclasses.dataclass(frozen=True)
class BehindAutopilot:
    """The position loop when an autopilot's own attitude loop is the inner loop
    (``--output attitude|rates``): gains and observer choices for its lag (docs/tuning.md,
    "Real autopilots: the inner loop"). Not part of the paper."""

    apply: str = field(
        "px4",
        choices=("px4", "always", "never"),
        doc="px4: attitude/rates outputs to a PX4 that is not sitl-mock (ArduPilot unmeasured)",
    )
    c: float = field(0.8, lo=0.0, hi=1e6, doc="1/s")
    k: float = field(0.474, lo=0.0, hi=1e6)
    w: float = field(0.075, lo=0.0, hi=1e6)
    boundary_layer: float = field(0.1, lo=0.0, hi=1e6, doc="m/s")
    linear_zone: float = field(
        1.0, lo=0.0, hi=1e3, doc="m, the position VGFESO's (the attitude ESO's is unchanged)"
    )
    velocity_from: str = field("observer", choices=("observer", "measured"))


@dataclasses.dataclass(frozen=True)
class ProposedConfig:
    """Table 3, "Proposed": ISTD + VGFESO + STW-SMC in both loops."""

    position: SuperTwistingGains = field(SuperTwistingGains(2.0, 2.0, 5.5625))
    attitude: SuperTwistingGains = field(SuperTwistingGains(2.0, 6.0, 5.5625))
    behind_autopilot: BehindAutopilot = field(BehindAutopilot())


@dataclasses.dataclass(frozen=True)
class ADRCConfig:
    """Table 3, "ADRC": Han's TD + LESO (poles at -omega0) + PD."""

    omega0: float = field(50.0, lo=0.0, hi=1e4, doc="rad/s")
    position_kp: tuple[float, float, float] = field((10.0, 15.0, 15.0), lo=0.0, hi=1e6)
    position_kd: tuple[float, float, float] = field((2.0, 1.5, 5.0), lo=0.0, hi=1e6)
    attitude_kp: float = field(900.0, lo=0.0, hi=1e6)
    attitude_kd: float = field(60.0, lo=0.0, hi=1e6)
    td: str = field("han", choices=("han", "istd", "sigmoid"))


@dataclasses.dataclass(frozen=True)
class CascadeOptions:
    """Choices the paper leaves open in the cascade (PAPER_NOTES 6, 12)."""

    compensate_gravity: bool = field(True, doc="add g to V_z explicitly (PAPER_NOTES 6)")
    velocity_from: str = field("observer", choices=("observer", "measured"))
    td_start: str = field("reference", choices=("reference", "zero"), doc="PAPER_NOTES 12")


@dataclasses.dataclass(frozen=True)
class Controllers:
    proposed: ProposedConfig = field(ProposedConfig())
    adrc: ADRCConfig = field(ADRCConfig())
    options: CascadeOptions = field(CascadeOptions())
    limits: Limits = field(Limits())


@dataclasses.dataclass(frozen=True)
class TDExperiment:
    """Section 4.2 (PAPER_NOTES 9): a noisy square wave through each TD."""

    amplitude: float = field(1.0, lo=0.0, hi=1e3)
    period: float = field(10.0, lo=0.01, hi=1e4, doc="s")
    noise_variance: float = field(0.01, lo=0.0, hi=1e3, doc="the paper's 'covariance 0.01'")
    noise_rate: float = field(1000.0, lo=1.0, hi=1e6, doc="Hz, noise sample rate")
    duration: float = field(20.0, lo=0.1, hi=1e4, doc="s")
    dt: float = field(0.001, lo=1e-6, hi=0.1, doc="s")
    R_values: tuple[float, ...] = field((5.0, 10.0, 15.0, 20.0, 30.0, 50.0), lo=0.1, hi=1e4)


@dataclasses.dataclass(frozen=True)
class ESOExperiment:
    """Section 4.3 (PAPER_NOTES 10): four ESOs on the attitude channel of Eq. 65."""

    duration: float = field(20.0, lo=0.1, hi=1e4, doc="s")
    dt: float = field(0.001, lo=1e-6, hi=0.1, doc="s")
    truth: str = field("prescribed", choices=("prescribed",))
    settle_band: float = field(0.05, lo=0.0, hi=1.0, doc="fraction of the signal's peak")
    settle_floor: float = field(0.0, lo=0.0, hi=1e3, doc="absolute band floor")


@dataclasses.dataclass(frozen=True)
class TrackingExperiment:
    """Section 4.4 (PAPER_NOTES 11): the helix of Eq. 66 under Eqs. 65-66 disturbances."""

    duration: float = field(20.0, lo=0.1, hi=1e4, doc="s, one turn of the helix")
    dt: float = field(0.001, lo=1e-5, hi=0.1, doc="s, control and plant step")
    start: str = field("on_reference", choices=("on_reference", "origin"))
    yaw: float = field(PI / 3.0, lo=-PI, hi=PI, doc="rad, psi_d of Eq. 65")
    attitude_error_against: str = field("filtered", choices=("filtered", "raw"))
    position_error_against: str = field("raw", choices=("raw", "filtered"))


@dataclasses.dataclass(frozen=True)
class Experiments:
    td: TDExperiment = field(TDExperiment())
    eso: ESOExperiment = field(ESOExperiment())
    tracking: TrackingExperiment = field(TrackingExperiment())
    seed: int = field(1, lo=0, hi=2**32 - 1)


@dataclasses.dataclass(frozen=True)
class Config:
    """The whole file; ``source`` is where it came from."""

    vehicle: VehicleConfig
    disturbance: DisturbanceConfig
    nominal: NominalModel
    differentiators: Differentiators
    observers: Observers
    controllers: Controllers
    experiments: Experiments
    source: str = "<defaults>"

    def replace(self, **changes) -> Config:
        return dataclasses.replace(self, **changes)


_SECTIONS = {
    "nominal": NominalModel,
    "differentiators": Differentiators,
    "observers": Observers,
    "controllers": Controllers,
    "experiments": Experiments,
}
_WORLD = {"vehicle": VehicleConfig, "disturbance": DisturbanceConfig}


def default_config_path() -> Path:
    """``configs/paper.yaml`` under the working directory, else the one installed with the
    package (``configs/paper.yaml`` of the checkout links to it)."""
    for candidate in (
        Path.cwd() / "configs" / "paper.yaml",
        Path(__file__).resolve().parent / "configs" / "paper.yaml",
    ):
        if candidate.exists():
            return candidate
    raise ConfigError("configs/paper.yaml not found; pass --config FILE")


def load_config(path: str | Path | None = None) -> Config:
    """Read and validate a config file (default: ``configs/paper.yaml``)."""
    path = Path(path) if path is not None else default_config_path()
    data = read_yaml(path)
    known = {*_SECTIONS, *_WORLD}
    unknown = sorted(map(str, set(data) - known))
    if unknown:
        raise ConfigError(
            f"{path}: unknown section {unknown[0]!r}; allowed: {', '.join(sorted(known))}"
        )
    parts = {
        name: section(cls, data.get(name), f"{path}: {name}")
        for name, cls in {**_WORLD, **_SECTIONS}.items()
    }
    return Config(**parts, source=str(path))


def _override_one(obj: Any, parts: list[str], value: Any, path: str) -> Any:
    """``obj`` with the field at ``parts`` replaced; the leaf is validated like a YAML value."""
    name, rest = parts[0], parts[1:]
    names = [f.name for f in dataclasses.fields(obj)] if dataclasses.is_dataclass(obj) else []
    if name not in names:
        allowed = ", ".join(names) if names else "none (not a section)"
        raise ConfigError(f"override {path!r}: unknown field {name!r}; allowed: {allowed}")
    if rest:
        value = _override_one(getattr(obj, name), rest, value, path)
    else:
        parent = path.rpartition(".")[0] or "<config>"
        value = getattr(section(type(obj), {name: value}, parent), name)
    return dataclasses.replace(obj, **{name: value})


def override(cfg: Config, changes: Mapping[str, Any]) -> Config:
    """``cfg`` with each dotted path of ``changes`` set to its value (``dataclasses.replace``).

    Raises ``ConfigError`` naming the path if a field is unknown or the value
    is not allowed there (wrong type, out of range, not one of the choices).
    """
    for path, value in changes.items():
        cfg = _override_one(cfg, path.split("."), value, path)
    return cfg


def parse_set(items: list[str]) -> dict[str, Any]:
    """``["a.b=1", "c=[1, 2]"]`` -> ``{"a.b": 1, "c": (1, 2)}``; values are read as YAML."""
    changes: dict[str, Any] = {}
    for item in items:
        path, sep, text = item.partition("=")
        if not sep or not path:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. experiments.eso.dt=1e-4")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {item!r}: value is not valid YAML: {exc}") from None
        changes[path.strip()] = tuple(value) if isinstance(value, list) else value
    return changes


def _plain(value: Any) -> Any:
    """Tuples as lists, for ``yaml.safe_dump``."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def resolved_yaml(cfg: Config) -> str:
    """Every value of ``cfg`` (after overrides) as YAML that ``load_config`` reads back."""
    resolved = {
        f.name: _plain(dataclasses.asdict(getattr(cfg, f.name)))
        for f in dataclasses.fields(cfg)
        if f.name != "source"
    }
    return (
        f"# Every value of this config (source: {cfg.source}), after overrides.\n"
        + yaml.safe_dump(resolved, sort_keys=False)
    )


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config FILE`` and ``--set KEY=VALUE`` (repeatable), as every command takes them."""
    parser.add_argument("--config", type=Path, help="YAML config (default: configs/paper.yaml)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config value (repeatable), e.g. --set "
        "controllers.proposed.position.boundary_layer=0.2",
    )
