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
  the plant cannot model: a ConfigError naming them;
* joint limits are read here from ``range``/``limited``/``autolimits`` (Pinocchio 4.1 also
  shifts a range by the joint's ``ref``, though its coordinate is MuJoCo's qpos);
* ``frictionloss``, ``damping``, ``armature`` and ``stiffness`` must be finite and >= 0
  (Pinocchio reads NaN as 0); a joint spring (``stiffness`` > 0) is reported so the loader
  can refuse it unless the joint is locked (the plant has no springs);
* a tendon with stiffness, damping, friction or limits acts on the joints and is refused;
  one without (it only routes an actuator, and actuators are not read) is noted;
* ``euler``/``axisangle`` and ``<frame>`` are rewritten by :mod:`tdcac_arm.mjcf_frames`,
  ``<compiler inertiafromgeom>`` is applied, ``boundmass``/``boundinertia``/
  ``settotalmass`` are refused (not applied), and ``<option gravity>`` (or
  ``<flag gravity="disable"/>``) sets the model's gravity.

Default classes (``<default class>``, ``class``, ``childclass``) and ``<include file>`` are
resolved for the attributes read here. Finding and locking joints is
:mod:`tdcac_arm.robot_loading`'s job.
"""

from __future__ import annotations

import functools
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, TypeVar
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ._xml import missing_reason, read_xml
from .errors import ConfigError, FormatError, shorten
from .mjcf_classes import Lookup, attribute, default_chains, joints_of
from .mjcf_frames import normalise_frames

__all__ = ["MjcfModel", "read_mjcf", "MJCF_SUFFIXES"]

MJCF_SUFFIXES = (".xml", ".mjcf")
_MAX_INCLUDES = 100  # nesting and count of <include>: a file including itself would never end
_T = TypeVar("_T")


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
        springs: ``{joint: stiffness}`` of the joints with a spring (N*m/rad or N/m).
        notes: what was read differently or left out (for ``Robot.source["notes"]``).
        refs: ``{joint: ref}`` of the hinge and slide joints with a non-zero ``ref`` (rad or
            m): MuJoCo's initial configuration qpos0, the default home.
    """

    model: pin.Model
    visual: Callable[[pin.Model], pin.GeometryModel]
    friction: dict
    followers: dict[str, str]
    springs: dict[str, float]
    notes: tuple[str, ...] = ()
    refs: dict[str, float] = field(default_factory=dict)


def read_mjcf(path: str | Path) -> MjcfModel:
    """Parse the MJCF file ``path``; FormatError if it is missing or cannot be parsed,
    ConfigError for what the plant cannot model (module docstring)."""
    from .robot_models import _capture_stderr, _parser_message

    p = Path(path)
    reason = missing_reason(p)
    if reason is not None:
        raise FormatError(f"MJCF file {str(p)!r} {reason}: give a MuJoCo .xml file")
    root = _expanded(p)
    if root.tag != "mujoco":
        raise FormatError(f"MJCF file {str(p)!r} is not MJCF: its root element is <{root.tag}>, "
                          "not <mujoco>")
    normalise_frames(root)
    _check_bodies(p, root)
    followers = _joint_equalities(p, root)
    _check_masses(p, root)
    _inertia_source(p, root)
    joints = joints_of(root)
    springs = _check_joint_values(p, joints)
    notes = _check_tendons(p, root)
    limits = _limits(p, root, joints)
    gravity = _gravity(p, root)
    _absolute_dirs(root, p.parent.resolve())
    text = ElementTree.tostring(root, encoding="unicode")
    with _capture_stderr() as captured:
        try:
            model = _with_file(text, pin.buildModelFromMJCF)
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with C++ text
            error: Exception | None = exc
        else:
            error = None
    if error is not None:
        raise FormatError(f"MJCF file {str(p)!r} could not be parsed: "
                          f"{_parser_message(captured) or shorten(' '.join(str(error).split()))}"
                          ) from None
    _set_limits(model, limits)
    model.gravity = pin.Motion(gravity, np.zeros(3))
    friction = {"coulomb": np.array(model.friction).tolist(),
                "viscous": np.array(model.damping).tolist()}
    model.friction = np.zeros(model.nv)
    model.damping = np.zeros(model.nv)
    model.lowerDryFrictionLimit = np.zeros(model.nv)
    model.upperDryFrictionLimit = np.zeros(model.nv)

    def visual(m: pin.Model) -> pin.GeometryModel:
        return _with_file(text, lambda f: pin.buildGeomFromMJCF(m, f, pin.GeometryType.VISUAL))

    return MjcfModel(model, visual, friction, followers, springs, notes, _refs(root, joints))


def _refs(root: ElementTree.Element, joints: list[tuple[ElementTree.Element, Lookup]]
          ) -> dict[str, float]:
    """``{joint: ref}`` (rad or m) of the named hinge and slide joints with ``ref`` != 0."""
    degrees = _compiler(root, "angle", "degree") == "degree"
    out = {}
    for joint, attr in joints:
        kind, name, ref = attr("type") or "hinge", joint.get("name"), _float(attr("ref") or "0")
        if kind in ("hinge", "slide") and name is not None and math.isfinite(ref) and ref != 0:
            out[name] = ref * (math.pi / 180 if kind == "hinge" and degrees else 1.0)
    return out


def _with_file(text: str, parse: Callable[[str], _T]) -> _T:
    """``parse(file)`` on a temporary file holding ``text`` (the rewritten MJCF: Pinocchio
    reads only files), removed afterwards."""
    fd, name = tempfile.mkstemp(suffix=".xml", prefix="tdcac_mjcf_")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return parse(name)
    finally:
        os.unlink(name)


def _absolute_dirs(root: ElementTree.Element, folder: Path) -> None:
    """Make the compiler's asset folders absolute (relative to the MJCF file's ``folder``,
    the model folder by default), so the rewritten file finds the meshes from elsewhere."""
    compilers = root.findall("compiler")
    if not compilers:
        compilers = [ElementTree.Element("compiler")]
        root.insert(0, compilers[0])
    for c in compilers:
        for key in ("meshdir", "texturedir", "assetdir"):
            if c.get(key) is not None:
                c.set(key, str(folder / (c.get(key) or "")))
        if c.get("meshdir") is None and c.get("assetdir") is None:
            c.set("meshdir", str(folder))
        if c.get("texturedir") is None and c.get("assetdir") is None:
            c.set("texturedir", str(folder))


def _expanded(p: Path) -> ElementTree.Element:
    """The XML tree of ``p`` with every ``<include file>`` replaced by the included file's
    children (paths relative to the including file, as MuJoCo reads them)."""
    root = read_xml(p, "MJCF file")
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
                sub = read_xml(target, "included file")
            except FormatError as exc:
                raise FormatError(f"MJCF file {str(p)!r}: <include file="
                                  f"{inc.get('file')!r}> cannot be read: {exc}") from None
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


def _check_bodies(p: Path, root: ElementTree.Element) -> None:
    """FormatError for a file without bodies, ConfigError for a free joint below the root
    (Pinocchio's own errors for both are C++ stack text)."""
    if not any(wb.find("body") is not None for wb in root.iter("worldbody")):
        raise FormatError(f"MJCF file {str(p)!r} has no <body> in its <worldbody>: nothing to "
                          "model")
    for wb in root.iter("worldbody"):
        for top in wb.findall("body"):
            for body in top.iter("body"):
                free = [j for j in body if j.tag == "freejoint"
                        or (j.tag == "joint" and j.get("type") == "free")]
                if free and body is not top:
                    where = (f"joint {free[0].get('name')}" if free[0].get("name")
                             else f"body {body.get('name', '?')} joint")
                    raise ConfigError(where, "free",
                                      "only revolute, continuous, prismatic and fixed joints "
                                      "are supported; this is a free joint inside the chain, "
                                      "which a fixed-base arm cannot represent; remove it")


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


def _inertia_source(p: Path, root: ElementTree.Element) -> None:
    """Apply ``<compiler inertiafromgeom>`` (Pinocchio reads the "auto" rule only: a body's
    ``<inertial>`` if it has one, else its geoms); ConfigError for the compiler's mass
    rescaling and bounds, which are not applied."""
    for c in root.iter("compiler"):
        for key, off in (("boundmass", 0.0), ("boundinertia", 0.0), ("settotalmass", -1.0)):
            if c.get(key) is not None and _float(c.get(key)) != off:
                raise ConfigError(f"MJCF {p.name}: <compiler {key}>", c.get(key),
                                  "not supported: MuJoCo would change the file's masses or "
                                  "inertias; write the masses you mean into the <inertial> "
                                  "elements and remove it")
        mode = c.get("inertiafromgeom", "auto")
        for body in root.iter("body"):
            inertial, geoms = body.find("inertial"), body.find("geom") is not None
            if mode == "true" and inertial is not None and geoms:
                body.remove(inertial)  # its geoms define the inertia (MuJoCo keeps it without)
            elif mode == "false" and inertial is None and geoms:
                body.insert(0, ElementTree.Element("inertial", pos="0 0 0", mass="0",
                                                   diaginertia="0 0 0"))  # geoms give none
        c.set("inertiafromgeom", "auto")  # applied: Pinocchio's "true" drops every inertial


def _float(text: str | None) -> float:
    try:
        return float(text or "")
    except ValueError:
        return math.nan


_JOINT_VALUES = (("frictionloss", "N*m or N"), ("damping", "N*m*s/rad or N*s/m"),
                 ("armature", "kg*m^2 or kg"), ("stiffness", "N*m/rad or N/m"))


def _check_joint_values(p: Path, joints: list[tuple[ElementTree.Element, Lookup]]
                        ) -> dict[str, float]:
    """ConfigError for a joint friction, damping, armature or stiffness that is not a finite
    number >= 0; returns ``{joint: stiffness}`` of the joints with a spring."""
    springs = {}
    for joint, attr in joints:
        name = joint.get("name", "?")
        for key, unit in _JOINT_VALUES:
            text = attr(key)
            if text is None:
                continue
            value = _float(text)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"MJCF {p.name}: joint {name} {key}", text,
                                  f"a finite number >= 0, {unit}")
            if key == "stiffness" and value > 0:
                springs[name] = value
    return springs


def _check_tendons(p: Path, root: ElementTree.Element) -> tuple[str, ...]:
    """ConfigError for a tendon that acts on its joints (stiffness, damping, friction or
    limits); a note for each one that does not."""
    chains = default_chains(root)
    autolimits = _compiler(root, "autolimits", "true") == "true"
    notes = []
    for group in root.iter("tendon"):
        for t in group:
            if t.tag not in ("fixed", "spatial"):
                continue
            attr = functools.partial(attribute, t, chains.get(t.get("class", "main"), []),
                                     tag="tendon")
            name = t.get("name", "?")
            for key in ("stiffness", "damping", "frictionloss"):
                if _float(attr(key) or "0") != 0:
                    raise ConfigError(f"MJCF {p.name}: tendon {name} {key}", attr(key),
                                      "0 or absent: a tendon's spring, damping or friction "
                                      "couples joints, which the plant cannot model; remove it")
            limited = attr("limited") or "auto"
            if limited == "true" or (limited == "auto" and autolimits and attr("range")):
                raise ConfigError(f"MJCF {p.name}: tendon {name} range", attr("range"),
                                  "no limits: a tendon's limit couples joints, which the plant "
                                  "cannot model; remove it")
            notes.append(f"tendon {name} ignored (it has no stiffness, damping, friction or "
                         "limits: it only routes an actuator, and actuators are not read)")
    return tuple(notes)


def _compiler(root: ElementTree.Element, key: str, default: str) -> str:
    """``<compiler key>`` (the last one setting it wins), or ``default``."""
    out = default
    for c in root.iter("compiler"):
        out = c.get(key, out)
    return out


def _gravity(p: Path, root: ElementTree.Element) -> np.ndarray:
    """Gravity as MuJoCo applies it, m/s^2: ``<option gravity>`` (default 0 0 -9.81), zero
    under ``<option><flag gravity="disable"/>``."""
    g = np.array([0.0, 0.0, -9.81])
    for opt in root.iter("option"):
        if opt.get("gravity") is not None:
            try:
                g = np.array([float(x) for x in (opt.get("gravity") or "").split()])
            except ValueError:
                g = np.array([])
            if g.shape != (3,) or not np.isfinite(g).all():
                raise ConfigError(f"MJCF {p.name}: <option gravity>", opt.get("gravity"),
                                  "3 finite numbers, m/s^2")
        flag = opt.find("flag")
        if flag is not None and flag.get("gravity") == "disable":
            return np.zeros(3)
    return g


def _limits(p: Path, root: ElementTree.Element, joints: list[tuple[ElementTree.Element, Lookup]]
            ) -> dict[str, tuple[float, float]]:
    """``{joint: (lower, upper)}`` of every named hinge and slide joint as MuJoCo reads them
    (rad or m; -inf/+inf without limits): ``limited`` true, false or "auto" (limited when a
    ``range`` is given, under ``autolimits="true"``, MuJoCo's default), hinge ranges in the
    compiler's angle unit, slide ranges in m."""
    degrees = _compiler(root, "angle", "degree") == "degree"
    autolimits = _compiler(root, "autolimits", "true") == "true"
    out = {}
    for joint, attr in joints:
        kind, name = attr("type") or "hinge", joint.get("name")
        if kind not in ("hinge", "slide") or name is None:
            continue
        limited, text = attr("limited") or "auto", attr("range")
        if limited == "auto" and text is not None and not autolimits:
            raise FormatError(f"MJCF file {p.name!r}: joint {name} has a range but no "
                              "'limited' under autolimits=\"false\" (MuJoCo refuses it too): "
                              "write limited=\"true\" or \"false\"")
        if limited == "false" or (limited == "auto" and text is None):
            out[name] = (-math.inf, math.inf)
            continue
        values = [_float(x) for x in (text or "0 0").split()]
        if len(values) != 2 or not all(math.isfinite(v) for v in values):
            raise ConfigError(f"MJCF {p.name}: joint {name} range", text, "two finite numbers")
        scale = math.pi / 180 if kind == "hinge" and degrees else 1.0
        out[name] = (values[0] * scale, values[1] * scale)
    return out


def _set_limits(model: pin.Model, limits: dict[str, tuple[float, float]]) -> None:
    """Write ``limits`` into the one-coordinate joints of ``model`` (rad or m)."""
    lower, upper = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    names = list(model.names)
    for name, (lo, hi) in limits.items():
        if name in names and model.nqs[names.index(name)] == 1:  # composite joints: not here
            lower[model.idx_qs[names.index(name)]] = lo
            upper[model.idx_qs[names.index(name)]] = hi
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
