"""Configuration: configs/paper.yaml holds the paper's values; bad files raise ConfigError
naming the file, the dotted key and what is allowed."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from adrc_companion.config import (
    Config,
    ConfigError,
    SuperTwistingGains,
    VGFESOConfig,
    default_config_path,
    load_config,
    override,
    parse_set,
)

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.yaml"


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config()


def test_default_path_is_the_checkouts_paper_yaml(cfg):
    assert default_config_path() == PAPER
    assert cfg.source == str(PAPER)
    assert load_config(PAPER) == cfg


def test_vehicle_section_4_4(cfg):
    v = cfg.vehicle
    assert v.mass == 1.65
    assert v.gravity == 9.81
    assert v.inertia == (0.1782, 0.1782, 0.03191)
    assert v.rotor_inertia == 0.000099
    assert v.arm_length == 0.225
    assert v.drag == (0.005567, 0.005567, 0.005567)
    assert v.max_rotor_thrust == math.inf
    assert v.motor_time_constant == 0.0
    assert (cfg.nominal.mass, cfg.nominal.gravity, cfg.nominal.inertia) == (
        v.mass,
        v.gravity,
        v.inertia,
    )


def test_differentiators_section_4_1_and_4_2(cfg):
    istd = cfg.differentiators.istd
    assert (istd.R, istd.alpha, istd.beta, istd.gamma, istd.sigma) == (30.0, 8.0, 10.0, 10.0, 0.9)
    assert istd.attractor == "sigmoid"
    assert cfg.differentiators.han.R == 30.0
    s = cfg.differentiators.sigmoid
    assert (s.R, s.mu0, s.mu1, s.mu2, s.mu3) == (30.0, 5.0, 5.0, 2.0, 2.0)


def test_observers_table_1(cfg):
    o = cfg.observers
    assert (o.leso.v1, o.leso.v2, o.leso.v3) == (5.0, 20.0, 50.0)
    assert (o.fteso.k1, o.fteso.k2, o.fteso.k3, o.fteso.a) == (5.0, 20.0, 50.0, 0.4)
    f = o.fxeso
    assert (f.mu1, f.mu2, f.mu3, f.alpha, f.beta, f.gamma) == (5.0, 20.0, 50.0, 0.8, 1.2, 2.0)
    vg = o.vgfeso
    assert (vg.lambda1, vg.k, vg.epsilon) == (0.6, 50.0, 0.1)
    assert vg.rule == "inside"
    assert vg.L0 == 50.0
    # Not in the paper: the linear zone that stops the 1 ms chatter (paper-notes, point 5).
    assert vg.linear_zone == 1e-4
    assert VGFESOConfig().linear_zone == 0.0


def test_controllers_table_3(cfg):
    a = cfg.controllers.adrc
    assert a.omega0 == 50.0
    assert a.position_kp == (10.0, 15.0, 15.0)  # k_x1, k_y1, k_z1
    assert a.position_kd == (2.0, 1.5, 5.0)  # k_x2, k_y2, k_z2
    assert (a.attitude_kp, a.attitude_kd) == (900.0, 60.0)  # k_1, k_2
    assert a.td == "han"
    p = cfg.controllers.proposed
    # The position loop's w departs from Table 3's 5.5625 (docs/paper-notes.md, point 5);
    # the schema's default keeps the printed value.
    assert (p.position.c, p.position.k, p.position.w) == (2.0, 2.0, 0.5)
    assert SuperTwistingGains().w == 5.5625
    assert (p.attitude.c, p.attitude.k, p.attitude.w) == (2.0, 6.0, 5.5625)
    # The boundary layer that removes the limit cycle; the schema's default is the exact law.
    assert (p.position.boundary_layer, p.attitude.boundary_layer) == (0.1, 0.0)
    assert SuperTwistingGains().boundary_layer == 0.0


@pytest.mark.parametrize("text", ["1e-4", "1E-4", "+1e-4", "1.e-4", ".1e-3"])
def test_exponent_numbers_without_a_dot_are_numbers(tmp_path, text):
    """PyYAML reads 1e-4 as a string; the config and --set take it as the number people mean."""
    path = tmp_path / "exp.yaml"
    path.write_text(f"experiments:\n  eso:\n    dt: {text}\n")
    assert load_config(path).experiments.eso.dt == pytest.approx(1e-4, rel=1e-15)
    changed = override(load_config(), parse_set([f"observers.vgfeso.linear_zone={text}"]))
    assert changed.observers.vgfeso.linear_zone == pytest.approx(1e-4, rel=1e-15)


def test_a_string_that_only_looks_like_a_number_is_still_an_error(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("experiments:\n  eso:\n    dt: 1e-4s\n")
    with pytest.raises(ConfigError, match=r"experiments\.eso\.dt: expected a number"):
        load_config(path)


def test_disturbance_and_experiments(cfg):
    d = cfg.disturbance
    assert d.enabled
    assert (d.position_units, d.attitude_units) == ("acceleration", "acceleration")
    assert d.position.x.terms == ((0.2, 0.2, 0.0), (0.1, 0.3, math.pi / 2))
    assert (d.position.y.offset, d.position.z.offset) == (0.2, 0.1)
    assert cfg.experiments.tracking.yaw == pytest.approx(math.pi / 3, abs=1e-15)
    assert cfg.experiments.td.R_values == (5.0, 10.0, 15.0, 20.0, 30.0, 50.0)
    assert cfg.experiments.seed == 1


def test_partial_file_falls_back_to_defaults(tmp_path):
    path = tmp_path / "partial.yaml"
    path.write_text("vehicle:\n  mass: 2.0\n")
    cfg = load_config(path)
    assert cfg.vehicle.mass == 2.0
    assert cfg.vehicle.inertia == (0.1782, 0.1782, 0.03191)
    assert cfg.observers.vgfeso.L0 == 0.0  # the dataclass default, not paper.yaml's 50
    assert cfg.source == str(path)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


def load_error(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert isinstance(info.value, ValueError)
    message = str(info.value)
    assert str(path) in message  # every error names the file
    return message


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("vehicle:\n  mas: 1.0\n", ["vehicle:", "unknown key 'mas'", "allowed keys:", "mass"]),
        (
            "controllers:\n  adrc:\n    omega: 3\n",
            ["controllers.adrc", "unknown key 'omega'", "allowed keys:", "omega0"],
        ),
        ("vehicle:\n  mass: heavy\n", ["vehicle.mass", "expected a number", "'heavy'"]),
        ("vehicle:\n  mass: true\n", ["vehicle.mass", "expected a number"]),
        ("experiments:\n  seed: 1.5\n", ["experiments.seed", "expected an integer"]),
        ("disturbance:\n  enabled: 1\n", ["disturbance.enabled", "expected true or false"]),
        ("vehicle:\n  inertia: 3\n", ["vehicle.inertia", "expected a list"]),
        ("vehicle:\n  inertia: [1, 2]\n", ["vehicle.inertia", "list of 3 values"]),
        (
            "disturbance:\n  position:\n    x: {terms: [[1, 2]]}\n",
            ["disturbance.position.x.terms[0]", "list of 3 values"],
        ),
        ("vehicle: 3\n", ["vehicle", "expected a mapping"]),
    ],
    ids=[
        "unknown-key",
        "unknown-nested-key",
        "string-for-number",
        "bool-for-number",
        "float-for-int",
        "int-for-bool",
        "scalar-for-list",
        "short-list",
        "short-nested-list",
        "section-not-mapping",
    ],
)
def test_unknown_key_or_wrong_type(tmp_path, text, fragments):
    message = load_error(write(tmp_path, text))
    for fragment in fragments:
        assert fragment in message


@pytest.mark.parametrize(
    ("text", "key", "allowed"),
    [
        ("vehicle:\n  mass: -1\n", "vehicle.mass", "a value in [0.01, 100.0]"),
        ("vehicle:\n  mass: 1000\n", "vehicle.mass", "a value in [0.01, 100.0]"),
        ("vehicle:\n  mass: .nan\n", "vehicle.mass", "a value in [0.01, 100.0]"),
        ("vehicle:\n  inertia: [1, 2, -3]\n", "vehicle.inertia[2]", "a value in [1e-06, 100.0]"),
        ("vehicle:\n  max_rotor_thrust: -.inf\n", "vehicle.max_rotor_thrust", "a value >= 0.0"),
        (
            "observers:\n  vgfeso: {lambda1: 1.5}\n",
            "observers.vgfeso.lambda1",
            "a value in [0.5001, 0.9999]",
        ),
        (
            "differentiators:\n  istd: {sigma: 1.0}\n",
            "differentiators.istd.sigma",
            "a value in [0.01, 0.999]",
        ),
    ],
    ids=["negative", "too-large", "nan", "list-item", "minus-inf", "lambda1", "istd-sigma"],
)
def test_out_of_range_value(tmp_path, text, key, allowed):
    message = load_error(write(tmp_path, text))
    assert f"{key}:" in message
    assert allowed in message


def test_infinite_rotor_thrust_is_allowed(tmp_path):
    cfg = load_config(write(tmp_path, "vehicle:\n  max_rotor_thrust: .inf\n"))
    assert cfg.vehicle.max_rotor_thrust == math.inf


@pytest.mark.parametrize(
    ("text", "key", "allowed"),
    [
        (
            "differentiators:\n  istd: {attractor: linear}\n",
            "differentiators.istd.attractor",
            "one of 'sigmoid', 'terminal'",
        ),
        (
            "observers:\n  vgfeso: {rule: always}\n",
            "observers.vgfeso.rule",
            "one of 'inside', 'outside', 'closed_form'",
        ),
        (
            "controllers:\n  adrc: {td: none}\n",
            "controllers.adrc.td",
            "one of 'han', 'istd', 'sigmoid'",
        ),
        (
            "disturbance:\n  position_units: newton\n",
            "disturbance.position_units",
            "one of 'acceleration', 'force'",
        ),
    ],
    ids=["attractor", "rule", "adrc-td", "units"],
)
def test_bad_choice(tmp_path, text, key, allowed):
    message = load_error(write(tmp_path, text))
    assert f"{key}:" in message
    assert "is not allowed" in message
    assert allowed in message


def test_unknown_section(tmp_path):
    message = load_error(write(tmp_path, "vehicles:\n  mass: 1.0\n"))
    assert "unknown section 'vehicles'" in message
    for name in (
        "controllers",
        "differentiators",
        "disturbance",
        "experiments",
        "nominal",
        "observers",
        "vehicle",
    ):
        assert name in message


def test_invalid_yaml(tmp_path):
    message = load_error(write(tmp_path, "vehicle: [1, 2\n"))
    assert "not valid YAML" in message


def test_top_level_not_a_mapping(tmp_path):
    message = load_error(write(tmp_path, "- 1\n- 2\n"))
    assert "expected a mapping of sections" in message


def test_missing_file(tmp_path):
    message = load_error(tmp_path / "nowhere.yaml")
    assert "cannot read config" in message


def test_unknown_keys_of_mixed_types_raise_config_error(tmp_path):
    message = load_error(write(tmp_path, "vehicle: {1: 2, mas: 3}\n"))
    assert "vehicle" in message


def test_unknown_sections_of_mixed_types_raise_config_error(tmp_path):
    message = load_error(write(tmp_path, "1: {}\nfoo: {}\n"))
    assert "unknown section" in message


def test_single_non_string_unknown_key_is_a_config_error(tmp_path):
    """YAML 1.1 reads the key 'on' as True; alone it is reported (the sort has one element)."""
    message = load_error(write(tmp_path, "vehicle: {on: 1}\n"))
    assert "unknown key 'True'" in message
