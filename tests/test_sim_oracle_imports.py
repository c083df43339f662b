"""Only sim/, experiments/ and envs/ (rewards, terminations) may read the plant's ground truth."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import bodyimage

PACKAGE = Path(bodyimage.__file__).resolve().parent
ALLOWED = ("sim", "experiments", "envs")  # envs: rewards and terminations only
ORACLE = "bodyimage.sim.oracle"


def imported_modules(source: str, package: tuple[str, ...]) -> set[str]:
    """Modules (and ``module.name``s) that ``source`` imports; ``package`` resolves relatives."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = list(package[: len(package) - node.level + 1]) if node.level else []
            module = ".".join([*base, node.module] if node.module else base)
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)
    return out


def reads_oracle(modules: set[str]) -> bool:
    return any(m == ORACLE or m.startswith(ORACLE + ".") for m in modules)


def test_no_module_outside_sim_and_experiments_imports_the_oracle():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in ALLOWED:
            continue
        package = ("bodyimage", *rel.parts[:-1])
        if reads_oracle(imported_modules(path.read_text(), package)):
            bad.append(str(rel))
    assert bad == [], f"these modules read the plant's ground truth: {bad}"


@pytest.mark.parametrize(
    "source, package",
    [
        ("from bodyimage.sim.oracle import Oracle", ("bodyimage", "vision")),
        ("from bodyimage.sim import oracle", ("bodyimage", "control")),
        ("import bodyimage.sim.oracle as o", ("bodyimage",)),
        ("from ..sim.oracle import Oracle", ("bodyimage", "selfimage")),
        ("from ..sim import oracle", ("bodyimage", "posture")),
    ],
)
def test_every_import_form_is_caught(source, package):
    assert reads_oracle(imported_modules(source, package))


def test_other_imports_pass():
    assert not reads_oracle(imported_modules("from bodyimage.sim import Plant", ("bodyimage",)))
