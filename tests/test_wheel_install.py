"""A wheel that installs anywhere (issue 29): ``python -m build`` makes an sdist and, from it, a
wheel; the wheel goes into a fresh virtual environment outside the source tree, whose folder is
then made read-only, and the commands run from there with a fresh home folder, in an empty
working folder: ``bodyimage --version``, ``model info --json``, ``ik`` on the example targets,
``table1`` and ``demo --quick``. Every file they write lands in the working folder or the home
folder's cache (the pretraining, Numba's compiled code).

Read-only means read-only for root too: as root (CI) the commands run in a private mount
namespace (``unshare --mount``) in which the environment's folder is bind-mounted read-only, so a
write fails with EROFS whatever the permissions (the mount is gone when the command ends; the
machine's mounts are untouched). As another user, the folder's write permissions are removed.
Where neither can be had, the test is skipped, except in CI (``CI`` set), where it fails.

Minutes (the install fetches MuJoCo, Numba, OpenCV ... through pip; the first command compiles
the Numba code): marked ``slow_install``, it runs with ``pytest --slow-install`` (``make
test-install``, a step of ``.ci/run`` after ``make test``), and is skipped otherwise.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import stat
import subprocess
import sys
import tarfile
import time
import zipfile
from pathlib import Path

import pytest

import bodyimage

pytestmark = pytest.mark.slow_install

ROOT = Path(__file__).resolve().parents[1]
#: Not copied into the build's source folder: what a checkout accumulates (outputs, caches,
#: environments, an earlier build).
NOT_SOURCE = shutil.ignore_patterns(
    ".git",
    ".venv",
    "__pycache__",
    "*.egg-info",
    "build",
    "dist",
    "out",
    ".pytest_cache",
    ".ruff_cache",
    ".hypothesis",
    "MUJOCO_LOG.TXT",
)
#: The package's files that are not Python modules, as the source tree has them.
PACKAGE = ROOT / "src" / "bodyimage"
#: The time each step took (seconds), printed at the end (``pytest -rP`` shows it).
TIMES: dict[str, float] = {}


def run(cmd, what: str, timeout: float, **kwargs) -> subprocess.CompletedProcess:
    """Run ``cmd``; fail with its output unless it exits 0. Times it as ``what``."""
    start = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kwargs)
    TIMES[what] = TIMES.get(what, 0.0) + time.monotonic() - start
    assert done.returncode == 0, (
        f"{what}: {cmd} exited {done.returncode}\n--- stdout\n{done.stdout[-4000:]}"
        f"\n--- stderr\n{done.stderr[-4000:]}"
    )
    return done


def source_files() -> set[str]:
    """Every file of the package in the source tree, as a wheel names it (``bodyimage/...``)."""
    return {
        str(path.relative_to(PACKAGE.parent))
        for path in PACKAGE.rglob("*")
        if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc"
    }


def clean_env(**extra: str) -> dict[str, str]:
    """The environment of a user's fresh shell: no PYTHONPATH (that points at the source tree
    here), no MuJoCo, Numba, XDG or bodyimage settings, no display."""
    keep = ("PATH", "LANG", "LC_ALL", "TMPDIR")
    env = {k: os.environ[k] for k in keep if k in os.environ}
    return env | extra


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> dict[str, Path]:
    """``python -m build`` on a copy of the source tree: the sdist, and the wheel built from it."""
    base = tmp_path_factory.mktemp("build")
    source = base / "source"
    shutil.copytree(ROOT, source, ignore=NOT_SOURCE, symlinks=True)
    out = base / "dist"
    try:
        import build
    except ImportError:
        if os.environ.get("CI"):
            raise
        pytest.skip("the `build` package is not installed (it is in the test extra)")
    # Not the source tree's src on the path (PYTHONPATH); `build` itself where it lies outside
    # this environment's site-packages (a tool folder on PYTHONPATH).
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = os.path.dirname(os.path.dirname(build.__file__))
    if where not in site.getsitepackages():
        env["PYTHONPATH"] = where
    run([sys.executable, "-m", "build", "--outdir", str(out), str(source)], "build", 600, env=env)
    wheels, sdists = sorted(out.glob("*.whl")), sorted(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, sorted(out.iterdir())
    return {"wheel": wheels[0], "sdist": sdists[0]}


def test_the_wheel_holds_the_package_and_its_data_files(dist):
    names = set(zipfile.ZipFile(dist["wheel"]).namelist())
    package = {n for n in names if n.startswith("bodyimage/")}
    assert package == source_files(), "the wheel's package files differ from src/bodyimage"
    for needed in ("robot/kengoro.xml", "robot/scene.xml", "robot/kengoro.toml"):
        assert f"bodyimage/{needed}" in names
    schemas = {p.name for p in (PACKAGE / "schemas").glob("*.json")}
    assert schemas and {f"bodyimage/schemas/{s}" for s in schemas} <= names
    assert not any(n.endswith((".pyc", ".nbi", ".nbc")) or "__pycache__" in n for n in names)
    version = dist["wheel"].name.split("-")[1]
    assert version == bodyimage.__version__
    entry_points = f"bodyimage-{version}.dist-info/entry_points.txt"
    assert (
        "bodyimage = bodyimage.cli:app"
        in zipfile.ZipFile(dist["wheel"]).read(entry_points).decode()
    )


def test_the_sdist_holds_what_a_source_release_needs(dist):
    top = dist["sdist"].name.removesuffix(".tar.gz")
    with tarfile.open(dist["sdist"]) as sdist:
        names = {n.removeprefix(f"{top}/") for n in sdist.getnames()}
    for needed in (
        "pyproject.toml",
        "README.md",
        "CHANGELOG.md",
        "LICENSE",
        "Makefile",
        "tests/conftest.py",
        "tests/cli_helpers.py",
        "tests/data/other_robot/other.toml",
        "examples/ik_targets.json",
        "docs/formats.md",
    ):
        assert needed in names, needed
    assert {f"src/{n}" for n in source_files()} <= names
    assert not any(n.endswith((".pyc", ".nbi", ".nbc")) or "__pycache__" in n for n in names)


def read_only_runner(venv: Path) -> tuple[list[str], str]:
    """A command prefix under which ``venv`` is read-only for the command, and how."""
    if os.geteuid() != 0:
        for path in [venv, *venv.rglob("*")]:
            if not path.is_symlink():
                path.chmod(path.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
        return [], "write permissions removed (not root)"
    script = 'mount --bind "$1" "$1" && mount -o remount,ro,bind "$1" "$1" && shift && exec "$@"'
    prefix = ["unshare", "--mount", "--propagation", "private", "sh", "-c", script, "sh"]
    prefix.append(str(venv))
    if shutil.which("unshare") and subprocess.run([*prefix, "true"]).returncode == 0:
        return prefix, "read-only bind mount in a private mount namespace (root)"
    reason = "root, and no mount namespace to make the environment read-only (unshare --mount)"
    if os.environ.get("CI"):
        pytest.fail(reason)
    pytest.skip(reason)


def restore_write(venv: Path) -> None:
    for path in [venv, *venv.rglob("*")]:
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | stat.S_IWUSR)


@pytest.fixture(scope="module")
def installed(dist, tmp_path_factory):
    """A fresh virtual environment outside the source tree holding the wheel, read-only for
    the commands; yields a runner of its ``bodyimage`` with a fresh home and working folder."""
    base = tmp_path_factory.mktemp("installed")
    assert ROOT not in base.parents
    venv = base / "venv"
    run([sys.executable, "-m", "venv", str(venv)], "venv", 300, env=clean_env())
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet"]
    # torch first (the CPU build this machine's pip configuration offers; Makefile's comment).
    # pip runs with the user's environment (its configuration, its cache), less PYTHONPATH.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    run([*pip, "torch==2.13.0"], "install torch", 1200, env=env)
    run([*pip, str(dist["wheel"])], "install the wheel", 1200, env=env)
    prefix, how = read_only_runner(venv)
    home, work = base / "home", base / "work"
    home.mkdir()
    work.mkdir()
    env = clean_env(HOME=str(home), PATH=f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}")

    def bodyimage_cmd(*args: str, what: str, timeout: float = 900) -> subprocess.CompletedProcess:
        cmd = [*prefix, str(venv / "bin" / "bodyimage"), *args]
        return run(cmd, what, timeout, env=env, cwd=work)

    def python(code: str) -> subprocess.CompletedProcess:
        cmd = [*prefix, str(venv / "bin" / "python"), "-c", code]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=work, timeout=300)

    yield {
        "run": bodyimage_cmd,
        "python": python,
        "venv": venv,
        "home": home,
        "work": work,
        "how": how,
    }
    if os.geteuid() != 0:
        restore_write(venv)
    shutil.rmtree(venv, ignore_errors=True)  # over a gigabyte (torch)
    print(f"read-only: {how}")
    print(
        f"wheel {dist['wheel'].name}: {dist['wheel'].stat().st_size} bytes, "
        f"{len(zipfile.ZipFile(dist['wheel']).namelist())} files"
    )
    print("times (s): " + ", ".join(f"{k} {v:.1f}" for k, v in TIMES.items()))


def test_the_environment_is_read_only_and_bodyimage_comes_from_it(installed):
    venv = installed["venv"]
    site = next((venv / "lib").glob("python*/site-packages"))
    probe = f"open({str(site / 'bodyimage' / 'probe')!r}, 'w')"
    done = installed["python"](probe)
    # As root only the mount stops the write (root ignores permissions): EROFS, not EACCES.
    refusal = "Read-only file system" if os.geteuid() == 0 else "Permission denied"
    assert done.returncode != 0 and refusal in done.stderr, done.stderr
    done = installed["python"]("import bodyimage; print(bodyimage.__file__)")
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()).is_relative_to(site)


def test_the_five_commands_run_from_the_installed_wheel(installed):
    go, work, home = installed["run"], installed["work"], installed["home"]
    assert go("--version", what="--version").stdout == f"bodyimage {bodyimage.__version__}\n"

    info = json.loads(go("model", "info", "--json", what="model info").stdout)
    assert info["format_version"] == 1 and info["robot"]["name"] == "kengoro"
    assert Path(info["robot"]["description"]).is_relative_to(installed["venv"])

    targets = ROOT / "examples" / "ik_targets.json"
    go("ik", "--input", str(targets), "-o", "out.json", what="ik")
    results = json.loads((work / "out.json").read_text())["results"]
    assert len(results) == len(json.loads(targets.read_text())["targets"])

    go("table1", "-o", "t.json", what="table1")
    assert json.loads((work / "t.json").read_text())["format_version"] == 1

    go("demo", "--quick", "--seed", "0", "-o", "demo", what="demo --quick", timeout=1800)
    metrics = json.loads((work / "demo" / "metrics.json").read_text())
    assert metrics and (work / "demo" / "report.html").is_file()

    cache = home / ".cache" / "bodyimage"
    assert list((cache / "numba").rglob("*.nbi")), "Numba's cache is not in the user's cache"
    assert list(cache.glob("pretrain-*/body_image.json")), "no pretraining in the user's cache"
    written = {p.name for p in work.iterdir()}
    assert written <= {"out.json", "t.json", "demo", "MUJOCO_LOG.TXT"}, written
