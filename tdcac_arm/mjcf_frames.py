"""MJCF spatial frames as MuJoCo's compiler reads them, rewritten into what Pinocchio 4.1's
MJCF parser reads correctly (checked against MuJoCo in tests/test_hostile_arms.py).

Pinocchio 4.1 gets two orientation forms wrong and ignores one element:

* ``axisangle`` with an axis that is not of unit length (MuJoCo normalises it);
* ``euler`` under an ``eulerseq`` with upper-case (extrinsic, fixed-axis) rotations;
* ``<frame>`` (MuJoCo 3: a pose applied to the elements inside it);

and it reads a zero ``quat`` as the identity, which MuJoCo refuses.
:func:`normalise_frames` replaces every orientation (``quat``, ``axisangle``, ``euler``,
``xyaxes``, ``zaxis``) by the unit ``quat`` MuJoCo computes, and dissolves every
``<frame>`` into its children's ``pos``/``quat``.
Quaternions are (w, x, y, z).
"""

from __future__ import annotations

import math
from xml.etree import ElementTree

import numpy as np

from .errors import FormatError

__all__ = ["normalise_frames", "quat_mul", "quat_rotate"]

_ORIENTATIONS = ("quat", "axisangle", "euler", "xyaxes", "zaxis")


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q."""
    return quat_mul(quat_mul(q, np.r_[0.0, v]), q * np.array([1, -1, -1, -1]))[1:]


def _numbers(el: ElementTree.Element, key: str, count: int) -> np.ndarray:
    text = el.get(key) or ""
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        values = np.array([])
    if values.shape != (count,) or not np.isfinite(values).all():
        raise FormatError(f"MJCF <{el.tag} name={el.get('name')!r}> {key} = {text!r}: expected "
                          f"{count} finite numbers")
    return values


def _unit(v: np.ndarray, el: ElementTree.Element, key: str) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    if not norm > 1e-12:
        raise FormatError(f"MJCF <{el.tag} name={el.get('name')!r}> {key}: a zero vector")
    return v / norm


def element_quat(el: ElementTree.Element, degrees: bool, seq: str) -> np.ndarray | None:
    """The orientation of ``el`` as MuJoCo computes it (unit quaternion), or None if it has
    none. ``degrees``: the compiler's angle unit; ``seq``: its eulerseq."""
    given = [k for k in _ORIENTATIONS if el.get(k) is not None]
    if len(given) > 1:
        raise FormatError(f"MJCF <{el.tag} name={el.get('name')!r}>: more than one orientation "
                          f"({', '.join(given)}); MuJoCo allows one")
    if not given:
        return None
    key, scale = given[0], math.pi / 180 if degrees else 1.0
    if key == "quat":
        return _unit(_numbers(el, key, 4), el, key)
    if key == "axisangle":
        v = _numbers(el, key, 4)
        axis, half = _unit(v[:3], el, key), 0.5 * v[3] * scale
        return np.r_[math.cos(half), math.sin(half) * axis]
    if key == "euler":
        q = np.array([1.0, 0.0, 0.0, 0.0])
        for angle, ax in zip(_numbers(el, key, 3) * scale, seq):
            rot = np.r_[math.cos(angle / 2), math.sin(angle / 2) * np.eye(3)["xyz".index(ax.lower())]]
            q = quat_mul(q, rot) if ax.islower() else quat_mul(rot, q)  # moving / fixed axes
        return q
    if key == "xyaxes":
        v = _numbers(el, key, 6)
        x = _unit(v[:3], el, key)
        y = _unit(v[3:] - x * float(x @ v[3:]), el, key)
        return _matrix_quat(np.column_stack([x, y, np.cross(x, y)]))
    z = _unit(_numbers(el, key, 3), el, key)  # zaxis: the shortest rotation taking +z to z
    axis = np.cross([0.0, 0.0, 1.0], z)
    s = float(np.linalg.norm(axis))
    if s < 1e-10:
        return np.array([1.0, 0, 0, 0]) if z[2] > 0 else np.array([0.0, 1.0, 0, 0])
    angle = math.atan2(s, float(z[2]))
    return np.r_[math.cos(angle / 2), math.sin(angle / 2) * axis / s]


def _matrix_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of the rotation matrix R."""
    w = math.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2, R[2, 1] - R[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2, R[0, 2] - R[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _set_quat(el: ElementTree.Element, q: np.ndarray) -> None:
    for k in _ORIENTATIONS:
        el.attrib.pop(k, None)
    el.set("quat", " ".join(repr(float(x)) for x in q))


def normalise_frames(root: ElementTree.Element) -> None:
    """Rewrite ``root`` in place: every orientation becomes MuJoCo's unit ``quat``, and
    every ``<frame>`` is replaced by its children with the frame's pose composed into theirs
    (its ``childclass`` passed on to them)."""
    compiler = root.find("compiler")
    degrees = (compiler.get("angle", "degree") if compiler is not None else "degree") == "degree"
    seq = compiler.get("eulerseq", "xyz") if compiler is not None else "xyz"
    if len(seq) != 3 or any(c not in "xyzXYZ" for c in seq):
        raise FormatError(f"MJCF <compiler eulerseq={seq!r}>: three of x, y, z, X, Y, Z")
    for el in root.iter():  # every form, so each is checked as MuJoCo does (a zero quat)
        q = element_quat(el, degrees, seq)
        if q is not None:
            _set_quat(el, q)
    while True:
        found = next(((parent, f) for parent in root.iter() for f in parent if f.tag == "frame"),
                     None)
        if found is None:
            return
        parent, frame = found
        fq = element_quat(frame, degrees, seq)
        fq = np.array([1.0, 0, 0, 0]) if fq is None else fq
        fp = _numbers(frame, "pos", 3) if frame.get("pos") is not None else np.zeros(3)
        at = list(parent).index(frame)
        parent.remove(frame)
        for k, child in enumerate(list(frame)):
            _compose(child, fp, fq, degrees, seq)
            cls = frame.get("childclass")
            if cls is not None:
                key = "childclass" if child.tag in ("body", "frame") else "class"
                child.attrib.setdefault(key, cls)
            parent.insert(at + k, child)


def _compose(el: ElementTree.Element, fp: np.ndarray, fq: np.ndarray, degrees: bool,
             seq: str) -> None:
    """Give ``el`` (an element inside a frame at pos ``fp``, quat ``fq``) its pose in the
    frame's parent."""
    if el.tag in ("joint", "freejoint", "inertial"):
        raise FormatError(f"MJCF <frame> holds a <{el.tag}>: MuJoCo allows only bodies, geoms, "
                          "sites, cameras, lights and frames in a frame")
    if el.get("fromto") is not None:  # a capsule/cylinder/box between two points
        v = _numbers(el, "fromto", 6)
        a, b = fp + quat_rotate(fq, v[:3]), fp + quat_rotate(fq, v[3:])
        el.set("fromto", " ".join(repr(float(x)) for x in np.r_[a, b]))
        return
    pos = _numbers(el, "pos", 3) if el.get("pos") is not None else np.zeros(3)
    q = element_quat(el, degrees, seq)
    el.set("pos", " ".join(repr(float(x)) for x in fp + quat_rotate(fq, pos)))
    _set_quat(el, quat_mul(fq, np.array([1.0, 0, 0, 0]) if q is None else q))
