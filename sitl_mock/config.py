"""Typed, validated configuration: YAML -> frozen dataclasses.

The machinery here (``ConfigError``, ``section``) is generic; the schema of
the sections that describe the *simulated world* (``vehicle``,
``disturbance``) lives here too, because they belong to the vehicle side.
The companion reads its own sections with the same machinery (importing
``sitl_mock`` is the allowed direction; the mock never imports the companion).

Every field is declared with its type and an allowed range in the
dataclass metadata; an unknown key, a wrong type or an out-of-range value
raises ``ConfigError`` naming the file, the dotted key and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value is missing, unknown, mistyped or out of range."""


def field(default: Any = dataclasses.MISSING, *, lo=None, hi=None, choices=None, doc=""):
    """A dataclass field with validation metadata (``lo <= x <= hi``, or ``x in choices``)."""
    meta = {"lo": lo, "hi": hi, "choices": choices, "doc": doc}
    return dataclasses.field(default=default, metadata=meta)


def _allowed(meta: Mapping[str, Any]) -> str:
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and hi is not None:
        return f"a value in [{lo}, {hi}]"
    if lo is not None:
        return f"a value >= {lo}"
    if hi is not None:
        return f"a value <= {hi}"
    return "any value"


def _check_range(value: float, meta: Mapping[str, Any], where: str) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    open_ended = (value > 0 and hi is None) or (value < 0 and lo is None)
    if not math.isfinite(value) and not (math.isinf(value) and open_ended):
        raise ConfigError(f"{where}: {value!r} is not finite; expected {_allowed(meta)}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise ConfigError(f"{where}: {value!r} is out of range; expected {_allowed(meta)}")


#: PyYAML (YAML 1.1) reads ``1e-4`` as a string, wanting ``1.0e-4``; numbers are
#: accepted in the form people type them.
_EXPONENT_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")


def _convert(tp: Any, raw: Any, meta: Mapping[str, Any], where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return section(tp, raw, where)
    if origin in (types.UnionType, typing.Union):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return None if raw is None else _convert(args[0], raw, meta, where)
    if origin is tuple:
        (item,) = {a for a in typing.get_args(tp) if a is not Ellipsis}
        if not isinstance(raw, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {type(raw).__name__} {raw!r}")
        n = len(typing.get_args(tp))
        if Ellipsis not in typing.get_args(tp) and len(raw) != n:
            raise ConfigError(f"{where}: expected a list of {n} values, got {len(raw)}")
        return tuple(_convert(item, r, meta, f"{where}[{i}]") for i, r in enumerate(raw))
    if tp is float:
        if isinstance(raw, str) and _EXPONENT_NUMBER.fullmatch(raw.strip()):
            raw = float(raw)
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ConfigError(f"{where}: expected a number, got {type(raw).__name__} {raw!r}")
        _check_range(float(raw), meta, where)
        return float(raw)
    if tp is int:
        if isinstance(raw, bool) or not isinstance(raw, int):
            raise ConfigError(f"{where}: expected an integer, got {type(raw).__name__} {raw!r}")
        _check_range(float(raw), meta, where)
        return raw
    if tp is bool:
        if not isinstance(raw, bool):
            raise ConfigError(f"{where}: expected true or false, got {raw!r}")
        return raw
    if tp is str:
        if not isinstance(raw, str):
            raise ConfigError(f"{where}: expected a string, got {type(raw).__name__} {raw!r}")
        if meta.get("choices") and raw not in meta["choices"]:
            raise ConfigError(f"{where}: {raw!r} is not allowed; expected {_allowed(meta)}")
        return raw
    raise TypeError(f"unsupported config type {tp!r} at {where}")


def section(cls: type[T], raw: Any, where: str) -> T:
    """Build dataclass ``cls`` from mapping ``raw``; ``where`` prefixes every error."""
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(raw).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(map(str, set(raw) - set(fields)))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r}; allowed keys: {', '.join(sorted(fields))}"
        )
    values = {}
    for name, f in fields.items():
        key = f"{where}.{name}"
        if name in raw:
            values[name] = _convert(hints[name], raw[name], f.metadata, key)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{key}: required key is missing; expected {_allowed(f.metadata)}")
    return cls(**values)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, turning parse errors into ``ConfigError`` naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    return data


# --------------------------------------------------------------------------- world schema


@dataclasses.dataclass(frozen=True)
class VehicleConfig:
    """The true quadrotor (Section 4.4). Frame: paper z-up world, FLU body."""

    mass: float = field(1.65, lo=0.01, hi=100.0, doc="kg")
    gravity: float = field(9.81, lo=0.0, hi=30.0, doc="m/s^2")
    inertia: tuple[float, float, float] = field((0.1782, 0.1782, 0.03191), lo=1e-6, hi=100.0)
    rotor_inertia: float = field(0.000099, lo=0.0, hi=1.0, doc="J_r, kg m^2 (Eq. 5)")
    drag: tuple[float, float, float] = field(
        (0.005567, 0.005567, 0.005567), lo=0.0, hi=10.0, doc="k_x, k_y, k_z in N s/m (Eq. 9)"
    )
    arm_length: float = field(0.225, lo=0.01, hi=5.0, doc="l, m")
    thrust_coefficient: float = field(1.2e-5, lo=1e-9, hi=1.0, doc="kappa, N s^2 (Eq. 6)")
    moment_coefficient: float = field(2.0e-7, lo=1e-12, hi=1.0, doc="c_N, N m s^2 (Eq. 6)")
    max_rotor_thrust: float = field(math.inf, lo=0.0, doc="N per rotor; inf = no limit")
    min_rotor_thrust: float = field(
        0.0, hi=0.0, doc="N per rotor; 0 = rotors only push, -inf = the paper's ideal wrench"
    )
    motor_time_constant: float = field(0.0, lo=0.0, hi=1.0, doc="s; 0 = no lag")


@dataclasses.dataclass(frozen=True)
class AxisDisturbance:
    """``offset + sum(a * sin(w t + p))`` over ``terms = [[a, w, p], ...]``."""

    offset: float = field(0.0, lo=-1e3, hi=1e3)
    terms: tuple[tuple[float, float, float], ...] = field((), lo=-1e3, hi=1e3)


@dataclasses.dataclass(frozen=True)
class Vector3Disturbance:
    x: AxisDisturbance = field(AxisDisturbance())
    y: AxisDisturbance = field(AxisDisturbance())
    z: AxisDisturbance = field(AxisDisturbance())


@dataclasses.dataclass(frozen=True)
class DisturbanceConfig:
    """External disturbances (Eqs. 65, 66), in the paper's z-up frame.

    ``position_units``: ``acceleration`` adds d to the acceleration as Eq. 9
    prints it; ``force`` divides it by the mass (Eq. 8). ``attitude_units``:
    ``torque`` enters Eq. 7 as N_d (divided by J); ``acceleration`` adds it
    to the angular acceleration (PAPER_NOTES 8).
    """

    enabled: bool = field(True)
    position_units: str = field("acceleration", choices=("acceleration", "force"))
    attitude_units: str = field("torque", choices=("torque", "acceleration"))
    position: Vector3Disturbance = field(Vector3Disturbance())
    attitude: Vector3Disturbance = field(Vector3Disturbance())


def load_world(path: str | Path) -> tuple[VehicleConfig, DisturbanceConfig]:
    """The ``vehicle`` and ``disturbance`` sections of a config file; other sections are ignored."""
    data = read_yaml(path)
    return (
        section(VehicleConfig, data.get("vehicle"), f"{path}: vehicle"),
        section(DisturbanceConfig, data.get("disturbance"), f"{path}: disturbance"),
    )
