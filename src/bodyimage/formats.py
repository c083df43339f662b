"""Versioned file formats: the JSON Schemas in ``bodyimage/schemas`` and their validation.

Every JSON file bodyimage reads or writes for a person (``ik`` targets and results, the
metrics.json of ``learn``, ``steer`` (either task) and ``demo``, ``model info --json``,
``table1``'s output) has a schema here and a ``format_version`` field; docs/formats.md
describes each field with its unit. A file without ``format_version`` predates versioning
(version 0).
"""

from __future__ import annotations

import json
import reprlib
from functools import cache
from importlib import resources
from typing import Any

from bodyimage.exceptions import InvalidInputError

#: The version written into every file; raised when a field changes meaning or goes away.
FORMAT_VERSION = 1

#: The most characters of a value an error message quotes (:func:`excerpt`): a file's bad value
#: can be megabytes long, and an error is one line a person reads.
EXCERPT_CHARS = 80
#: The most characters of a schema error's own text (:func:`validate`), its excerpts included.
MESSAGE_CHARS = 240

#: The schemas: name -> file in ``bodyimage/schemas``.
SCHEMAS = {
    "ik_target": "ik_target.schema.json",
    "ik_targets": "ik_targets.schema.json",
    "ik_result": "ik_result.schema.json",
    "steer_metrics": "steer_metrics.schema.json",
    "reach_metrics": "reach_metrics.schema.json",
    "learn_metrics": "learn_metrics.schema.json",
    "demo_metrics": "demo_metrics.schema.json",
    "model_info": "model_info.schema.json",
    "table1": "table1.schema.json",
}


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema ``name`` (a key of :data:`SCHEMAS`) as a dict."""
    if name not in SCHEMAS:
        from bodyimage.exceptions import UnknownNameError

        raise UnknownNameError("schema", name, SCHEMAS)
    return json.loads(_text(SCHEMAS[name]))


@cache
def _text(filename: str) -> str:
    return resources.files("bodyimage").joinpath("schemas", filename).read_text()


@cache
def _validator(name: str):
    from jsonschema import Draft202012Validator
    from referencing import Registry, Resource

    resources_ = [(s["$id"], Resource.from_contents(s)) for s in (schema(n) for n in SCHEMAS)]
    registry = Registry().with_resources(resources_)
    return Draft202012Validator(schema(name), registry=registry)


class _Short(reprlib.Repr):
    """``repr`` that stops early: a few entries of a list or an object, the start of a text (its
    cut marked with "…"), so a value of any size is quoted at a bounded cost."""

    def __init__(self, limit: int):
        super().__init__()
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 3, 8, 8, 4
        self.maxstring = self.maxlong = self.maxother = limit

    def repr_str(self, x: str, level: int) -> str:
        return repr(x) if len(x) <= self.maxstring else repr(x[: self.maxstring]) + "…"


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)``, cut to at most ``limit`` characters (the cut marked with "…"): how an
    error message quotes a value read from a file."""
    try:
        text = _Short(limit).repr(value)
    except (ValueError, RecursionError):  # an integer too long to print; nesting too deep
        text = f"<a {type(value).__name__}>"
    return cut(text, limit)


def cut(text: str, limit: int) -> str:
    """``text`` if it has at most ``limit`` characters, else its start and "…" (``limit`` in
    all)."""
    return text if len(text) <= limit else text[: limit - 1] + "…"


#: Significant digits of the numbers bodyimage writes for a person to read (:func:`tidy`): far
#: beyond any measurement of a robot, and short of a double's 15-17, where the binary noise of a
#: conversion or a sum shows.
TIDY_DIGITS = 12


def tidy(value: float, places: int | None = None) -> float:
    """``value`` as a file written for a person holds it: to :data:`TIDY_DIGITS` significant
    digits, and also to ``places`` decimals where given (degrees: 9, a billionth of a degree), so
    that the noise of a conversion does not show (30 degrees from radians is 30.0, not
    29.999999999999996; a sum of masses 37.5, not 37.49999999999999). -0.0 is 0.0."""
    value = float(f"{float(value):.{TIDY_DIGITS}g}")
    if places is not None:
        value = round(value, places)
    return value + 0.0


def validate(obj: Any, name: str, what: str = "") -> None:
    """Check ``obj`` against schema ``name``; raise InvalidInputError naming the first bad field.

    Args:
        obj: the parsed JSON document.
        name: which schema (a key of :data:`SCHEMAS`).
        what: how the message names the document (a file name), default the schema's name.

    The message quotes the bad value by an :func:`excerpt` and is one line of bounded length.
    """
    errors = sorted(_validator(name).iter_errors(obj), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        where = cut("/".join(str(p) for p in err.absolute_path), EXCERPT_CHARS) or "(top level)"
        more = f" ({len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise InvalidInputError(
            f"{what or name}: field {where}: {_short_message(err)}{more} (format: docs/formats.md)"
        )


def _short_message(err) -> str:
    """jsonschema's message with the value it quotes (``repr`` of the instance, the message's
    start: "'x...' is not of type 'array'") replaced by an excerpt, then cut to
    :data:`MESSAGE_CHARS` (other quoted parts, such as unexpected property names)."""
    message = " ".join(err.message.split("\n"))
    if len(message) <= MESSAGE_CHARS:
        return message
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        known = err.schema.get("properties", {})
        extra = sorted(str(k) for k in err.instance if k not in known)
        shown = ", ".join(excerpt(k) for k in extra[:3])
        more = f" and {len(extra) - 3} more" if len(extra) > 3 else ""
        verb = "was" if len(extra) == 1 else "were"
        return cut(
            f"Additional properties are not allowed ({shown}{more} {verb} unexpected)",
            MESSAGE_CHARS,
        )
    try:
        quoted = repr(err.instance)
    except ValueError:  # an integer too long to print
        quoted = ""
    if len(quoted) > EXCERPT_CHARS and quoted in message:
        message = message.replace(quoted, excerpt(err.instance))
    return cut(message, MESSAGE_CHARS)
