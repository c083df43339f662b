"""MkDocs hook: pages built from the repository's files, so that they cannot go stale.

- The formats page (``formats.md``) gets, at its ``<!-- json-schemas -->`` marker, every JSON
  Schema the package ships (``src/bodyimage/schemas/*.schema.json``), as the package has it.
- The examples page (``examples.md``) gets, at its ``<!-- examples -->`` marker, every script
  and data file in ``examples/``, whole.

A page without its marker, or a folder without files, fails the build.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

from mkdocs.exceptions import PluginError

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = ROOT / "src" / "bodyimage" / "schemas"
EXAMPLES = ROOT / "examples"


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri == "formats.md":
        return _expand(markdown, "<!-- json-schemas -->", _schemas())
    if page.file.src_uri == "examples.md":
        return _expand(markdown, "<!-- examples -->", _examples())
    return markdown


def _expand(markdown: str, marker: str, text: str) -> str:
    if markdown.count(marker) != 1:
        raise PluginError(f"the page needs its marker {marker} exactly once")
    return markdown.replace(marker, text)


def _schemas() -> str:
    paths = sorted(SCHEMAS.glob("*.schema.json"))
    if not paths:
        raise PluginError(f"no schema in {SCHEMAS}")
    parts = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        schema = json.loads(text)
        name = path.name.removesuffix(".schema.json")
        parts.append(
            f"### `{name}`\n\n"
            f"{schema.get('title', '')}: {schema.get('description', '')}\n\n"
            f'??? abstract "{path.name}"\n\n'
            f"{_indent(_fence(text, 'json'))}\n"
        )
    return "\n".join(parts)


def _examples() -> str:
    scripts = sorted(EXAMPLES.glob("*.py"))
    data = sorted(EXAMPLES.glob("*.json"))
    if not scripts:
        raise PluginError(f"no example in {EXAMPLES}")
    parts = []
    for path in scripts:
        source = path.read_text(encoding="utf-8")
        summary = (ast.get_docstring(ast.parse(source)) or "").split("\n\n")[0]
        parts.append(
            f"## `{path.name}`\n\n{' '.join(summary.split())}\n\n"
            f"{_fence(source, 'python', f'examples/{path.name}')}\n"
        )
    for path in data:
        text = path.read_text(encoding="utf-8")
        about = json.loads(text).get("description", "")
        parts.append(
            f"## `{path.name}`\n\n{about}\n\n{_fence(text, 'json', f'examples/{path.name}')}\n"
        )
    return "\n".join(parts)


def _fence(text: str, language: str, title: str | None = None) -> str:
    ticks = "`" * max(3, _longest_run(text, "`") + 1)
    head = f'{ticks}{language} title="{title}"' if title else f"{ticks}{language}"
    return f"{head}\n{text.rstrip()}\n{ticks}\n"


def _longest_run(text: str, char: str) -> int:
    best = run = 0
    for c in text:
        run = run + 1 if c == char else 0
        best = max(best, run)
    return best


def _indent(text: str) -> str:
    return "".join(f"    {line}" if line.strip() else line for line in text.splitlines(True))
