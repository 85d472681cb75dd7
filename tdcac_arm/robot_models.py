"""Robot files -> Pinocchio models: URDF, MJCF and example-robot-data, as fixed-base arms.

Owns parsing a robot description (errors of the parsers captured into one FormatError),
what the framework does to every model it loads, and the lazily built visual geometry:

* a **floating root** (a free-flyer joint on the world: example-robot-data's ``so100``, a
  URDF ``floating`` joint, an MJCF ``<freejoint>``) is fixed to the world at the identity
  placement (it is locked); ``floating_base = true`` asks to keep it and is refused, since
  floating bases are out of scope;
* **mimic joints** (URDF ``<mimic>``, MJCF ``<equality><joint>``) are locked at their home
  value: the plant's forward dynamics (Pinocchio's ABA) does not support Pinocchio's mimic
  joints, and an independent joint would be silently wrong. Each is named in a warning and in
  ``source["notes"]``;
* ``locked_joints`` are frozen at ``home`` (model reduction).

``home`` holds one value per joint coordinate of the model with its floating root fixed
(rad or m; a continuous joint's is its angle); its Pinocchio configuration is
``pin.integrate(model, neutral, home)`` (for revolute and prismatic joints, home itself).
Names, resolution and the robot TOML are :mod:`tdcac_arm.robot_loading`'s job; MJCF
specifics :mod:`tdcac_arm.mjcf`'s.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np
import pinocchio as pin

from ._xml import MAX_XML_BYTES, missing_reason, read_xml
from .checks import MAX_MODEL_JOINTS, coordinate_limits
from .errors import ConfigError, FormatError, UnknownNameError, shorten
from .robot_loading import _HOME, _LOCKED, example_robot_data_names
from .schema import check_field

__all__ = ["VisualSource", "LoadedModel", "load_urdf", "load_mjcf", "load_example_robot_data",
           "floating_roots"]

_FLOATING = ("floating bases are out of scope: tdcac_arm models fixed-base arms; leave "
             "floating_base out (or false) to fix the root to the world")


@dataclass(frozen=True)
class VisualSource:
    """The visual geometry of a loaded model, built on request (meshes load on first use).

    Attributes:
        build: makes the visual GeometryModel of ``full_model``.
        full_model: the model as parsed, before any joint was locked or its root fixed.
        locked_joints: joints of ``full_model`` frozen at ``q_ref`` in the reduced model
            (the fixed floating root and the locked mimic joints included).
        q_ref: Pinocchio configuration of ``full_model`` the locked joints are frozen at.
    """

    build: Callable[[pin.Model], pin.GeometryModel]
    full_model: pin.Model
    locked_joints: tuple[str, ...]
    q_ref: np.ndarray

    def geometry(self) -> pin.GeometryModel:
        """Visual geometry matching the reduced model (joint placements in m)."""
        geom = self.build(self.full_model)
        if self.locked_joints:
            ids = [list(self.full_model.names).index(j) for j in self.locked_joints]
            _, geom = _reduce(self.full_model, ids, self.q_ref, geom)
        return geom


@dataclass(frozen=True)
class LoadedModel:
    """A model ready for a Robot: joints locked, home, visuals, provenance.

    Attributes:
        model: the (reduced) model; a copy the caller may change.
        home: joint coordinates of ``model``, one per velocity coordinate, rad or m
            (read-only).
        visual: how to build its visual geometry.
        source: where it came from (``{"urdf": path}``, ``{"mjcf": path}`` or
            ``{"example_robot_data": name}``), plus ``"notes"`` on what the loader changed.
        friction: a Friction table the file defines (MJCF frictionloss/damping), or None.
    """

    model: pin.Model
    home: np.ndarray
    visual: VisualSource
    source: dict
    friction: dict | None = None


# ------------------------------------------------------------------------------ parsers
def load_urdf(path: str | Path, package_dirs: Sequence[str | Path] = (),
              locked_joints: Sequence[str] = (), home: Any = None,
              floating_base: Any = False) -> LoadedModel:
    """Parse a URDF and lock ``locked_joints`` at ``home`` (see the module docstring).

    ``package_dirs`` (default: the URDF's folder) are searched for ``package://`` meshes.
    """
    _check_floating_option(floating_base)
    if str(path) == "":
        raise FormatError("URDF file path is empty: give a .urdf file")
    p = Path(path)
    reason = missing_reason(p)
    if reason is not None:
        raise FormatError(f"URDF file {str(p)!r} {reason}"
                          + (": give a .urdf file" if reason == "is a directory" else ""))
    followers = _check_urdf_tree(p)
    with _capture_stderr() as captured:
        try:
            model = pin.buildModelFromUrdf(str(p))
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError with C++ text
            error: Exception | None = exc
        else:
            error = None
    parser = _parser_message(captured)
    if error is not None:
        raise FormatError(f"URDF file {str(p)!r} could not be parsed: "
                          f"{parser or shorten(str(error))}") from None
    if parser:  # urdfdom reports some errors (a mass "abc") and goes on without the element
        raise FormatError(f"URDF file {str(p)!r} is invalid: {parser}")
    dirs = [str(d) for d in package_dirs] or [str(p.parent)]

    def visual(m: pin.Model) -> pin.GeometryModel:
        return pin.buildGeomFromUrdf(m, str(p), pin.GeometryType.VISUAL, package_dirs=dirs)

    return _prepare(model, visual, locked_joints, home, {"urdf": str(p.resolve())}, followers)


def load_mjcf(path: str | Path, locked_joints: Sequence[str] = (), home: Any = None,
              floating_base: Any = False) -> LoadedModel:
    """Parse a MuJoCo MJCF file (:func:`tdcac_arm.mjcf.read_mjcf`: joint frictionloss and
    damping become ``friction``, armature the model's) and prepare it as :func:`load_urdf`."""
    from .mjcf import read_mjcf

    _check_floating_option(floating_base)
    m = read_mjcf(path)
    notes = list(m.notes)
    if home is None and m.refs:  # MuJoCo starts at qpos0 = ref, not at 0
        home = _ref_home(m.model, m.refs)
        notes.append("default home: the joints' ref (MuJoCo's initial configuration qpos0), "
                     "clipped into the limits")
        loaded = _prepare(m.model, m.visual, locked_joints, home,
                          {"mjcf": str(Path(path).resolve())}, m.followers, home_given=False)
    else:
        loaded = _prepare(m.model, m.visual, locked_joints, home,
                          {"mjcf": str(Path(path).resolve())}, m.followers)
    full, red = m.model, loaded.model
    springs = [jn for jn in m.springs if jn in list(red.names)]
    if springs:  # a locked joint's spring does nothing
        raise ConfigError(f"MJCF {Path(path).name}: joint {springs[0]} stiffness",
                          m.springs[springs[0]], "0 or absent: a joint spring is not modelled "
                          "(the plant has none); remove it, or lock the joint (locked_joints)")
    keep = [full.idx_vs[full.getJointId(red.names[j])] + k for j in range(1, red.njoints)
            for k in range(red.nvs[j])]
    table = {k: [v[i] for i in keep] for k, v in m.friction.items()}
    source = loaded.source
    if notes:
        source = {**source, "notes": [*source.get("notes", []), *notes]}
    return LoadedModel(loaded.model, loaded.home, loaded.visual, source, table)


def load_example_robot_data(name: str, locked_joints: Sequence[str] = (),
                            home: Any = None, floating_base: Any = False) -> LoadedModel:
    """Load an example-robot-data robot and prepare it as :func:`load_urdf`."""
    _check_floating_option(floating_base)
    names = example_robot_data_names()
    if name not in names:
        raise UnknownNameError("example-robot-data robot", name, names)
    wrapper = _erd_load(name)
    vis = wrapper.visual_model
    urdf = getattr(wrapper, "urdf", None)
    followers = _check_urdf_tree(Path(urdf)) if urdf and Path(urdf).is_file() else {}
    return _prepare(wrapper.model, lambda m: vis, locked_joints, home,
                    {"example_robot_data": name}, followers)


@functools.lru_cache(maxsize=16)
def _erd_load(name: str) -> Any:
    """example_robot_data.load, once per process (it parses the URDF and loads every mesh;
    _prepare copies the model, and geometry models are only read)."""
    import example_robot_data as erd

    with _capture_stderr():  # some of its URDFs make urdfdom print warnings
        return erd.load(name)


@contextlib.contextmanager
def _capture_stderr() -> Iterator[list[str]]:
    """Redirect file descriptor 2 (where urdfdom, C++, prints) to a temporary file; the
    list yielded holds its text after the block."""
    out: list[str] = []
    try:
        sys.stderr.flush()
    except (AttributeError, ValueError, OSError):  # pragma: no cover
        pass
    with tempfile.TemporaryFile() as tmp:
        try:
            saved = os.dup(2)
        except OSError:  # pragma: no cover - no fd 2 at all
            yield out
            return
        try:
            os.dup2(tmp.fileno(), 2)
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read(1 << 20).decode("utf-8", "replace"))


def _parser_message(captured: list[str]) -> str:
    """The first error line urdfdom printed, trimmed ("" if it printed no error)."""
    for line in "".join(captured).splitlines():
        text = line.strip()
        if text.lower().startswith("error:"):
            return shorten(" ".join(text[len("error:"):].split()))
    return ""


def _check_urdf_tree(p: Path) -> dict[str, str]:
    """What urdfdom/pinocchio accept silently or report confusingly: a kinematic loop, an
    axis of zero length. Returns ``{joint: joint it mimics}`` of the mimic joints (pinocchio
    would treat each as an independent joint)."""
    try:
        root = read_xml(p, "URDF file")
    except FormatError:
        if p.stat().st_size > MAX_XML_BYTES:
            raise
        return {}  # not XML: the URDF parser reports it, with its own words
    parents: dict[str, str] = {}
    followers: dict[str, str] = {}
    for joint in root.iter("joint"):
        name = joint.get("name", "?")
        child = joint.find("child")
        link = child.get("link") if child is not None else None
        if link is not None:
            if link in parents:
                raise FormatError(f"URDF file {str(p)!r} is not a tree: link {link!r} has two "
                                  f"parent joints ({parents[link]!r} and {name!r}); a "
                                  "kinematic loop cannot be modelled")
            parents[link] = name
        axis = joint.find("axis")
        if axis is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
            try:
                xyz = [float(x) for x in (axis.get("xyz") or "1 0 0").split()]
            except ValueError:
                xyz = []  # the URDF parser reports it
            if len(xyz) == 3 and all(math.isfinite(x) for x in xyz) and not any(xyz):
                raise ConfigError(f"joint {name!r} axis", axis.get("xyz"),
                                  "a direction of non-zero length, e.g. \"0 0 1\"")
        mimic = joint.find("mimic")
        if mimic is not None and joint.get("type") != "fixed":
            followers[name] = mimic.get("joint") or ""
    names = {j.get("name") for j in root.iter("joint")}
    for name, leader in followers.items():  # urdfdom accepts both
        if leader not in names or leader == name:
            raise ConfigError(f"joint {name} mimic joint", leader,
                              "the name of another joint of the file (the joint it follows)")
    return followers


# ------------------------------------------------------------------------- preparation
def floating_roots(model: pin.Model) -> list[int]:
    """Ids of the free-flyer joints attached to the world (a floating root)."""
    return [j for j in range(1, model.njoints) if model.parents[j] == 0
            and model.joints[j].shortname() == "JointModelFreeFlyer"]


def _check_floating_option(floating_base: Any) -> None:
    if not isinstance(floating_base, (bool, np.bool_)):
        raise ConfigError("floating_base", floating_base, "true or false")
    if floating_base:
        raise ConfigError("floating_base", True, _FLOATING)


def _ref_home(model: pin.Model, refs: dict[str, float]) -> list[float]:
    """Home (one value per coordinate of the joints besides the floating roots) at the
    joints' ``refs`` (rad or m), 0 elsewhere, clipped into the limits."""
    roots = floating_roots(model)
    lower, upper = coordinate_limits(model)
    out = []
    for j in range(1, model.njoints):
        if j in roots:
            continue
        for k in range(model.nvs[j]):
            iv = model.idx_vs[j] + k
            value = refs.get(model.names[j], 0.0) if model.nvs[j] == 1 else 0.0
            out.append(float(np.clip(value, lower[iv], upper[iv])))
    return out


def _prepare(model: pin.Model, visual: Callable[[pin.Model], pin.GeometryModel],
             locked_joints: Sequence[str], home: Any, source: dict,
             followers: dict[str, str] | None = None, home_given: bool = True) -> LoadedModel:
    """Fix the floating roots, lock the mimic joints and ``locked_joints`` (module docstring).
    ``home_given``: False for a default home the loader made (not checked on locked joints)."""
    if home is not None:  # also reached from the Python API (Robot.from_urdf(home=...))
        check_field(_HOME, home, "home")
    check_field(_LOCKED, list(locked_joints) if isinstance(locked_joints, tuple) else locked_joints,
                "locked_joints")
    names = list(model.names)
    roots = floating_roots(model)
    kept = [j for j in range(1, model.njoints) if j not in roots]
    if not kept:
        raise ConfigError("joints", [names[j] for j in roots], "the model has no joint besides "
                          "its floating root: it is a free body, not an arm" if roots else
                          "the model has no joint (only fixed ones): nothing can move")
    if model.nv > MAX_MODEL_JOINTS:  # before Pinocchio allocates any Data (nv^3 tensors)
        raise ConfigError("joints", f"<{model.nv} joint coordinates>",
                          f"at most {MAX_MODEL_JOINTS} in the file: Pinocchio's Data holds "
                          "nv^3 second-derivative tensors (1000 joints: ~40 GB per Data); "
                          "an arm has fewer than 20")
    coords = [iv for j in kept for iv in range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])]
    v = np.zeros(model.nv)
    if home is not None:
        h = np.asarray(home, float)
        if h.shape != (len(coords),):
            raise ConfigError("home", home, f"expected {len(coords)} values, one per joint "
                              "coordinate of the full model (before locking), rad or m")
        v[coords] = h
    q_ref = pin.integrate(model, pin.neutral(model), v)
    ids: list[int] = []
    kept_names = [names[j] for j in kept]
    for jn in locked_joints:
        if jn not in kept_names:
            raise UnknownNameError("joint", jn, kept_names)
        if names.index(jn) in ids:
            raise ConfigError("locked_joints", list(locked_joints),
                              f"each joint at most once; {jn!r} is given twice")
        ids.append(names.index(jn))
    notes = []
    mimic = [jn for jn in (followers or {}) if jn in kept_names and names.index(jn) not in ids]
    for jn in mimic:
        j = names.index(jn)
        ids.append(j)
        value = ", ".join(f"{x:.6g}" for x in v[model.idx_vs[j]:model.idx_vs[j] + model.nvs[j]])
        notes.append(f"joint {jn} mimics {(followers or {})[jn]}: locked at its home value "
                     f"{value} (the plant's forward dynamics cannot couple joints; lock the "
                     "joint it mimics too, or give its home, to choose the pose)")
    lower, upper = coordinate_limits(model)
    # a locked joint is frozen at the home it was given (Robot checks the moving joints')
    for j in ids if home is not None and home_given else ():
        for iv in range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j]):
            if not lower[iv] <= v[iv] <= upper[iv]:
                raise ConfigError(f"home on locked joint {names[j]}", float(v[iv]),
                                  f"a value inside the joint limits [{lower[iv]:.6g}, "
                                  f"{upper[iv]:.6g}] (it is frozen there)")
    if len(ids) >= len(kept):
        raise ConfigError("locked_joints", list(locked_joints), "at least one joint must stay "
                          f"unlocked (the model has {len(kept)}"
                          + (f", {len(mimic)} of them mimic joints locked" if mimic else "") + ")")
    if mimic:
        warnings.warn(f"robot joint{'s' if len(mimic) > 1 else ''} {', '.join(mimic)}: mimic "
                      f"joint{'s' if len(mimic) > 1 else ''} locked at home "
                      "(see Robot.source['notes'])", stacklevel=4)
    for j in roots:
        notes.append(f"floating root joint {names[j]} fixed to the world at the identity "
                     "placement (floating bases are out of scope)")
    locked = ids + roots
    if locked:
        reduced, _ = _reduce(model, locked, q_ref)
    else:
        reduced = model.copy()
    moving = [iv for j in kept if j not in ids
              for iv in range(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])]
    q_home = v[moving]
    q_home.setflags(write=False)
    src = {**source, "notes": notes} if notes else source
    return LoadedModel(reduced, q_home,
                       VisualSource(visual, model, tuple(names[j] for j in locked), q_ref), src)


def _reduce(model: pin.Model, ids: list[int], q_ref: np.ndarray,
            geom: pin.GeometryModel | None = None) -> tuple[pin.Model, pin.GeometryModel | None]:
    """``pin.buildReducedModel`` (joints ``ids`` locked at configuration ``q_ref``), also for
    a model where two frames share a name (example-robot-data's so100 has a link and a joint
    "gripper"), which Pinocchio 4.1 refuses ("Several frames match"): every such frame but
    the joint's (or the first) is renamed for the call."""
    work = model.copy()
    names = [f.name for f in work.frames]
    keep = {f.name: k for k, f in reversed(list(enumerate(work.frames)))}  # first of a name
    keep.update({f.name: k for k, f in enumerate(work.frames) if f.type == pin.FrameType.JOINT})
    renamed = {}
    for k, f in enumerate(work.frames):
        if names.count(f.name) > 1 and keep[f.name] != k:
            renamed[f"{f.name}\x00{k}"] = f.name
            f.name = f"{f.name}\x00{k}"
            work.frames[k] = f
    if geom is None:
        reduced, out = pin.buildReducedModel(work, ids, q_ref), None
    else:
        reduced, out = pin.buildReducedModel(work, geom, ids, q_ref)
    for k, f in enumerate(reduced.frames):
        if f.name in renamed:
            f.name = renamed[f.name]
            reduced.frames[k] = f
    return reduced, out
