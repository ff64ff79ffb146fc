"""``adrc-companion sensitivity``: the override helper, the table of readings, the command."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from adrc_companion.config import ConfigError, load_config, override, parse_set
from adrc_companion.experiments.eso import COLUMNS
from adrc_companion.experiments.sensitivity import (
    ALTERNATIVES,
    Alternative,
    affects_table2,
    affects_table4,
    evaluate,
)


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "adrc_companion.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_override_sets_a_nested_field_and_leaves_the_rest() -> None:
    cfg = override(load_config(), {"differentiators.istd.attractor": "sigmoid"})
    new = override(cfg, {"differentiators.istd.attractor": "terminal"})
    assert new.differentiators.istd.attractor == "terminal"
    assert cfg.differentiators.istd.attractor == "sigmoid"
    assert new.differentiators.istd.R == cfg.differentiators.istd.R
    assert new.differentiators.han == cfg.differentiators.han
    assert new.observers == cfg.observers


def test_override_takes_a_tuple_value() -> None:
    new = override(load_config(), {"controllers.limits.torque_max": (20.0, 20.0, 5.0)})
    assert new.controllers.limits.torque_max == (20.0, 20.0, 5.0)


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("controllers.limits.torque_maxx", (1.0, 1.0, 1.0)),
        ("observers.nope.rule", "inside"),
        ("observers.vgfeso.rule.deeper", "inside"),
    ],
)
def test_override_unknown_path_is_a_config_error_naming_it(path: str, value: object) -> None:
    with pytest.raises(ConfigError, match=path.replace(".", r"\.")):
        override(load_config(), {path: value})


def test_override_validates_the_value_like_the_yaml_reader() -> None:
    with pytest.raises(ConfigError, match=r"observers\.vgfeso\.rule"):
        override(load_config(), {"observers.vgfeso.rule": "sideways"})
    with pytest.raises(ConfigError, match=r"controllers\.limits\.torque_max"):
        override(load_config(), {"controllers.limits.torque_max": (1.0, 2.0)})


def test_every_alternative_applies_and_changes_the_config() -> None:
    cfg = load_config()
    assert len({alt.key for alt in ALTERNATIVES}) == len(ALTERNATIVES)
    for alt in ALTERNATIVES:
        assert override(cfg, alt.overrides) != cfg, alt.key


def test_which_tables_an_override_reruns() -> None:
    eso_only = Alternative("a", 10, "", {"experiments.eso.dt": 1e-4})
    observer = Alternative("b", 3, "", {"observers.vgfeso.L0": 0.0})
    tracking = Alternative("c", 11, "", {"experiments.tracking.start": "origin"})
    assert (affects_table2(eso_only), affects_table4(eso_only)) == (True, False)
    assert (affects_table2(observer), affects_table4(observer)) == (True, True)
    assert (affects_table2(tracking), affects_table4(tracking)) == (False, True)


def test_a_failing_alternative_is_recorded_not_raised() -> None:
    sums = {"Proposed": {"sum": 1.0}, "ADRC": {"sum": 2.0}}
    baseline = {"table2": {"vgfeso_fastest": 6, "vgfeso": {}}, "table4": sums}
    bad = Alternative("bad", 10, "", {"experiments.eso.no_such_key": 1.0})
    row = evaluate(load_config(), bad, baseline, quick=True)
    assert row["table2"].startswith("failed: ConfigError")
    assert "experiments.eso.no_such_key" in row["table2"]
    assert row["table4"] is sums and row["table4_from"] == "baseline"
    assert row["delta_sum"] == {"Proposed": 0.0, "ADRC": 0.0}


@pytest.mark.slow
def test_sensitivity_quick_writes_json_and_markdown(tmp_path: Path) -> None:
    out = tmp_path / "sens"
    proc = run_cli("sensitivity", "--out", str(out), "--quick", "--only", "istd_terminal")
    assert proc.returncode == 0, proc.stderr
    assert "[2/2] istd_terminal" in proc.stderr
    results = json.loads((out / "sensitivity.json").read_text())
    assert results["quick"] is True
    rows = {row["key"]: row for row in results["rows"]}
    assert list(rows) == ["baseline", "istd_terminal"]
    for row in rows.values():
        assert 0 <= row["table2"]["vgfeso_fastest"] <= len(COLUMNS)
        assert set(row["table2"]["vgfeso"]) == set(COLUMNS)
        for name in ("Proposed", "ADRC"):
            assert math.isfinite(row["table4"][name]["sum"])
    alt = rows["istd_terminal"]
    assert (alt["table2_from"], alt["table4_from"]) == ("baseline", "run")
    expected = alt["table4"]["Proposed"]["sum"] - rows["baseline"]["table4"]["Proposed"]["sum"]
    assert alt["delta_sum"]["Proposed"] == pytest.approx(expected)
    markdown = (out / "sensitivity.md").read_text()
    assert "`baseline`" in markdown and "`istd_terminal`" in markdown
    assert markdown.strip() in proc.stdout


def test_sensitivity_help_shows_an_example() -> None:
    proc = run_cli("sensitivity", "--help")
    assert proc.returncode == 0
    assert "example" in proc.stdout and "--only" in proc.stdout


def test_parse_set_reads_yaml_values_and_rejects_malformed_items() -> None:
    changes = parse_set(["controllers.proposed.position.w=5.5625", "vehicle.drag=[0, 0, 0]"])
    assert changes == {"controllers.proposed.position.w": 5.5625, "vehicle.drag": (0, 0, 0)}
    cfg = override(load_config(), changes)
    assert cfg.controllers.proposed.position.w == 5.5625
    assert cfg.vehicle.drag == (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_set(["no-equals-sign"])
