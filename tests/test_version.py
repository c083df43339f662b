"""The version is written once (``bodyimage.__version__``): pyproject.toml reads it from there,
and CHANGELOG.md's newest entry names it (issue 29)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import bodyimage

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_takes_the_version_from_the_package():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"]
    assert "version" in project["project"]["dynamic"]
    dynamic = project["tool"]["setuptools"]["dynamic"]["version"]
    assert dynamic == {"attr": "bodyimage.__version__"}


def test_the_changelog_s_newest_version_is_the_package_s():
    headings = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert headings, "CHANGELOG.md has no version heading"
    newest = next(h for h in headings if h != "Unreleased")
    assert newest == bodyimage.__version__
