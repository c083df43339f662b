"""posture/ without a cycle: its modules import one way (issue 13, part 3). That nothing reads a
private attribute of a posture class from outside its module is checked for every class in
test_layers.py."""

from __future__ import annotations

import ast
from pathlib import Path

import bodyimage

PACKAGE = Path(bodyimage.__file__).resolve().parent
ROOT = PACKAGE.parents[1]
POSTURE = PACKAGE / "posture"

#: The solver's modules, lowest first: each imports only modules before it in this order.
ORDER = (
    "config",
    "target",
    "chain",
    "native",
    "dls",
    "schedule",
    "batch",
    "reduced",
    "ik",
    "coupled",
    "rhythm",
    "table1",
)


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
