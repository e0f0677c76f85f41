"""Output-table schemas (schemas/tables/*.json) and their validator."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.report.tables import (
    SCHEMA_DIR,
    TYPES,
    table_names,
    table_schema,
    validate_table,
    write_table,
)

EXPECTED_TABLES = {
    "landings",
    "stiffness",
    "classification",
    "torques",
    "torque_comparison",
    "clusters",
    "cluster_rmse",
    "settling",
    "domain",
    "boundaries",
    "moments",
}


def good_frame(name: str, n: int = 3) -> pd.DataFrame:
    """A frame holding every schema column with values of its type."""
    cols = {}
    for col in table_schema(name)["columns"]:
        cols[col["name"]] = {
            "integer": np.arange(1, n + 1),
            "number": np.linspace(-1.0, 1.0, n),
            "string": [f"v{i}" for i in range(n)],
            "boolean": np.arange(n) % 2,
        }[col["type"]]
    return pd.DataFrame(cols)


def test_every_expected_table_has_a_schema():
    assert EXPECTED_TABLES <= set(table_names())


@pytest.mark.parametrize("path", sorted(SCHEMA_DIR.glob("*.json")), ids=lambda p: p.stem)
def test_schema_document_is_valid(path):
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["table"] == path.stem
    assert doc["file"] == f"{path.stem}.csv"
    assert doc["description"]
    names = [c["name"] for c in doc["columns"]]
    assert len(names) == len(set(names)), "duplicate column names"
    for col in doc["columns"]:
        assert set(col) == {"name", "unit", "type", "description", "required"}, col
        assert col["type"] in TYPES
        assert isinstance(col["required"], bool)
        assert isinstance(col["unit"], str) and col["description"]
    assert any(c["required"] for c in doc["columns"])


def test_columns_named_in_the_interfaces_are_required():
    required = {
        "stiffness": "subject phase k1_N_per_m k2_Nm_per_rad r2 n_samples n_jumps k1_ci_low_N_per_m "
        "k1_ci_high_N_per_m k2_ci_low_Nm_per_rad k2_ci_high_Nm_per_rad",
        "classification": "scope group positive n tp fp tn fn accuracy accuracy_low accuracy_high",
        "domain": "x0_m vx0_mps stable",
        "boundaries": "controller vx0_mps lower_x0_m upper_x0_m",
        "moments": "time_s ankle_Nm knee_Nm hip_Nm",
        "torques": "subject session condition jump leg cutoff_hz phase phase_end_s "
        "peak_knee_extensor_Nm peak_knee_extensor_time_s peak_knee_at_edge "
        "peak_ankle_plantarflexor_Nm peak_ankle_plantarflexor_time_s peak_ankle_at_edge "
        "knee_impulse_Nms ankle_impulse_Nms",
        "torque_comparison": "joint controller baseline_Nm effect_Nm effect_pct ci_low_pct "
        "ci_high_pct p_value n_landings n_subjects method",
        "landings": "subject session condition jump type takeoff_s touchdown_s flight_s "
        "peak_landing_force_N x0_m y0_m vx0_mps vy0_mps r0_m knee_angle_td_deg left_ankle_x_m "
        "right_ankle_x_m belt_speed_td_mps observed_stable label_source evidence step_left_m "
        "step_right_m trunk_excursion_deg arm_excursion_m",
    }
    for name, cols in required.items():
        schema = {c["name"]: c for c in table_schema(name)["columns"]}
        for col in cols.split():
            assert schema[col]["required"], (name, col)


def test_units_agree_with_the_unit_suffix_of_the_name():
    suffix_units = {
        "_m": "m",
        "_mps": "m/s",
        "_N": "N",
        "_Nm": "N·m",
        "_Nms": "N·m·s",
        "_s": "s",
        "_deg": "deg",
        "_pct": "%",
        "_N_per_m": "N/m",
        "_Nm_per_rad": "N·m/rad",
        "_Ns_per_m": "N·s/m",
    }
    checked = 0
    for name in table_names():
        for col in table_schema(name)["columns"]:
            matches = [s for s in suffix_units if col["name"].endswith(s)]
            if matches:
                longest = max(matches, key=len)
                assert col["unit"] == suffix_units[longest], (name, col["name"])
                checked += 1
    assert checked > 50


@pytest.mark.parametrize(
    ("name", "module", "attribute"),
    [
        ("landings", "pipeline.landings", "TABLE_COLUMNS"),
        ("torques", "pipeline.torque_peaks", "TORQUE_COLUMNS"),
    ],
)
def test_schema_matches_the_stage_that_writes_the_table(name, module, attribute):
    import importlib

    written = list(getattr(importlib.import_module(module), attribute))
    schema = table_schema(name)["columns"]
    required = [c["name"] for c in schema if c["required"]]
    assert set(required) <= set(written), set(required) - set(written)
    assert set(written) <= {c["name"] for c in schema}, set(written) - {c["name"] for c in schema}


@pytest.mark.parametrize("name", sorted(EXPECTED_TABLES))
def test_a_good_frame_passes(name):
    assert validate_table(name, good_frame(name)) == []


def test_missing_required_column_is_named():
    frame = good_frame("stiffness").drop(columns=["k2_Nm_per_rad"])
    problems = validate_table("stiffness", frame)
    assert len(problems) == 1
    assert "k2_Nm_per_rad" in problems[0] and "missing" in problems[0]


def test_optional_column_may_be_absent():
    frame = good_frame("landings").drop(columns=["predicted_stable"])
    assert validate_table("landings", frame) == []


def test_string_in_number_column_is_named_with_its_row():
    frame = good_frame("landings")
    frame["x0_m"] = frame["x0_m"].astype(object)
    frame.loc[2, "x0_m"] = "abc"
    problems = validate_table("landings", frame)
    assert len(problems) == 1
    assert "x0_m" in problems[0] and "'abc'" in problems[0] and "row 2" in problems[0]


def test_type_rules():
    frame = good_frame("classification")
    assert validate_table("classification", frame.assign(tp=[1.0, 2.0, np.nan])) == []
    (problem,) = validate_table("classification", frame.assign(tp=[1.0, 2.5, 3.0]))
    assert "tp" in problem and "2.5" in problem
    (problem,) = validate_table("classification", frame.assign(group=[1, 2, 3]))
    assert "group" in problem
    (problem,) = validate_table("classification", frame.assign(accuracy=[True, False, True]))
    assert "accuracy" in problem
    domain = good_frame("domain")
    assert validate_table("domain", domain.assign(stable=[True, False, True])) == []
    with_missing = pd.Series([True, None, False], dtype=object)
    assert validate_table("domain", domain.assign(stable=with_missing)) == []
    (problem,) = validate_table("domain", domain.assign(stable=[0, 2, 1]))
    assert "stable" in problem and "row 1" in problem


def test_missing_values_and_unknown_columns_are_allowed():
    frame = good_frame("landings")
    frame.loc[0, "peak_landing_force_N"] = np.nan
    frame["extra_diagnostic_m"] = 1.0
    assert validate_table("landings", frame) == []


def test_unknown_table_name():
    with pytest.raises(ValueError, match="no table schema"):
        validate_table("nonsense", pd.DataFrame())


def test_write_table_validates_and_orders_columns(tmp_path):
    frame = good_frame("boundaries")
    frame.insert(0, "extra", ["a", "b", "c"])
    reversed_frame = frame[frame.columns[::-1]]
    path = write_table(tmp_path / "boundaries.csv", "boundaries", reversed_frame)
    back = pd.read_csv(path)
    schema_cols = [c["name"] for c in table_schema("boundaries")["columns"]]
    expected = [c for c in schema_cols if c in frame.columns] + ["extra"]
    assert list(back.columns) == expected
    np.testing.assert_allclose(back["vx0_mps"], frame["vx0_mps"])
    with pytest.raises(ValueError, match="upper_x0_m"):
        write_table(tmp_path / "bad.csv", "boundaries", frame.drop(columns=["upper_x0_m"]))
    assert not (tmp_path / "bad.csv").exists()
