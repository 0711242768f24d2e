"""A Griffe extension for the docs site: the docstrings' Sphinx roles as the site's own cross-references.

The docstrings are written for ``help()`` and IDEs with Sphinx roles (``:func:`~jaxcalli.plan_batch```,
``:class:`Trajectory```). mkdocstrings does not read roles, so without this they appear literally on
the site. Here every role becomes an autorefs cross-reference to the object it names, resolved the
way Python would from the docstring's own scope (a relative name through the module's imports):
``<autoref identifier="jaxcalli.batched.plan_batch" optional><code>plan_batch</code></autoref>``,
a link where the site documents the target and plain code where it does not. ``mkdocs.yml`` loads it.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(func|class|mod|data|attr|meth|obj|exc|const):`(~?)([^`<]+?)`")
"""A Sphinx role: kind, ``~`` (show the last component only), target."""


def walk(pkg: griffe.Object):
    """Every object of the package once (aliases skipped)."""
    seen: set[int] = set()
    stack = [pkg]
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        yield obj
        stack.extend(member for member in obj.members.values() if not member.is_alias)


def index(pkg: griffe.Object) -> dict[str, list[str]]:
    """Last component of a path -> every full path that ends with it (for unique short names)."""
    out: dict[str, list[str]] = {}
    for obj in walk(pkg):
        out.setdefault(obj.name, []).append(obj.path)
    return out


def resolve(obj: griffe.Object, target: str, names: dict[str, list[str]] | None = None) -> str:
    """The full path ``target`` names from ``obj``'s scope: absolute as written, ``.x`` relative to
    the module's package, else through the scope's names and imports, else the one object of the
    package with that name (``names``: :func:`index`); ``target`` itself where none of these finds
    it (the link then falls back to plain code)."""
    target = target.strip().removesuffix("()")
    if target.startswith("jaxcalli"):
        return target
    module = obj.module
    if target.startswith("."):
        package = module.path if module.is_init_module else module.path.rpartition(".")[0]
        return f"{package}.{target.lstrip('.')}"
    head, _, rest = target.partition(".")
    scope: Any = obj if obj.is_module or obj.is_class else obj.parent  # names resolve in a module or class
    while scope is not None:
        try:
            base = scope.resolve(head)
        except (griffe.NameResolutionError, AttributeError):
            scope = scope.parent
            continue
        return f"{base}.{rest}" if rest else base
    found = (names or {}).get(target, [])
    return found[0] if len(found) == 1 else target


def rewrite(text: str, obj: griffe.Object, names: dict[str, list[str]] | None = None) -> str:
    """``text`` with every Sphinx role replaced by an optional autorefs cross-reference."""

    def one(match: re.Match) -> str:
        short, target = match.group(2), match.group(3).strip()
        shown = target.rsplit(".", 1)[-1] if short else target.lstrip(".")
        return f'<autoref identifier="{resolve(obj, target, names)}" optional><code>{shown}</code></autoref>'

    return ROLE.sub(one, text)


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring of the package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        names = index(pkg)
        for obj in walk(pkg):
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = rewrite(obj.docstring.value, obj, names)
