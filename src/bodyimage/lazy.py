"""Names of a package that load on first use (PEP 562), so that importing the package imports
none of its heavy modules (MuJoCo, PyTorch) until a name that needs one is read."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Any


def lazy_names(package: str, home: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: each name of ``home`` is imported from the
    module ``home[name]`` the first time it is read."""

    def __getattr__(name: str) -> Any:
        if name in home:
            return getattr(import_module(home[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
