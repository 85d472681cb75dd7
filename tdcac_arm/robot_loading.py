"""Finding and reading robot descriptions: names, robot TOML files, URDF and example-robot-data.

Owns everything between a robot name (or file) and a Pinocchio model: which names exist,
what a name resolves to, the robot TOML schema, URDF parsing, example-robot-data loading,
locking joints (model reduction) and the lazily built visual geometry. Turning parameter
tables into Friction / Actuator / Encoder objects is :meth:`tdcac_arm.robot.Robot.with_params`'s
job; a :class:`RobotFile` only carries the tables. The robot TOML schema
(:data:`ROBOT_FILE_SCHEMA`) and the friction, sensor and actuator tables it shares with
scenario files live here.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Literal, Sequence
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ._data import bundled_names, data_dir
from .errors import ConfigError, FormatError, UnknownNameError, shorten
from .io import load_toml
from .schema import (INTEGER, JOINTS, NUMBERS, STRING, STRINGS, TABLE, Field, Schema,
                     check_field, file_integers, validate)

__all__ = ["bundled_robot_names", "example_robot_data_names", "RobotSource", "resolve_robot",
           "RobotFile", "read_robot_file", "VisualSource", "LoadedModel", "load_urdf",
           "load_example_robot_data", "ROBOT_FILE_SCHEMA", "FRICTION_SCHEMA", "SENSOR_SCHEMA",
           "ACTUATOR_SCHEMA", "MAX_SENSOR_DELAY"]

# A delay line holds `delay` readings: beyond 1e5 samples (100 s at 1 kHz) it is no sensor,
# and 1e10 would allocate 80 GB before the first sample.
MAX_SENSOR_DELAY = 100_000
_FORCE = "N*m or N"


def _level(name: str, doc: str, unit: str = _FORCE, **kw: Any) -> Field:
    return Field(name, JOINTS, doc, unit, lo=0.0, **kw)


FRICTION_SCHEMA = Schema("friction", (
    _level("coulomb", "Coulomb level F_c for qdot > 0"),
    _level("coulomb_negative", "Coulomb level (magnitude) for qdot < 0; default: coulomb"),
    _level("static", "breakaway level F_s >= both Coulomb levels; default: their maximum"),
    _level("viscous", "viscous coefficient b", "N*m*s/rad or N*s/m"),
    _level("stribeck_velocity", "Stribeck velocity v_s > 0; 0 (or absent): no Stribeck curve, "
           "F_s only at rest", "rad/s or m/s"),
    Field("stribeck_exponent", JOINTS, "Stribeck exponent delta (2: Gaussian)", lo=0.0,
          lo_open=True, default=2.0),
))
SENSOR_SCHEMA = Schema("sensor", (
    _level("resolution", "encoder quantisation step (0: not quantised)", "rad or m", default=0.0),
    Field("counts_per_rev", JOINTS, "encoder counts per revolution, instead of resolution "
          "(revolute joints only: give a prismatic joint's resolution in m)", "1/rev", lo=1.0,
          hi=1e15),
    _level("noise_std", "standard deviation of Gaussian noise added before quantising",
           "rad or m", default=0.0),
    Field("delay", INTEGER, "measurement delay in whole controller samples; below the run's "
          "number of samples", "samples", default=0, lo=0, hi=MAX_SENSOR_DELAY),
))
ACTUATOR_SCHEMA = Schema("actuator", (
    Field("type", STRING, "drive; a table of another type than the robot's starts afresh",
          choices=("torque", "dc_motor")),
    Field("limit", JOINTS, "[torque] effort limit |tau| <= limit; default: the URDF effort "
          "limits (a URDF effort of 0 means \"not given\" by URDF convention: unlimited)",
          _FORCE, lo=0.0, lo_open=True, allow_inf=True),
    Field("unit", STRING, "[torque] command unit shown in reports", default="N*m"),
    Field("torque_constant", JOINTS, "[dc_motor] K_T (required)", "N*m/A or N/A", lo=0.0,
          lo_open=True),
    Field("resistance", JOINTS, "[dc_motor] winding resistance R (required)", "ohm", lo=0.0,
          lo_open=True),
    Field("back_emf", JOINTS, "[dc_motor] back-EMF constant K_E (required)", "V*s/rad or V*s/m",
          lo=0.0),
    Field("gear_ratio", JOINTS, "[dc_motor] motor turns per joint turn N", default=1.0, lo=0.0,
          lo_open=True),
    Field("voltage_limit", JOINTS, "[dc_motor] |u| <= voltage_limit", "V", default=float("inf"),
          lo=0.0, lo_open=True, allow_inf=True),
))
_FILE_FRICTION = Schema("friction", FRICTION_SCHEMA.fields + (
    Field("source", STRING, "where the numbers come from (documentation only)",
          allow_empty=True),))
_LOCKED = Field("locked_joints", STRINGS, "joints frozen at home (model reduction)", default=[])
_HOME = Field("home", NUMBERS, "initial configuration of the full model (before locking); "
              "default: neutral", "rad or m")
ROBOT_FILE_SCHEMA = Schema("robot", (
    Field("name", STRING, "display name; default: the file name"),
    Field("description", STRING, "free text, not used", allow_empty=True),
    Field("source", STRING, "where the model comes from (documentation only)", allow_empty=True),
    Field("urdf", STRING, "URDF path, relative to this file"),
    Field("example_robot_data", STRING, "example-robot-data robot name (instead of urdf)"),
    Field("package_dirs", STRINGS, "mesh folders for package:// URIs, relative to this file; "
          "default: the URDF's folder"),
    _LOCKED,
    _HOME,
    Field("armature", JOINTS, "reflected rotor inertia added to the joint inertia",
          "kg*m^2 or kg", lo=0.0),
    Field("actuator", TABLE, "drive (default: torque drive at the URDF effort limits)",
          table=ACTUATOR_SCHEMA),
    Field("friction", TABLE, "exact dry + viscous friction (default: none)",
          table=_FILE_FRICTION),
    Field("sensor", TABLE, "position encoder (default: ideal)", table=SENSOR_SCHEMA),
))


# ------------------------------------------------------------------------------ names
def example_robot_data_names() -> list[str]:
    """Robot names that example-robot-data can load (not all are fixed-base arms)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover
        return []
    return sorted(ROBOTS)


def bundled_robot_names() -> list[str]:
    """Names of the parameter files in robots/."""
    return bundled_names("robots")


@dataclass(frozen=True)
class RobotSource:
    """What a robot name (or a robot file's model entry) stands for.

    Attributes:
        kind: ``"robot_file"`` (a robot TOML), ``"example_robot_data"`` or ``"urdf"``.
        where: the file path, or the example-robot-data name.
    """

    kind: Literal["robot_file", "example_robot_data", "urdf"]
    where: Path | str


def resolve_robot(name: str | Path) -> RobotSource:
    """Resolve ``name`` to a bundled robot file, an example-robot-data name or a file.

    Tried in that order: ``robots/<name>.toml``, an example-robot-data name, then a path to
    a ``.urdf`` or ``.toml`` file (any other existing path is read as a URDF).
    Raises FormatError for a missing file and UnknownNameError for anything else.
    """
    s = str(name)
    if not s:
        raise ConfigError("robot", s, "a non-empty robot name or path")
    bundled = bundled_robot_names()
    if s in bundled:
        return RobotSource("robot_file", data_dir("robots") / f"{s}.toml")
    erd = example_robot_data_names()
    if s in erd:
        return RobotSource("example_robot_data", s)
    p = Path(s)
    if s.endswith((".urdf", ".toml")) or p.exists():
        if not p.exists():
            raise FormatError(f"robot file {s!r} does not exist")
        return RobotSource("robot_file" if p.suffix == ".toml" else "urdf", p)
    raise UnknownNameError("robot", s, bundled + erd,
                           groups={"bundled": bundled, "example-robot-data": erd})


# -------------------------------------------------------------------------- robot TOML
@dataclass(frozen=True)
class RobotFile:
    """A validated robot TOML file (format: robots/*.toml, docs/robots.md).

    Attributes:
        path: the file.
        model: where the model comes from: a ``"urdf"`` path (resolved against the file's
            folder) or an ``"example_robot_data"`` name.
        package_dirs: mesh folders, resolved against the file's folder.
        options: keyword arguments of ``Robot.from_urdf`` / ``Robot.from_example_robot_data``
            (name, locked_joints, home, and the armature/friction/actuator/encoder tables).
    """

    path: Path
    model: RobotSource
    package_dirs: tuple[Path, ...]
    options: dict[str, Any]


def read_robot_file(path: str | Path) -> RobotFile:
    """Read a robot TOML and check it against :data:`ROBOT_FILE_SCHEMA`; FormatError if
    unreadable, ConfigError naming ``<file>: <key>`` for a bad key or value."""
    p = Path(check_field(Field("robot file", STRING, "path"), str(path), "robot file"))
    raw = load_toml(p, "robot file")
    with file_integers():  # in a file an integer is written as one (10, not 10.0)
        spec = validate(ROBOT_FILE_SCHEMA, raw, f"{p.name}: ")
    fr = dict(spec.get("friction", {}))
    fr.pop("source", None)
    if ("urdf" in spec) == ("example_robot_data" in spec):
        raise ConfigError(f"{p.name}: source", sorted(set(spec) & {"urdf", "example_robot_data"}),
                          "give exactly one of 'urdf' (a path) or 'example_robot_data' (a name)")
    options = dict(name=spec.get("name", p.stem), locked_joints=spec.get("locked_joints", ()),
                   friction=fr, armature=spec.get("armature"), actuator=spec.get("actuator"),
                   encoder=spec.get("sensor"), home=spec.get("home"))
    if "urdf" in spec:
        dirs = tuple(p.parent / d for d in spec.get("package_dirs", []))
        for i, d in enumerate(dirs):
            if not d.is_dir():
                raise ConfigError(f"{p.name}: package_dirs[{i}]", spec["package_dirs"][i],
                                  f"a folder (relative to the robot file); {str(d)!r} "
                                  + ("is not a folder" if d.exists() else "does not exist"))
        return RobotFile(p, RobotSource("urdf", p.parent / spec["urdf"]), dirs, options)
    return RobotFile(p, RobotSource("example_robot_data", spec["example_robot_data"]), (), options)


# ------------------------------------------------------------------------------ models
@dataclass(frozen=True)
class VisualSource:
    """The visual geometry of a loaded model, built on request (meshes load on first use).

    Attributes:
        build: makes the visual GeometryModel of ``full_model``.
        full_model: the model as loaded, before any joint was locked.
        locked_joints: joints of ``full_model`` frozen at ``q_ref`` in the reduced model.
        q_ref: full-model configuration the locked joints are frozen at, rad or m.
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
            _, geom = pin.buildReducedModel(self.full_model, geom, ids, self.q_ref)
        return geom


@dataclass(frozen=True)
class LoadedModel:
    """A model ready for a Robot: joints locked, home configuration, visuals, provenance.

    Attributes:
        model: the (reduced) model; a copy the caller may change.
        home: configuration of ``model``, rad or m (read-only).
        visual: how to build its visual geometry.
        source: where it came from (``{"urdf": path}`` or ``{"example_robot_data": name}``).
    """

    model: pin.Model
    home: np.ndarray
    visual: VisualSource
    source: dict


def load_urdf(path: str | Path, package_dirs: Sequence[str | Path] = (),
              locked_joints: Sequence[str] = (), home: Any = None) -> LoadedModel:
    """Parse a URDF and lock ``locked_joints`` at ``home`` (full model, rad or m).

    ``package_dirs`` (default: the URDF's folder) are searched for ``package://`` meshes.
    """
    if str(path) == "":
        raise FormatError("URDF file path is empty: give a .urdf file")
    p = Path(path)
    if p.is_dir():
        raise FormatError(f"URDF file {str(p)!r} is a directory: give a .urdf file")
    if not p.is_file():
        raise FormatError(f"URDF file {str(p)!r} does not exist")
    _check_urdf_tree(p, locked_joints)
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

    return _lock_joints(model, visual, locked_joints, home, {"urdf": str(p.resolve())})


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


def _check_urdf_tree(p: Path, locked_joints: Sequence[str]) -> None:
    """What urdfdom/pinocchio accept silently or report confusingly: a kinematic loop, an
    axis of zero length, a mimic joint (pinocchio would treat it as an independent joint)."""
    try:
        root = ElementTree.parse(p).getroot()
    except (ElementTree.ParseError, OSError, ValueError):
        return  # the URDF parser reports it, with its own words
    parents: dict[str, str] = {}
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
        if mimic is not None and name not in locked_joints:
            raise ConfigError(f"joint {name!r}", "mimic",
                              f"mimic joints (following {mimic.get('joint')!r}) "
                              "are not supported; lock it (locked_joints = "
                              f"[{name!r}]) or remove the <mimic> element")


def load_example_robot_data(name: str, locked_joints: Sequence[str] = (),
                            home: Any = None) -> LoadedModel:
    """Load an example-robot-data robot and lock ``locked_joints`` at ``home`` (rad or m)."""
    names = example_robot_data_names()
    if name not in names:
        raise UnknownNameError("example-robot-data robot", name, names)
    wrapper = _erd_load(name)
    vis = wrapper.visual_model
    return _lock_joints(wrapper.model, lambda m: vis, locked_joints, home,
                        {"example_robot_data": name})


@functools.lru_cache(maxsize=16)
def _erd_load(name: str) -> Any:
    """example_robot_data.load, once per process (it parses the URDF and loads every mesh;
    _lock_joints copies the model, and geometry models are only read)."""
    import example_robot_data as erd

    return erd.load(name)


def _lock_joints(model: pin.Model, visual: Callable[[pin.Model], pin.GeometryModel],
                 locked_joints: Sequence[str], home: Any, source: dict) -> LoadedModel:
    if home is not None:  # also reached from the Python API (Robot.from_urdf(home=...))
        check_field(_HOME, home, "home")
    check_field(_LOCKED, list(locked_joints) if isinstance(locked_joints, tuple) else locked_joints,
                "locked_joints")
    q_ref = pin.neutral(model) if home is None else np.asarray(home, float)
    if q_ref.shape != (model.nq,):
        raise ConfigError("home", home, f"expected {model.nq} values (full model, before locking)")
    if locked_joints:
        names = list(model.names)
        ids = []
        for jn in locked_joints:
            if jn not in names or jn == "universe":
                raise UnknownNameError("joint", jn, names[1:])
            if names.index(jn) in ids:
                raise ConfigError("locked_joints", list(locked_joints),
                                  f"each joint at most once; {jn!r} is given twice")
            ids.append(names.index(jn))
        if len(ids) >= model.njoints - 1:
            raise ConfigError("locked_joints", list(locked_joints), "at least one joint must "
                              f"stay unlocked (the model has {model.njoints - 1})")
        reduced = pin.buildReducedModel(model, ids, q_ref)
        q_home = np.concatenate([q_ref[model.idx_qs[j]:model.idx_qs[j] + model.nqs[j]]
                                 for j in range(1, model.njoints) if j not in ids])
    else:
        reduced = model.copy()
        q_home = q_ref.copy()
    q_home.setflags(write=False)
    return LoadedModel(reduced, q_home, VisualSource(visual, model, tuple(locked_joints), q_ref),
                       source)
