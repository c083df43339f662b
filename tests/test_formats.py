"""The documented formats: schemas, docs/formats.md and the example files agree."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from typer.testing import CliRunner

from bodyimage.cli import app
from bodyimage.exceptions import InvalidInputError
from bodyimage.formats import FORMAT_VERSION, SCHEMAS, schema, validate

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def property_names(node) -> set[str]:
    """Every property name a schema defines, at any depth."""
    names: set[str] = set()
    if isinstance(node, dict):
        names.update(node.get("properties", {}))
        for value in node.values():
            names |= property_names(value)
    elif isinstance(node, list):
        for value in node:
            names |= property_names(value)
    return names


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_schema_is_valid_and_documented(name):
    s = schema(name)
    Draft202012Validator.check_schema(s)
    doc = (ROOT / "docs" / "formats.md").read_text()
    assert f"`{name}`" in doc
    missing = sorted(p for p in property_names(s) if p not in doc and not p.startswith("$"))
    assert missing == [], f"fields of {name} not in docs/formats.md: {missing}"


def test_example_targets_run_and_give_the_example_result(tmp_path):
    targets = json.loads((EXAMPLES / "ik_targets.json").read_text())
    validate(targets, "ik_targets")
    shipped = json.loads((EXAMPLES / "ik_result.json").read_text())
    validate(shipped, "ik_result")
    out = tmp_path / "result.json"
    res = CliRunner().invoke(
        app, ["ik", "--input", str(EXAMPLES / "ik_targets.json"), "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    fresh = json.loads(out.read_text())
    validate(fresh, "ik_result")
    assert fresh["format_version"] == FORMAT_VERSION
    keys = ("index", "arm", "converged", "failure")
    assert [{k: r[k] for k in keys} for r in fresh["results"]] == [
        {k: r[k] for k in keys} for r in shipped["results"]
    ]
    assert [r["failure"] for r in fresh["results"]] == [None, None, None, "out_of_reach"]


def test_validate_names_the_bad_field():
    doc = {"targets": [{"arm": "left", "position": [0.3, 0.2, -0.2]}], "target": []}
    with pytest.raises(InvalidInputError, match="'target' was unexpected"):
        validate(doc, "ik_targets", "t.json")
    with pytest.raises(InvalidInputError, match="field targets/0/arm"):
        validate({"targets": [{"arm": "up", "position": [0, 0, 0]}]}, "ik_targets")


def test_ik_refuses_unknown_top_level_fields(tmp_path):
    path = tmp_path / "t.json"
    good = {"arm": "left", "position": [0.3, 0.2, -0.2]}
    path.write_text(json.dumps({"targets": [good], "arms": "both"}))
    res = CliRunner().invoke(app, ["ik", "--input", str(path), "-o", str(tmp_path / "r.json")])
    assert res.exit_code == 2 and "arms" in res.output
    assert not (tmp_path / "r.json").exists()
