"""Errors raised by bodyimage. Each message says what was wrong and what to do."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class BodyImageError(Exception):
    """Base class of every error raised on purpose by bodyimage."""


#: The longest unknown name an error quotes whole, characters; a longer one is cut (a message
#: stays one bounded line).
NAME_CHARS = 80


class UnknownNameError(BodyImageError, KeyError):
    """A joint, muscle, group, site, keyframe or other name does not exist."""

    def __init__(self, kind: str, name: str, known: Iterable[str]):
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=3) if len(name) <= NAME_CHARS else []
        hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        shown = ", ".join(known[:12]) + (", ..." if len(known) > 12 else "")
        quoted = repr(name) if len(name) <= NAME_CHARS else repr(name[:NAME_CHARS]) + "…"
        super().__init__(f"Unknown {kind} {quoted}.{hint} Known {kind}s: {shown}")
        self.kind = kind
        self.name = name

    def __str__(self) -> str:  # KeyError would quote the message otherwise.
        return str(self.args[0])


class ModelError(BodyImageError):
    """A robot model file is missing, unreadable, or lacks something bodyimage needs."""


class InvalidInputError(BodyImageError, ValueError):
    """A user-supplied value (array shape, number, file content) is not acceptable."""


class BodyImageMismatchError(InvalidInputError):
    """A saved body image does not match the robot (or its two files do not match each other)."""

    def __init__(self, path: str, differences: list[str]):
        listed = ";\n  - ".join(differences)
        super().__init__(
            f"Body image {path} does not match this robot:\n  - {listed}.\n"
            "Pretrain a new body image for this robot (or load the robot it was made for)."
        )
        self.differences = differences


class OutputError(BodyImageError, OSError):
    """An output could not be written: the disk or the quota is full, the file system is
    read-only, or permission is denied. The message names the output and says what was removed
    (the half-written file); ``errno``, ``strerror`` and ``filename`` are the failed call's, so
    the error is still an :class:`OSError` to code that catches those."""

    def __init__(self, message: str, cause: OSError | None = None):
        super().__init__(message)
        if cause is not None:
            self.errno, self.strerror, self.filename = cause.errno, cause.strerror, cause.filename

    def __str__(self) -> str:  # OSError would show "[Errno 28] ..." once errno is set.
        return str(self.args[0])


class InfeasibleTensionsError(BodyImageError):
    """No tensions within the limits hold the posture against gravity and the load."""


class Terminated(KeyboardInterrupt):
    """The ``bodyimage`` command was asked to stop by a signal (SIGTERM, SIGHUP): raised where
    the command was, as Ctrl-C raises :class:`KeyboardInterrupt`, so that every ``with`` block
    unwinds (a temporary output file is removed). Only the command installs the handler that
    raises it (:func:`bodyimage.cli.stop_signals`), never the library on import.

    Attributes:
        signum: the signal's number.
        exit_status: the command's exit status, 128 + ``signum`` (143 for SIGTERM, 129 for
            SIGHUP).
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
        self.exit_status = 128 + signum
