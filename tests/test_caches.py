"""Caches go to the user's cache folder, never beside the installed package (issue 29):
bodyimage.caches, and the command setting Numba's cache folder before anything is compiled."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from bodyimage import caches


def test_the_user_cache_home_follows_xdg_cache_home_when_absolute(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert caches.user_cache_home({}) == tmp_path / "home" / ".cache" / "bodyimage"
    xdg = {"XDG_CACHE_HOME": str(tmp_path / "xdg")}
    assert caches.user_cache_home(xdg) == tmp_path / "xdg" / "bodyimage"
    relative = {"XDG_CACHE_HOME": "relative/cache"}  # the XDG rule: ignored
    assert caches.user_cache_home(relative) == tmp_path / "home" / ".cache" / "bodyimage"


def test_the_pretraining_cache_is_bodyimage_cache_else_the_user_cache_home(tmp_path):
    xdg = str(tmp_path / "xdg")
    assert caches.pretraining_cache_dir({"XDG_CACHE_HOME": xdg}) == tmp_path / "xdg" / "bodyimage"
    given = {"XDG_CACHE_HOME": xdg, "BODYIMAGE_CACHE": str(tmp_path / "mine")}
    assert caches.pretraining_cache_dir(given) == tmp_path / "mine"
    # Numba's cache does not go under $BODYIMAGE_CACHE, which holds pretrainings only.
    assert caches.numba_cache_dir(given) == tmp_path / "xdg" / "bodyimage" / "numba"


def test_numba_is_pointed_at_the_user_cache_unless_the_user_chose(tmp_path):
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg")}
    assert caches.use_user_numba_cache(env) == str(tmp_path / "xdg" / "bodyimage" / "numba")
    assert env["NUMBA_CACHE_DIR"] == str(tmp_path / "xdg" / "bodyimage" / "numba")
    assert not (tmp_path / "xdg").exists()  # nothing made until Numba writes
    mine = {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "NUMBA_CACHE_DIR": "/my/numba"}
    assert caches.use_user_numba_cache(mine) is None
    assert mine["NUMBA_CACHE_DIR"] == "/my/numba"


def test_a_cache_home_that_cannot_be_made_gives_a_private_temporary_folder(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    env = {"XDG_CACHE_HOME": str(blocker / "cache")}  # under a regular file: cannot be made
    assert not caches.can_make(blocker / "cache" / "bodyimage" / "numba")
    folder = Path(caches.use_user_numba_cache(env))
    assert folder.is_dir() and folder.name.startswith("bodyimage-numba-")
    assert folder.stat().st_mode & 0o077 == 0  # this user's alone


def test_can_make_reads_permissions_and_makes_nothing(tmp_path):
    assert caches.can_make(tmp_path / "a" / "b")
    assert not (tmp_path / "a").exists()
    (tmp_path / "file").write_text("")
    assert not caches.can_make(tmp_path / "file")
    if os.geteuid() != 0:  # root writes in a folder without write permission
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        assert not caches.can_make(locked / "numba")


@pytest.mark.parametrize("numba_first", [False, True])
def test_the_command_compiles_into_the_user_cache(tmp_path, numba_first):
    """A command run as ``bodyimage ...`` gives Numba ``~/.cache/bodyimage/numba`` before any
    compiled module is defined (also where Numba was imported first): a compiled function then
    caches there."""
    home = tmp_path / "home"
    home.mkdir()
    code = (
        ("import numba\n" if numba_first else "") + "from typer.testing import CliRunner\n"
        "from bodyimage.cli import app\n"
        "result = CliRunner().invoke(app, ['model', 'info', '--json'])\n"
        "assert result.exit_code == 0, result.output\n"
        "from bodyimage import compiled\n"
        "assert compiled.maximum(1.0, 2.0) == 2.0\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env |= {"HOME": str(home), "PYTHONPATH": os.pathsep.join(sys.path)}
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    numba = home / ".cache" / "bodyimage" / "numba"
    assert sorted(p.suffix for p in numba.rglob("compiled.maximum-*")) == [".nbc", ".nbi"]
