"""Where bodyimage keeps what it caches: in the user's cache folder, never beside the installed
package (whose folder may be read-only: a system install, a shared virtual environment).

- The pretraining cache (:func:`pretraining_cache_dir`): ``$BODYIMAGE_CACHE``, else
  :func:`user_cache_home`.
- Numba's compiled code (:func:`use_user_numba_cache`): the ``bodyimage`` command sets
  ``NUMBA_CACHE_DIR`` to ``<user cache home>/numba`` unless it is set already. Importing the
  library sets nothing: there Numba writes its cache beside the modules where it can, else in
  its own user-wide cache folder.

This module imports neither Numba nor MuJoCo.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from collections.abc import MutableMapping
from pathlib import Path


def user_cache_home(environ: MutableMapping[str, str] = os.environ) -> Path:
    """``$XDG_CACHE_HOME/bodyimage`` where ``XDG_CACHE_HOME`` is an absolute path (the XDG base
    directory rule: a relative one is ignored), else ``~/.cache/bodyimage``."""
    xdg = environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "bodyimage"


def pretraining_cache_dir(environ: MutableMapping[str, str] = os.environ) -> Path:
    """Where pretrained body images are cached: ``$BODYIMAGE_CACHE``, else
    :func:`user_cache_home`."""
    given = environ.get("BODYIMAGE_CACHE")
    return Path(given) if given else user_cache_home(environ)


def numba_cache_dir(environ: MutableMapping[str, str] = os.environ) -> Path:
    """The folder the ``bodyimage`` command gives Numba for its cache: ``<user cache
    home>/numba`` (not under ``$BODYIMAGE_CACHE``, which holds pretrainings only)."""
    return user_cache_home(environ) / "numba"


def can_make(folder: Path) -> bool:
    """Whether ``folder`` is, or can be made as, a folder this process can create files in:
    the folder, else its nearest existing ancestor, is a folder with write and search
    permission (``os.access``, which also says no on a read-only file system). Makes nothing."""
    path = Path(os.path.abspath(folder))
    while not os.path.lexists(path):
        if path.parent == path:
            return False
        path = path.parent
    return path.is_dir() and os.access(path, os.W_OK | os.X_OK)


def use_user_numba_cache(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Point Numba's cache (``NUMBA_CACHE_DIR``) at :func:`numba_cache_dir`, unless the user set
    ``NUMBA_CACHE_DIR``; returns the folder set, or None where it was set already.

    For programs (the ``bodyimage`` command), before any module compiled with Numba is imported:
    Numba picks a function's cache folder when the function is defined. Where the user's cache
    folder cannot be made or written (no home folder, a read-only one), a private temporary
    folder, removed when the program ends, stands in: every run compiles again, but runs.
    Child processes (the ``ik`` workers) inherit the setting."""
    if "NUMBA_CACHE_DIR" in environ:
        return None
    try:
        folder = numba_cache_dir(environ)
    except RuntimeError:  # no home folder to be found
        folder = Path()
    if not folder.is_absolute() or not can_make(folder):
        folder = Path(tempfile.mkdtemp(prefix="bodyimage-numba-"))
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    environ["NUMBA_CACHE_DIR"] = str(folder)
    _reload_numba_config()
    return str(folder)


def _reload_numba_config() -> None:
    """Numba reads ``NUMBA_CACHE_DIR`` when it is imported; where it already was, it is told to
    read it again (functions defined after this use the new folder)."""
    import sys

    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.reload_config()
