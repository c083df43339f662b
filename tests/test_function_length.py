"""No function in src/bodyimage is over 80 lines (issue 27), counted from its ``def`` line to its
last line, docstring included (decorators are not counted)."""

import ast
import textwrap
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "bodyimage"
MAX_LINES = 80
#: Functions allowed over the limit: (file relative to src/bodyimage, qualified name). None: a
#: name put here must be one still over it (the last test below fails once it is short).
ALLOWED: frozenset[tuple[str, str]] = frozenset()


def long_functions(source: str, limit: int = MAX_LINES) -> list[tuple[str, int]]:
    """Every function and method of ``source`` (nested ones too) over ``limit`` lines: its
    qualified name (``Class.method``, ``outer.inner``) and its length, from the ``def`` line to
    its last line."""
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = prefix + child.name
                if not isinstance(child, ast.ClassDef):
                    lines = child.end_lineno - child.lineno + 1
                    if lines > limit:
                        found.append((name, lines))
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return found


def _source_files() -> list[Path]:
    return sorted(SRC.rglob("*.py"))


def test_no_function_is_over_80_lines():
    found = [
        f"{path.relative_to(SRC).as_posix()}: {name} ({lines} lines)"
        for path in _source_files()
        for name, lines in long_functions(path.read_text(encoding="utf-8"))
        if (path.relative_to(SRC).as_posix(), name) not in ALLOWED
    ]
    assert not found, f"functions over {MAX_LINES} lines: split them into helpers: {found}"


def test_the_counter_finds_a_long_function():
    def function(name: str, lines: int, indent: str = "") -> str:
        # ``def`` line, a docstring line, then statements: ``lines`` lines in all.
        statements = [f"{indent}    x = {k}" for k in range(lines - 2)]
        return (
            "\n".join([f"{indent}def {name}():", f'{indent}    """A docstring."""', *statements])
            + "\n"
        )

    source = (
        "import functools\n\n\n"
        + function("short", MAX_LINES)
        + "\n\n@functools.cache\n"  # decorators are not counted: 80 lines from the def
        + function("decorated", MAX_LINES)
        + "\n\n"
        + function("long", MAX_LINES + 1)
        + "\n\nclass Thing:\n"
        + function("method", MAX_LINES + 5, indent="    ")
        + "\n\n"
        + function("outer", 3)
        + textwrap.indent(function("inner", MAX_LINES + 2), "    ")
        + "\n\nasync "
        + function("waits", MAX_LINES + 1)
    )
    ast.parse(source)  # the generated source is valid Python
    assert long_functions(source) == [
        ("long", MAX_LINES + 1),
        ("Thing.method", MAX_LINES + 5),
        ("outer", 3 + MAX_LINES + 2),
        ("outer.inner", MAX_LINES + 2),
        ("waits", MAX_LINES + 1),
    ]
    assert long_functions(function("long", MAX_LINES + 1), limit=MAX_LINES + 1) == []


def test_the_allow_list_is_still_needed():
    """Every allowed function still exists and is still long: remove it from ``ALLOWED`` once
    it is split."""
    long = {
        (path.relative_to(SRC).as_posix(), name)
        for path in _source_files()
        for name, _ in long_functions(path.read_text(encoding="utf-8"))
    }
    assert ALLOWED <= long, f"no longer over {MAX_LINES} lines: {sorted(ALLOWED - long)}"
