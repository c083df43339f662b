"""``bodyimage table1`` as a person reads it (issue 30): a table on the terminal, never a Python
dict, and a JSON file that follows docs/formats.md (``format_version``, every number's unit in its
key, the schema ``table1``)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.formats import SCHEMAS, schema, validate

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
#: The keys whose numbers have no unit.
DIMENSIONLESS = {"format_version", "rhythm_ratio", "quaternion"}
UNITS = ("_m", "_mm", "_rad", "_deg")


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1") / "table1.json"
    result = runner.invoke(app, ["table1", "-o", str(out)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return result.stdout, json.loads(out.read_text())


def test_the_terminal_shows_tables_not_a_dict(written):
    said, _ = written
    for python in ("{'", "': True", "': False", "True}", "False}"):
        assert python not in said, said
    lines = said.splitlines()
    smaller = next(line for line in lines if "smaller with the scapula" in line)
    # Kengoro's columns outside the scapula: shoulder roll and yaw, elbow; all move less.
    assert smaller.count("yes") == 3 and "no " not in smaller, smaller
    assert any("same hand pose" in line and "yes" in line for line in lines), said


def test_the_json_follows_the_format(written):
    _, document = written
    assert document["format_version"] == 1
    validate(document, "table1")
    rows = {r["label"]: r for r in document["rows"]}
    elbow = rows["No scapula"]["angles_rad"]["elbow_pitch"]
    assert -math.pi < elbow < -1.0
    assert document["no_scapula"]["joint_angles_rad"]["right_elbow_pitch"] == elbow
    assert rows["No scapula"]["angles_deg"]["elbow_pitch"] == pytest.approx(
        math.degrees(elbow), abs=1e-9
    )
    assert rows["No scapula"]["hand_error_mm"] == pytest.approx(
        rows["No scapula"]["hand_error_m"] * 1e3
    )


def _unitless(obj, key: str | None = None) -> list[str]:
    """The keys below ``obj`` that hold numbers without saying their unit. A map of named values
    (``angles_rad``: column -> angle) and a list say it in their own key."""
    if isinstance(obj, dict):
        held = key is not None and key.endswith(UNITS)
        return [k for name, v in obj.items() for k in _unitless(v, key if held else name)]
    if isinstance(obj, list):
        return [k for v in obj for k in _unitless(v, key)]
    if isinstance(obj, bool) or not isinstance(obj, int | float):
        return []
    return [] if key in DIMENSIONLESS or str(key).endswith(UNITS) else [str(key)]


def test_every_number_says_its_unit(written):
    _, document = written
    assert _unitless(document) == []


def test_the_schema_is_registered_and_documented():
    assert SCHEMAS["table1"] == "table1.schema.json"
    assert schema("table1")["properties"]["format_version"] == {"const": 1}
    formats = (ROOT / "docs" / "formats.md").read_text()
    assert re.search(r"`bodyimage table1[^`]*`\s*\|\s*`table1`", formats), "no row in the table"
    assert "## `table1`" in formats


def test_standard_output_is_the_document(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["table1", "-o", "-"])
    assert result.exit_code == 0, result.output
    validate(json.loads(result.stdout), "table1")
    assert "smaller with the scapula" in result.stderr


def test_the_report_reads_this_format_and_format_0(written):
    from bodyimage.report.html import table1_html

    _, document = written
    elbow = document["rows"][0]["angles_deg"]["elbow_pitch"]
    assert f"{elbow:.1f}" in table1_html(document)
    old = {  # a table1.json written before format_version 1: each column's radians in its rows
        "columns": document["columns"],
        "rows": [
            {"label": r["label"], **r["angles_rad"], "hand_error_m": r["hand_error_m"]}
            for r in document["rows"]
        ],
    }
    assert table1_html(old) == table1_html(document)
