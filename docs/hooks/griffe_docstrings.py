"""Griffe extension for the API reference: docstrings as the code writes them.

- ``#:`` comments above a module or class attribute are its docstring (the Sphinx convention the
  code uses, which Griffe does not read by itself).
- Sphinx roles (``:class:`X```, ``:func:`~a.b.f```, ``:meth:``, ``:attr:``, ``:data:``,
  ``:mod:``, ``:exc:``) become cross-references where the reference documents the object (a name
  in a subpackage's ``__all__``, a documented member of one, or a public subpackage), and code
  spans elsewhere: the reference shows only the public API, so a private name stays text. A
  cross-reference that does not resolve fails the strict build.
"""

from __future__ import annotations

import ast
import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|data|const|mod|exc|obj):`(~?)\.?([^`<>]+)`")


class DocstringConventions(griffe.Extension):
    """Reads ``#:`` comments and turns Sphinx roles into cross-references or code spans."""

    def on_attribute_instance(self, *, node, attr, agent, **kwargs) -> None:
        if attr.docstring is not None or not isinstance(node, ast.AST) or attr.lineno is None:
            return
        lines = agent.code.splitlines()
        comment: list[str] = []
        i = attr.lineno - 2  # the line above the assignment, 0-based
        while i >= 0 and lines[i].strip().startswith("#:"):
            comment.insert(0, lines[i].strip()[2:].removeprefix(" "))
            i -= 1
        if comment:
            attr.docstring = griffe.Docstring(
                "\n".join(comment),
                lineno=i + 2,
                endlineno=attr.lineno - 1,
                parent=attr,
                parser=agent.docstring_parser,
                parser_options=agent.docstring_options,
            )

    def on_package(self, *, pkg, loader, **kwargs) -> None:
        documented = _documented(pkg)
        for obj in _objects(pkg):
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = ROLE.sub(
                    lambda m, o=obj: _reference(o, m, loader, documented), obj.docstring.value
                )


def _documented(pkg) -> set[str]:
    """Paths of what the API reference documents: each public subpackage and its exports."""
    paths = set()
    for sub in pkg.modules.values():
        if not sub.is_init_module or sub.exports is None:
            continue
        paths.add(sub.path)
        for name in sub.exports:
            member = sub.members.get(name)
            if member is None or member.is_module:  # a function named as its module: by path
                continue
            paths.add(f"{sub.path}.{name}")
            try:
                paths.add(member.final_target.path if member.is_alias else member.path)
            except griffe.AliasResolutionError:
                pass
    return paths


def _objects(obj):
    """Every object defined in the package (aliases skipped: their target is visited)."""
    yield obj
    for member in obj.members.values():
        if not member.is_alias:
            yield from _objects(member)


def _reference(obj, match: re.Match, loader, documented: set[str]) -> str:
    text = match.group(2).strip()
    shown = text.rsplit(".", 1)[-1] if match.group(1) else text
    path = _target_path(obj, text, loader)
    if path is not None and _is_documented(path, loader, documented):
        return f"[`{shown}`][{path}]"
    return f"`{shown}`"


def _target_path(obj, text: str, loader) -> str | None:
    """The canonical path the role names, resolved in the docstring's scope, or None."""
    first, _, rest = text.partition(".")
    scope = obj if obj.is_class or obj.is_module else obj.parent
    try:
        path = scope.resolve(first) + (f".{rest}" if rest else "")
    except griffe.NameResolutionError:
        path = text
    try:
        target = loader.modules_collection[path]
        return target.final_target.path if target.is_alias else target.path
    except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None


def _is_documented(path: str, loader, documented: set[str]) -> bool:
    if path in documented:
        return True
    parent, _, name = path.rpartition(".")
    if parent not in documented or name.startswith("_"):
        return False
    owner = loader.modules_collection[parent]
    owner = owner.final_target if owner.is_alias else owner
    if not owner.is_class:
        return False
    member = owner.members.get(name)
    return member is not None and member.docstring is not None
