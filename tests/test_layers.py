"""Imports point one way through the layers, and only sim/ and experiments/ read the plant's
ground truth (the oracle; envs/ for rewards and terminations only): docs/architecture.md, "The
system" and "The truth boundary"."""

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


#: Layers, lowest first: a module may import its own layer and those below. The robot's own
#: software (posture to control) lies below the simulated robot, so that it can run on a real
#: one: :data:`SOFTWARE` never imports ``sim``. The top-level
#: modules (exceptions, io, transforms, compiled) are below every layer. ``report`` is a
#: presentation library (plots, HTML, video) that knows no experiment; the experiments and the
#: CLI use it.
#: ``python -m bodyimage`` (``__main__``) is the top.
LAYERS = (
    "robot",
    "posture",
    "vision",
    "selfimage",
    "control",
    "loop",
    "sim",
    "report",
    "experiments",
    "envs",
    "cli",
    "__main__",
)
BASE = (
    "exceptions",
    "io",
    "transforms",
    "formats",
    "trace",
    "checkpoint",
    "compiled",
    "caches",
    "lazy",
    "__init__",
)


def layer_of(parts: tuple[str, ...]) -> int:
    """Layer index of a module given as its path parts under the package (``cli.py`` → cli)."""
    head = parts[0].removesuffix(".py")
    return -1 if head in BASE else LAYERS.index(head)


def imports_against_the_flow(rel: Path) -> list[str]:
    package = ("bodyimage", *rel.parts[:-1])
    own = layer_of(rel.parts)
    bad = []
    for module in imported_modules((PACKAGE / rel).read_text(), package):
        parts = module.split(".")
        if parts[0] != "bodyimage" or len(parts) < 2 or parts[1] not in (*LAYERS, *BASE):
            continue
        if layer_of(tuple(parts[1:])) > own:
            bad.append(module)
    return sorted(bad)


def test_every_module_belongs_to_a_layer():
    for path in PACKAGE.rglob("*.py"):
        layer_of(path.relative_to(PACKAGE).parts)  # raises ValueError for an unknown package


def test_no_import_points_against_the_layers():
    bad = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if found := imports_against_the_flow(rel):
            bad[str(rel)] = found
    assert bad == {}, f"imports against the flow {' → '.join(LAYERS)}: {bad}"


#: The robot's software: what a real robot runs, which sees no simulator.
SOFTWARE = ("posture", "vision", "selfimage", "control", "loop")


def simulator_imports(rel: Path) -> list[str]:
    """The ``bodyimage.sim`` modules that the module at ``rel`` (under the package) imports."""
    package = ("bodyimage", *rel.parts[:-1])
    found = imported_modules((PACKAGE / rel).read_text(), package)
    return sorted(m for m in found if m == "bodyimage.sim" or m.startswith("bodyimage.sim."))


def test_the_robots_software_never_imports_the_simulator():
    bad = {}
    for layer in SOFTWARE:
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            rel = path.relative_to(PACKAGE)
            if found := simulator_imports(rel):
                bad[str(rel)] = found
    assert bad == {}, f"the robot's software imports the simulator: {bad}"


@pytest.mark.parametrize("layer", SOFTWARE)
def test_a_simulator_import_in_the_software_is_caught(tmp_path, monkeypatch, layer):
    fake = tmp_path / "bodyimage"
    (fake / layer).mkdir(parents=True)
    (fake / layer / "x.py").write_text("from ..sim import plant\nimport bodyimage.sim.deform\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", fake)
    rel = Path(layer) / "x.py"
    want = ["bodyimage.sim", "bodyimage.sim.deform", "bodyimage.sim.plant"]
    assert simulator_imports(rel) == want
    assert "bodyimage.sim.plant" in imports_against_the_flow(rel)


def test_a_backward_import_is_caught(tmp_path, monkeypatch):
    fake = tmp_path / "bodyimage"
    (fake / "sim").mkdir(parents=True)
    (fake / "sim" / "x.py").write_text("from bodyimage.report.plots import learning_curve\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", fake)
    assert imports_against_the_flow(Path("sim/x.py")) == [
        "bodyimage.report.plots",
        "bodyimage.report.plots.learning_curve",
    ]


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


def _class_privates(path: Path) -> set[str]:
    """The private attributes (``self._x``) and private methods the classes of one file define."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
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
                if (
                    isinstance(sub, ast.FunctionDef | ast.AsyncFunctionDef)
                    and sub.name.startswith("_")
                    and not sub.name.startswith("__")
                ):
                    names.add(sub.name)
    return names


def _called(call: ast.Call) -> str:
    return call.func.id if isinstance(call.func, ast.Name) else ""


def test_no_private_attribute_of_another_modules_class_is_read():
    """Issue 13's floor: a class's private state is read only by its own module (the package,
    the tests, the benchmarks, the studies and the examples alike). A name that the reading
    file's own classes also define is let through (the check cannot tell the objects apart)."""
    package = Path(bodyimage.__file__).resolve().parent
    root = package.parents[1]
    defined = {path: _class_privates(path) for path in package.rglob("*.py")}
    elsewhere = set().union(*defined.values())
    files = [
        *package.rglob("*.py"),
        *(root / "tests").glob("*.py"),
        *(root / "benchmarks").glob("*.py"),
        *(root / "studies").glob("*.py"),
        *(root / "examples").glob("*.py"),
    ]
    bad = []
    for path in files:
        own = defined.get(path) or _class_privates(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Attribute)
                and node.attr in elsewhere - own
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
                and not (isinstance(node.value, ast.Call) and _called(node.value) == "super")
            ):
                bad.append(f"{path.relative_to(root)}:{node.lineno} .{node.attr}")
    assert not bad, bad
