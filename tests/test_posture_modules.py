"""posture/ without a cycle: its modules import one way, and nothing reads a private attribute
of a posture class from outside the class (issue 13, part 3)."""

from __future__ import annotations

import ast
from pathlib import Path

import bodyimage

PACKAGE = Path(bodyimage.__file__).resolve().parent
ROOT = PACKAGE.parents[1]
POSTURE = PACKAGE / "posture"

#: The solver's modules, lowest first: each imports only modules before it in this order.
ORDER = ("config", "target", "chain", "dls", "schedule", "batch", "ik", "rhythm", "table1")


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"))


def _posture_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bodyimage.posture"):
            parts = node.module.split(".")
            out.update([parts[2]] if len(parts) > 2 else [a.name for a in node.names])
    return out


def test_posture_modules_import_one_way():
    modules = {p.stem for p in POSTURE.glob("*.py")} - {"__init__"}
    graph = {m: _posture_imports(POSTURE / f"{m}.py") & modules for m in modules}
    for name in ORDER:  # the solver's modules in their order
        below = set(ORDER[: ORDER.index(name)])
        later = graph.get(name, set()) & set(ORDER) - below
        assert not later, f"posture/{name}.py imports {sorted(later)}, which come after it"
    # Any other posture module: no cycle (depth-first search over the import graph).
    state: dict[str, int] = {}

    def visit(m: str, path: tuple[str, ...]) -> None:
        assert state.get(m) != 1, f"import cycle: {' -> '.join((*path, m))}"
        if state.get(m) == 2:
            return
        state[m] = 1
        for dep in sorted(graph[m]):
            visit(dep, (*path, m))
        state[m] = 2

    for m in sorted(modules):
        visit(m, ())


def _private_attributes() -> set[str]:
    """Names of the private attributes (``self._x``) and methods the posture classes define."""
    names = set()
    for path in POSTURE.glob("*.py"):
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.ClassDef):
                for sub in ast.walk(node):
                    if (
                        isinstance(sub, ast.Attribute)
                        and isinstance(sub.value, ast.Name)
                        and sub.value.id == "self"
                        and sub.attr.startswith("_")
                        and not sub.attr.startswith("__")
                    ):
                        names.add(sub.attr)
                    if isinstance(sub, ast.FunctionDef) and sub.name.startswith("_"):
                        names.add(sub.name)
    return names - {"__init__", "__post_init__", "__len__"}


def test_no_private_posture_attribute_read_from_outside():
    private = _private_attributes()
    files = [
        *PACKAGE.rglob("*.py"),
        *(ROOT / "tests").glob("*.py"),
        *(ROOT / "benchmarks").glob("*.py"),
    ]
    bad = []
    for path in files:
        for node in ast.walk(_tree(path)):
            if (
                isinstance(node, ast.Attribute)
                and node.attr in private
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
            ):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    assert not bad, bad
