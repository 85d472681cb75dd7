"""MJCF default classes: an element's attribute as MuJoCo resolves it (its own value, else
the innermost ``<default class>`` that sets it; a class inherits from the classes it is
nested in; a body's ``childclass`` applies to what it holds, ``class`` overrides it)."""

from __future__ import annotations

import functools
from typing import Callable
from xml.etree import ElementTree

__all__ = ["Lookup", "default_chains", "joints_of", "attribute"]


Lookup = Callable[[str], "str | None"]  # an attribute of one element, through its classes


def default_chains(root: ElementTree.Element) -> dict[str, list[ElementTree.Element]]:
    """``{class: [outermost default, ..., the class's default]}`` (a class inherits from the
    classes it is nested in)."""
    chains: dict[str, list[ElementTree.Element]] = {}

    def collect(el: ElementTree.Element, chain: list[ElementTree.Element]) -> None:
        for d in el.findall("default"):
            here = chain + [d]
            chains[d.get("class", "main")] = here
            collect(d, here)

    collect(root, [])
    return chains


def joints_of(root: ElementTree.Element) -> list[tuple[ElementTree.Element, Lookup]]:
    """Every ``<joint>`` of the worldbody with a lookup of its attributes through the
    default classes (the joint's ``class``, else the nearest body ``childclass``, else
    "main")."""
    chains = default_chains(root)
    out: list[tuple[ElementTree.Element, Lookup]] = []

    def walk(el: ElementTree.Element, childclass: str) -> None:
        for c in el:
            if c.tag == "body":
                walk(c, c.get("childclass", childclass))
            elif c.tag == "joint":
                chain = chains.get(c.get("class", childclass), chains.get("main", []))
                out.append((c, functools.partial(attribute, c, chain)))

    for wb in root.iter("worldbody"):
        walk(wb, "main")
    return out


def attribute(el: ElementTree.Element, chain: list[ElementTree.Element], key: str,
               tag: str = "joint") -> str | None:
    """``key`` of ``el``: its own, else from the innermost class of ``chain`` whose ``<tag>``
    sets it."""
    if el.get(key) is not None:
        return el.get(key)
    for d in reversed(chain):
        j = d.find(tag)
        if j is not None and j.get(key) is not None:
            return j.get(key)
    return None
