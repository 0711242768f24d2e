"""The SVG document tree before svgelements reads it.

Parsed once by ElementTree (:func:`~jaxcalli.sources.reader.parse_xml`: nesting limited,
entities bounded, nothing external fetched); then the elements SVG never paints where they stand
(masks, markers, symbols, foreign objects) are moved into a ``<defs>``, where svgelements does
not render them but ``<use>`` still finds them by id; then the ``<use>`` references are checked
the way svgelements will follow them (:func:`check_references`): no cycles, chains at most
:data:`~jaxcalli.limits.MAX_USE_DEPTH` long, at most :data:`~jaxcalli.limits.MAX_XML_DEPTH`
levels and :data:`~jaxcalli.limits.MAX_SVG_ELEMENTS` elements once expanded. Every walk here is
iterative, so no document can exhaust Python's recursion.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import NamedTuple

from ..errors import SourceError
from ..limits import MAX_SVG_ELEMENTS, MAX_USE_DEPTH, MAX_XML_DEPTH
from .reader import local_name, parse_xml

__all__ = ["NOT_RENDERED", "Expanded", "parse_tree", "hide_unrendered", "check_references", "to_bytes"]

#: Containers whose content is painted only through a reference (``mask=``, ``marker-start=``,
#: ``<use>``), never where it stands. svgelements already skips ``<defs>``, ``<clipPath>`` and
#: ``<pattern>``; these it would paint in place.
NOT_RENDERED = ("mask", "marker", "symbol", "foreignObject")
_XLINK_HREF = "{http://www.w3.org/1999/xlink}href"


class Expanded(NamedTuple):
    """Size of an element's subtree with ``<use>`` references followed (as svgelements inlines them)."""

    depth: int  # levels, the element itself included
    elements: int  # elements, the element itself included
    uses: int  # most <use> elements on one chain from the element down


def parse_tree(data: bytes, label: str) -> ET.Element:
    """The root element of the SVG ``data``; raises :class:`SourceError` naming ``label``."""
    return parse_xml(data, label, "SVG")


def hide_unrendered(root: ET.Element) -> int:
    """Move every :data:`NOT_RENDERED` element (outermost ones) into a ``<defs>`` at the end of ``root``.

    Returns how many were moved.
    """
    moved = []
    stack = [root]
    while stack:
        parent = stack.pop()
        for child in list(parent):
            if local_name(child.tag) in NOT_RENDERED:
                parent.remove(child)
                moved.append(child)
            else:
                stack.append(child)
    if moved:
        ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
        defs = ET.SubElement(root, ns + "defs")
        defs.extend(moved)
    return len(moved)


def _use_target(el: ET.Element, ids: dict[str, ET.Element]) -> ET.Element | None:
    """The element a ``<use>`` inlines, resolved as svgelements does (``href`` over
    ``xlink:href``, the first character dropped: ``#id``)."""
    if local_name(el.tag) != "use":
        return None
    url = el.get("href", el.get(_XLINK_HREF))
    return ids.get(url[1:]) if url else None


def _describe(el: ET.Element) -> str:
    """``<use id="x">``, or ``<use href="#y">`` for a use without id, or ``<g>``, for messages."""
    name = local_name(el.tag)
    url = el.get("href", el.get(_XLINK_HREF))
    if el.get("id"):
        return f'<{name} id="{el.get("id")}">'
    return f'<{name} href="{url}">' if url else f"<{name}>"


def check_references(root: ET.Element, label: str) -> Expanded:
    """Check the ``<use>`` references of the tree as svgelements will expand them; return the
    expanded size of ``root``.

    Raises :class:`SourceError` naming ``label`` and the ``<use>`` element for a reference cycle
    (a use whose target contains it), and for an expansion beyond :data:`MAX_USE_DEPTH` uses on a
    chain, :data:`MAX_XML_DEPTH` levels or :data:`MAX_SVG_ELEMENTS` elements.
    """
    ids = {i: el for el in root.iter() if (i := el.get("id")) is not None}
    done: dict[int, Expanded] = {}
    path: list[ET.Element] = []  # the elements being expanded, outermost first
    on_path: set[int] = set()
    stack: list[tuple[ET.Element, bool]] = [(root, False)]
    while stack:
        el, finished = stack.pop()
        key = id(el)
        if finished:
            done[key] = _expanded(el, ids, done, label)
            path.pop()
            on_path.discard(key)
            continue
        if key in done:
            continue
        if key in on_path:
            cycle = path[[id(p) for p in path].index(key) :]
            use = next(e for e in reversed(cycle) if _use_target(e, ids) is not None)
            url = use.get("href", use.get(_XLINK_HREF))
            raise SourceError(
                f"{label}: {_describe(use)} refers to {url}, which contains it (a cycle of "
                "references); point it at something outside itself"
            )
        path.append(el)
        on_path.add(key)
        stack.append((el, True))
        stack.extend((c, False) for c in reversed(_children(el, ids)))  # document order first
    return done[id(root)]


def _children(el: ET.Element, ids: dict[str, ET.Element]) -> list[ET.Element]:
    target = _use_target(el, ids)
    return list(el) + ([target] if target is not None else [])


def _expanded(el: ET.Element, ids: dict[str, ET.Element], done: dict[int, Expanded], label: str) -> Expanded:
    kids = [done[id(c)] for c in _children(el, ids)]
    is_use = _use_target(el, ids) is not None
    out = Expanded(
        depth=1 + max((k.depth for k in kids), default=0),
        elements=1 + sum(k.elements for k in kids),
        uses=int(is_use) + max((k.uses for k in kids), default=0),
    )
    where = f" at {_describe(el)}"
    if out.uses > MAX_USE_DEPTH:
        raise SourceError(f"{label}: <use> references nested deeper than {MAX_USE_DEPTH}{where}; simplify the drawing")
    if out.depth > MAX_XML_DEPTH:
        raise SourceError(
            f"{label}: elements nested deeper than {MAX_XML_DEPTH} levels once <use> references "
            f"are followed{where}; simplify the drawing"
        )
    if out.elements > MAX_SVG_ELEMENTS:
        raise SourceError(
            f"{label}: <use> references expand the drawing to more than {MAX_SVG_ELEMENTS} elements{where}; simplify the drawing"
        )
    return out


def to_bytes(root: ET.Element) -> bytes:
    """The document as UTF-8 XML (entities already expanded, no DOCTYPE)."""
    return ET.tostring(root, encoding="utf-8")
