"""The documentation site: it builds in strict mode, its pages render in headless Chromium, and
its API reference shows exactly the public API (every name of every subpackage's ``__all__``).

The site is built once into a temporary folder with ``mkdocs build --strict`` (the docs extra,
which ``make test``'s set-up installs). Outside CI a missing MkDocs skips these tests; in CI
(``CI`` set) it fails them, as a missing Chromium does (tests/browser.py).
"""

from __future__ import annotations

import html
import importlib
import importlib.util
import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from browser import run_in_page

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "bodyimage"
#: Every subpackage: each has an ``__all__`` and a page of the API reference.
SUBPACKAGES = sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py"))

#: The page's visible text, its images (each decoded or not) and, for an element id, the text
#: of the API entry that holds it.
PAGE_TEXT = """
(async () => {
  const images = [];
  for (const img of document.images) {
    let decoded = true;
    try { await img.decode(); } catch (e) { decoded = false; }
    images.push({src: img.getAttribute('src'), decoded});
  }
  const entry = (id) => {
    const heading = document.getElementById(id);
    if (!heading) return null;
    const object = heading.closest('.doc-object') || heading.parentElement;
    return object.innerText;
  };
  return {
    title: document.title,
    text: document.body.innerText,
    images,
    rhythm: entry('bodyimage.posture.RhythmIK'),
    solve: entry('bodyimage.posture.RhythmIK.solve'),
  };
})()
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    if importlib.util.find_spec("mkdocs") is None:
        if os.environ.get("CI"):
            pytest.fail("MkDocs is not installed; make's set-up installs the docs extra.")
        pytest.skip("MkDocs is not installed (pip install -e '.[docs]')")
    folder = tmp_path_factory.mktemp("site")
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(folder)],
        cwd=ROOT,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    return folder


def _first_line(doc: str | None) -> str:
    """A docstring's first line as the page shows it (code spans without their backticks)."""
    line = inspect.cleandoc(doc or "").splitlines()[0]
    return line.replace("``", "").replace(":class:", "").replace("`", "")


def test_index_renders(site):
    page = run_in_page((site / "index.html").as_uri(), PAGE_TEXT)
    assert page["title"].startswith("bodyimage")
    text = page["text"]
    assert "toolkit and simulator for musculoskeletal humanoids" in text
    for section in ("Architecture", "File formats", "Experiments", "Examples", "API reference"):
        assert section in text
    assert page["images"] and all(image["decoded"] for image in page["images"]), page["images"]


def test_rhythm_ik_page_renders(site):
    from bodyimage.posture import RhythmIK

    page = run_in_page((site / "api" / "posture.html").as_uri(), PAGE_TEXT)
    assert page["rhythm"] is not None, "no entry for bodyimage.posture.RhythmIK"
    assert _first_line(RhythmIK.__doc__) in page["rhythm"]
    assert page["solve"] is not None, "no entry for RhythmIK.solve"
    assert "solve(" in page["solve"].replace(" ", "")
    assert _first_line(RhythmIK.solve.__doc__) in page["solve"]
    assert "Returns" in page["solve"]  # the docstring's sections are parsed, not shown raw
    assert ":class:" not in page["text"] and ":meth:" not in page["text"]


def _text(page: Path) -> str:
    """A page's HTML without its tags (highlighted code is one span a token)."""
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text(encoding="utf-8")))


def _ids(page: Path) -> set[str]:
    return set(re.findall(r'\sid="([^"]+)"', page.read_text(encoding="utf-8")))


@pytest.mark.parametrize("name", SUBPACKAGES)
def test_api_reference_shows_the_public_api(site, name):
    module = importlib.import_module(f"bodyimage.{name}")
    exported = getattr(module, "__all__", None)
    assert exported, f"bodyimage.{name} has no __all__ (the public API the reference shows)"
    page = site / "api" / f"{name}.html"
    assert page.is_file(), f"no API page for bodyimage.{name} (docs/api/{name}.md, mkdocs.yml)"
    ids = _ids(page)
    prefix = f"bodyimage.{name}."
    for entry in exported:
        obj = getattr(module, entry)  # every listed name exists
        where = {prefix + entry}
        if hasattr(obj, "__module__") and hasattr(obj, "__qualname__"):
            where.add(f"{obj.__module__}.{obj.__qualname__}")
        assert where & ids, f"bodyimage.{name}.{entry} is not in the API reference"
    # ... and nothing else at the subpackage's level: no module, no private name.
    shown = {re.split(r"[.(]", i.removeprefix(prefix))[0] for i in ids if i.startswith(prefix)}
    assert shown <= set(exported), shown - set(exported)


def test_formats_page_has_every_schema(site):
    text = _text(site / "formats.html")
    for path in sorted((PACKAGE / "schemas").glob("*.schema.json")):
        schema = json.loads(path.read_text(encoding="utf-8"))
        assert path.name in text and schema["title"] in text, path.name
        assert f'"$schema": "{schema["$schema"]}"' in text, f"{path.name} is not shown whole"


def test_examples_page_has_every_example(site):
    text = (site / "examples.html").read_text(encoding="utf-8")
    for example in sorted((ROOT / "examples").iterdir()):
        assert f"examples/{example.name}" in text, example.name
