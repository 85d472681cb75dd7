"""Reading MuJoCo MJCF arm files into a Pinocchio model with their joint friction.

Owns what Pinocchio's MJCF parser (``pin.buildModelFromMJCF``) gets wrong or leaves to
the caller, checked against MuJoCo's own compiler (tests/test_mjcf.py):

* a slide joint's ``range`` is a length, never converted from degrees (Pinocchio 4.1
  multiplies every range by pi/180 under ``<compiler angle="degree"/>``, MJCF's default);
* ``limited="false"`` means no limits even when a ``range`` is written (Pinocchio keeps it);
* ``frictionloss`` and ``damping`` become the robot's Coulomb and viscous friction (and are
  removed from the Pinocchio model, so the Friction object is their one home); ``armature``
  stays in ``model.armature``;
* a negative ``<inertial mass>`` (read as 0 by Pinocchio) is a ConfigError naming the body;
* ``<equality><joint joint1=A joint2=B/>`` (A follows B, MJCF's mimic joint) is reported so
  the loader can lock A; ``connect``/``weld``/other equalities are closed loops or welds
  the plant cannot model: a ConfigError naming them.

Default classes (``<default class>``, ``class``, ``childclass``) and ``<include file>`` are
resolved for the attributes read here. Finding and locking joints is
:mod:`tdcac_arm.robot_loading`'s job.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from .errors import ConfigError, FormatError, shorten

__all__ = ["MjcfModel", "read_mjcf", "MJCF_SUFFIXES"]

MJCF_SUFFIXES = (".xml", ".mjcf")
_MAX_INCLUDES = 100  # nesting and count of <include>: a file including itself would never end


@dataclass(frozen=True)
class MjcfModel:
    """A parsed MJCF file.

    Attributes:
        model: the Pinocchio model (joint ranges as MuJoCo reads them: rad or m; damping and
            friction zeroed, see ``friction``).
        visual: builds the visual GeometryModel of a model with this file's bodies.
        friction: ``{"coulomb": frictionloss, "viscous": damping}`` per velocity coordinate
            of ``model`` (N*m or N; N*m*s/rad or N*s/m), a Friction table.
        followers: ``{joint1: joint2}`` of every ``<equality><joint>`` (joint1 follows joint2).
    """

    model: pin.Model
    visual: Callable[[pin.Model], pin.GeometryModel]
    friction: dict
    followers: dict[str, str]


def read_mjcf(path: str | Path) -> MjcfModel:
    """Parse the MJCF file ``path``; FormatError if it is missing or cannot be parsed,
    ConfigError for an equality constraint other than a joint coupling."""
    from .robot_models import _capture_stderr, _parser_message

    p = Path(path)
    if str(path) == "" or p.is_dir() or not p.is_file():
        what = "is empty" if str(path) == "" else "is a directory" if p.is_dir() else "does not exist"
        raise FormatError(f"MJCF file {str(p)!r} {what}: give a MuJoCo .xml file")
    root = _expanded(p)
    if root.tag != "mujoco":
        raise FormatError(f"MJCF file {str(p)!r} is not MJCF: its root element is <{root.tag}>, "
                          "not <mujoco>")
    followers = _joint_equalities(p, root)
    _check_masses(p, root)
    with _capture_stderr() as captured:
        try:
            model = pin.buildModelFromMJCF(str(p))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with C++ text
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        raise FormatError(f"MJCF file {str(p)!r} could not be parsed: "
                          f"{_parser_message(captured) or shorten(' '.join(str(error).split()))}"
                          ) from None
    _fix_limits(model, root)
    friction = {"coulomb": np.array(model.friction).tolist(),
                "viscous": np.array(model.damping).tolist()}
    model.friction = np.zeros(model.nv)
    model.damping = np.zeros(model.nv)
    model.lowerDryFrictionLimit = np.zeros(model.nv)
    model.upperDryFrictionLimit = np.zeros(model.nv)

    def visual(m: pin.Model) -> pin.GeometryModel:
        return pin.buildGeomFromMJCF(m, str(p), pin.GeometryType.VISUAL)

    return MjcfModel(model, visual, friction, followers)


def _expanded(p: Path) -> ElementTree.Element:
    """The XML tree of ``p`` with every ``<include file>`` replaced by the included file's
    children (paths relative to the including file, as MuJoCo reads them)."""
    try:
        root = ElementTree.parse(p).getroot()
    except (ElementTree.ParseError, OSError, ValueError) as exc:
        raise FormatError(f"MJCF file {str(p)!r} is not valid XML: {shorten(str(exc))}") from None
    count = 0
    while True:
        found = [(parent, child) for parent in root.iter() for child in parent
                 if child.tag == "include"]
        if not found:
            return root
        for parent, inc in found:
            count += 1
            if count > _MAX_INCLUDES:
                raise FormatError(f"MJCF file {str(p)!r}: more than {_MAX_INCLUDES} <include> "
                                  "elements (a file that includes itself?)")
            target = p.parent / (inc.get("file") or "")
            try:
                sub = ElementTree.parse(target).getroot()
            except (ElementTree.ParseError, OSError, ValueError) as exc:
                raise FormatError(f"MJCF file {str(p)!r}: <include file="
                                  f"{inc.get('file')!r}> cannot be read: {shorten(str(exc))}"
                                  ) from None
            at = list(parent).index(inc)
            parent.remove(inc)
            for k, el in enumerate(sub if sub.tag == "mujoco" else [sub]):
                parent.insert(at + k, el)


def _joint_equalities(p: Path, root: ElementTree.Element) -> dict[str, str]:
    """``{joint1: joint2}`` of the file's joint couplings; ConfigError for another equality."""
    out = {}
    for eq in root.iter("equality"):
        for c in eq:
            if c.tag == "joint" and c.get("joint1"):
                out[c.get("joint1", "")] = c.get("joint2") or "(a constant)"
            elif c.tag is not ElementTree.Comment:
                name = c.get("name") or next((c.get(k) for k in ("body1", "site1", "tendon1")
                                              if c.get(k)), "?")
                raise ConfigError(f"MJCF {p.name}: <equality><{c.tag}>", name,
                                  "only <joint> couplings (locked as mimic joints) can be "
                                  "modelled: a connect or weld closes a kinematic loop, which a "
                                  "tree-structured arm cannot represent; remove it")
    return out


def _check_masses(p: Path, root: ElementTree.Element) -> None:
    """ConfigError naming the body of an ``<inertial mass>`` below 0 or not finite: Pinocchio
    reads a negative mass as 0 without a word (inertias it keeps, and
    :func:`tdcac_arm.checks.check_physical` checks them)."""
    for body in root.iter("body"):
        inertial = body.find("inertial")
        if inertial is None or inertial.get("mass") is None:
            continue
        try:
            mass = float(inertial.get("mass", ""))
        except ValueError:
            mass = math.nan
        if not (math.isfinite(mass) and mass >= 0):
            raise ConfigError(f"MJCF {p.name}: body {body.get('name', '?')} mass",
                              inertial.get("mass"), "a finite number >= 0, kg")


def _fix_limits(model: pin.Model, root: ElementTree.Element) -> None:
    """Joint limits of ``model`` as MuJoCo reads the file: slide ranges in m whatever the
    angle unit, no limits where ``limited="false"``."""
    compiler = root.find("compiler")
    degrees = (compiler.get("angle", "degree") if compiler is not None else "degree") == "degree"
    lower, upper = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    names = list(model.names)
    for joint, attr in _joints(root):
        name = joint.get("name")
        if name not in names:
            continue
        j = names.index(name)
        if model.nqs[j] != 1:  # free and ball joints: limits are not read here
            continue
        i = model.idx_qs[j]
        kind = attr("type") or "hinge"
        if attr("limited") == "false":
            lower[i], upper[i] = -math.inf, math.inf
        elif kind == "slide" and degrees and attr("range"):
            lo, hi = (float(x) for x in (attr("range") or "").split())
            lower[i], upper[i] = lo, hi
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper


def _joints(root: ElementTree.Element) -> list[tuple[ElementTree.Element, Callable[[str], str | None]]]:
    """Every ``<joint>`` of the worldbody with a lookup of its attributes through the
    default classes (the joint's ``class``, else the nearest body ``childclass``, else
    "main"; a class inherits from the classes it is nested in)."""
    chains: dict[str, list[ElementTree.Element]] = {}

    def collect(el: ElementTree.Element, chain: list[ElementTree.Element]) -> None:
        for d in el.findall("default"):
            here = chain + [d]
            chains[d.get("class", "main")] = here
            collect(d, here)

    collect(root, [])
    out: list[tuple[ElementTree.Element, Callable[[str], str | None]]] = []

    def walk(el: ElementTree.Element, childclass: str) -> None:
        for c in el:
            if c.tag == "body":
                walk(c, c.get("childclass", childclass))
            elif c.tag == "joint":
                chain = chains.get(c.get("class", childclass), chains.get("main", []))
                out.append((c, functools.partial(_attribute, c, chain)))

    for wb in root.iter("worldbody"):
        walk(wb, "main")
    return out


def _attribute(joint: ElementTree.Element, chain: list[ElementTree.Element], key: str) -> str | None:
    """``key`` of ``joint``: its own, else from the innermost class of ``chain`` setting it."""
    if joint.get(key) is not None:
        return joint.get(key)
    for d in reversed(chain):
        j = d.find("joint")
        if j is not None and j.get(key) is not None:
            return j.get(key)
    return None
