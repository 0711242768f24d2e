"""The SVG document tree before svgelements reads it: parsed once by ElementTree, with the
elements SVG never paints directly (masks, markers, symbols, foreign objects) moved into a
``<defs>``, where svgelements does not render them but ``<use>`` still finds them by id."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..errors import SourceError

__all__ = ["NOT_RENDERED", "local_name", "parse_tree", "hide_unrendered", "to_bytes"]

SVG_NS = "http://www.w3.org/2000/svg"
#: Containers whose content is painted only through a reference (``mask=``, ``marker-start=``,
#: ``<use>``), never where it stands. svgelements already skips ``<defs>``, ``<clipPath>`` and
#: ``<pattern>``; these it would paint in place.
NOT_RENDERED = ("mask", "marker", "symbol", "foreignObject")


def local_name(tag) -> str:
    """``{namespace}name`` -> ``name`` (comments and processing instructions have no name)."""
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def parse_tree(data: bytes, label: str) -> ET.Element:
    """The root element of the XML ``data``; raises :class:`SourceError` naming ``label``."""
    try:
        return ET.fromstring(data)
    except ET.ParseError as e:
        raise SourceError(f"{label}: not a readable SVG (not well-formed XML: {e})") from None


def hide_unrendered(root: ET.Element) -> int:
    """Move every :data:`NOT_RENDERED` element (outermost ones) into a ``<defs>`` at the end of ``root``.

    Returns how many were moved.
    """
    moved = []
    stack = [root]
    while stack:  # iterative: the tree may be deep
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


def to_bytes(root: ET.Element) -> bytes:
    """The document as UTF-8 XML (entities already expanded, no DOCTYPE)."""
    return ET.tostring(root, encoding="utf-8")
