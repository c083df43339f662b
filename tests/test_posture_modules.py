"""posture/ without a cycle: its modules import one way, and nothing reads a private attribute
of a posture class from outside the class (issue 13, part 3)."""

from __future__ import annotations

import ast
from pathlib import Path

import bodyimage

PACKAGE = Path(bodyimage.__file__).resolve().parent
ROOT = PACKAGE.parents[1]
POSTURE = PACKAGE / "posture"

#: The posture modules, lowest first: each imports only modules before it in this order.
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
    assert modules == set(ORDER), "a new posture module needs its place in ORDER"
    for name in ORDER:
        below = set(ORDER[: ORDER.index(name)])
        imported = _posture_imports(POSTURE / f"{name}.py")
        assert imported <= below, f"posture/{name}.py imports {sorted(imported - below)}"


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
