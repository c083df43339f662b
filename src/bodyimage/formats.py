"""Versioned file formats: the JSON Schemas in ``bodyimage/schemas`` and their validation.

Every JSON file bodyimage reads or writes for a person (``ik`` targets and results, the
metrics.json of ``learn``, ``steer`` and ``demo``) has a schema here and a ``format_version``
field; docs/formats.md describes each field with its unit. A file without ``format_version``
predates versioning (version 0).
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from bodyimage.exceptions import InvalidInputError

#: The version written into every file; raised when a field changes meaning or goes away.
FORMAT_VERSION = 1

#: The schemas: name -> file in ``bodyimage/schemas``.
SCHEMAS = {
    "ik_target": "ik_target.schema.json",
    "ik_targets": "ik_targets.schema.json",
    "ik_result": "ik_result.schema.json",
    "steer_metrics": "steer_metrics.schema.json",
    "learn_metrics": "learn_metrics.schema.json",
    "demo_metrics": "demo_metrics.schema.json",
    "model_info": "model_info.schema.json",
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


def validate(obj: Any, name: str, what: str = "") -> None:
    """Check ``obj`` against schema ``name``; raise InvalidInputError naming the first bad field.

    Args:
        obj: the parsed JSON document.
        name: which schema (a key of :data:`SCHEMAS`).
        what: how the message names the document (a file name), default the schema's name.
    """
    errors = sorted(_validator(name).iter_errors(obj), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        more = f" ({len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise InvalidInputError(
            f"{what or name}: field {where}: {err.message}{more} (format: docs/formats.md)"
        )
