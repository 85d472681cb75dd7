"""Reading a robot description's XML (URDF, MJCF) safely: one FormatError for every way a
path or its text can be wrong, a size cap, and parsing in one pass.

``ElementTree.parse`` feeds expat 64 KB at a time, and expat re-scans a token that spans
buffers from its start, so a single huge token (a 200 MB comment) costs quadratic time: minutes.
Feeding the whole text at once is linear.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.etree import ElementTree

from .errors import FormatError, shorten

__all__ = ["MAX_XML_BYTES", "missing_reason", "read_xml"]

# A URDF or MJCF file is kinematics and inertias (meshes are separate files): the largest
# real ones are a few MB; beyond this it is no robot description, and the tree would use
# several times its size in memory.
MAX_XML_BYTES = 64 * 2**20


def missing_reason(p: Path) -> str | None:
    """Why ``p`` is not a readable regular file ("does not exist", "is a directory", ...),
    or None if it is one."""
    if str(p) == "":
        return "is empty"
    if p.is_dir():
        return "is a directory"
    if p.is_file():
        return None
    if os.path.lexists(p):
        return ("is a symbolic link that does not resolve (a loop, or a missing target)"
                if p.is_symlink() else "is not a regular file")
    return "does not exist"


def read_xml(p: Path, what: str) -> ElementTree.Element:
    """The root element of the XML file ``p``; FormatError (naming ``what``, e.g. "MJCF
    file") if it is missing, larger than MAX_XML_BYTES or not well-formed XML."""
    reason = missing_reason(p)
    if reason is not None:
        raise FormatError(f"{what} {str(p)!r} {reason}")
    size = p.stat().st_size
    if size > MAX_XML_BYTES:
        raise FormatError(f"{what} {str(p)!r} is {size / 2**20:.0f} MB: at most "
                          f"{MAX_XML_BYTES // 2**20} MB (a robot description is kinematics and "
                          "inertias; meshes are separate files)")
    parser = ElementTree.XMLParser()
    try:
        parser.feed(p.read_bytes())
        return parser.close()
    except (ElementTree.ParseError, OSError, ValueError) as exc:
        raise FormatError(f"{what} {str(p)!r} is not valid XML: {shorten(str(exc))}") from None
