"""Finding robot descriptions: names, what a name resolves to, and the robot TOML files.

Owns which names exist (and which of them load, for listings), what a name resolves to,
and the robot TOML schema (:data:`ROBOT_FILE_SCHEMA`) with the friction, sensor and actuator
tables it shares with scenario files. Parsing a URDF, MJCF or example-robot-data model is
:mod:`tdcac_arm.robot_models`'s job; turning parameter tables into Friction / Actuator /
Encoder objects is :meth:`tdcac_arm.robot.Robot.with_params`'s: a :class:`RobotFile` only
carries the tables.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any, Literal

from ._data import bundled_names, data_dir
from ._xml import missing_reason
from .errors import ConfigError, FormatError, UnknownNameError
from .io import load_toml
from .mjcf import MJCF_SUFFIXES
from .schema import (BOOLEAN, INTEGER, JOINTS, NUMBER, NUMBERS, STRING, STRINGS, TABLE, Field,
                     Schema, check_field, file_integers, validate)

__all__ = ["bundled_robot_names", "example_robot_data_names", "listed_robot_names",
           "RobotSource", "resolve_robot", "RobotFile", "read_robot_file", "ROBOT_FILE_SCHEMA",
           "FRICTION_SCHEMA", "SENSOR_SCHEMA", "ACTUATOR_SCHEMA", "MAX_SENSOR_DELAY",
           "MODEL_KEYS"]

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
    Field("model", STRING, "exact: set-valued dry friction (true stick) + viscous; lugre: the "
          "LuGre bristle model (smooth, creeps below breakaway; sigma2 is its viscous term); "
          "a table naming another model than the robot's starts afresh", default="exact",
          choices=("exact", "lugre")),
    _level("sigma0", "[lugre] bristle stiffness (required)", "N*m/rad or N/m", lo_open=True),
    _level("sigma1", "[lugre] bristle damping (required)", "N*m*s/rad or N*s/m"),
    _level("sigma2", "[lugre] viscous coefficient", "N*m*s/rad or N*s/m"),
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
    Field("gear_ratio", JOINTS, "[dc_motor] motor turns per joint turn N; on a torque drive "
          "only with motor_inertia (the gear model's N, default 1)", default=1.0, lo=0.0,
          lo_open=True),
    Field("voltage_limit", JOINTS, "[dc_motor] |u| <= voltage_limit", "V", default=float("inf"),
          lo=0.0, lo_open=True, allow_inf=True),
    Field("inductance", JOINTS, "[dc_motor] armature inductance L: > 0 makes the current a "
          "state, L di/dt = u - R i - K_E N qdot, tau = N K_T i (time constant L/R); 0 or "
          "absent: the algebraic motor", "H", lo=0.0),
    Field("current_limit", JOINTS, "[dc_motor] |i| <= current_limit (needs inductance > 0)",
          "A", lo=0.0, lo_open=True, allow_inf=True),
    _level("cogging_amplitude", "cogging / force ripple amplitude A of the fundamental, "
           "tau_c = sum_h A r_h sin(2 pi h q / p + phase + phi_h); 0 or absent: none"),
    Field("cogging_period", JOINTS, "ripple period p of the fundamental (required with "
          "cogging_amplitude)", "rad or m", lo=0.0, lo_open=True),
    Field("cogging_phase", JOINTS, "ripple phase", "rad", default=0.0),
    Field("cogging_harmonics", NUMBERS, "relative amplitudes r_h of harmonics h = 1, 2, ... "
          "(the same for every joint)", default=[1.0]),
    Field("cogging_harmonic_phases", NUMBERS, "extra phases phi_h of the harmonics (one per "
          "harmonic)", "rad"),
    Field("current_loop_bandwidth", JOINTS, "[dc_motor] amplifier in current mode: PI loop "
          "K_p = L w_c, K_i = R w_c on i_ref = u / R (needs inductance > 0); absent: voltage "
          "mode", "rad/s", lo=0.0, lo_open=True),
    Field("current_loop_period", NUMBER, "[dc_motor] the current loop's sample time, a whole "
          "number of plant steps; 0: every plant step", "s", default=0.0, lo=0.0),
    Field("dead_time", NUMBER, "delay between the applied command and the drive (computation, "
          "PWM), a whole number of plant steps, at most one controller period", "s",
          default=0.0, lo=0.0),
    Field("motor_inertia", JOINTS, "gears (tdcac_arm.gears): motor rotor inertia J_m at the "
          "motor shaft, behind a gear of ratio gear_ratio N; > 0 gives the joint a motor state "
          "theta = q_m / N, the drive torque acts on the motor, the link gets the coupling "
          "torque (give the joint's armature without the rotor); 0 or absent: rigid joint. "
          "The other gear keys: a number applies to the geared joints only, a list holds 0 "
          "on the rigid ones", "kg*m^2", lo=0.0),
    Field("gear_stiffness", JOINTS, "gear torsional stiffness k on the coupling angle "
          "delta = q_m / N - q, link side (required with motor_inertia)", "N*m/rad or N/m",
          lo=0.0),
    Field("gear_damping", JOINTS, "gear damping c on d(delta)/dt, link side (acts in contact "
          "only, and only pushes)", "N*m*s/rad or N*s/m", default=0.0, lo=0.0),
    Field("backlash", JOINTS, "total dead-zone width 2 b of the coupling: no torque while "
          "|delta| <= b, then k (|delta| - b); below the joint's travel", "rad or m", default=0.0,
          lo=0.0, hi=6.283185307179586, hi_open=True),  # 2 pi: a whole turn of play
    Field("motor_friction_coulomb", JOINTS, "motor-side Coulomb friction F_m at the motor "
          "shaft (exact stick of the motor; N F_m at the link)", "N*m", default=0.0, lo=0.0),
    Field("motor_viscous", JOINTS, "motor-side viscous friction b_m at the motor shaft "
          "(N^2 b_m at the link)", "N*m*s/rad", default=0.0, lo=0.0),
    Field("load_friction", JOINTS, "load-dependent friction mu (strain-wave gears): the link's "
          "Coulomb and static levels grow by mu |coupling torque|; mu >= 1 could never move the "
          "link; 0 with LuGre friction", "", default=0.0, lo=0.0, hi=1.0, hi_open=True),
    Field("encoder_on", STRING, "where the encoder of every geared joint sits: link (reads q) "
          "or motor (reads q_m / N; the error is still the link's); rigid joints always read "
          "the link", default="link",
          choices=("link", "motor")),
))
_FILE_FRICTION = Schema("friction", FRICTION_SCHEMA.fields + (
    Field("source", STRING, "where the numbers come from (documentation only)",
          allow_empty=True),))
_LOCKED = Field("locked_joints", STRINGS, "joints frozen at home (model reduction)", default=[])
_HOME = Field("home", NUMBERS, "initial joint positions of the full model (before locking; one "
              "per joint, a continuous joint's angle; none for a floating root, which is "
              "fixed); default: neutral, clipped into the limits", "rad or m")
MODEL_KEYS = ("urdf", "mjcf", "example_robot_data")  # a robot file names exactly one
ROBOT_FILE_SCHEMA = Schema("robot", (
    Field("name", STRING, "display name; default: the file name"),
    Field("description", STRING, "free text, not used", allow_empty=True),
    Field("source", STRING, "where the model comes from (documentation only)", allow_empty=True),
    Field("urdf", STRING, "URDF path, relative to this file"),
    Field("mjcf", STRING, "MuJoCo MJCF path, relative to this file (instead of urdf): joint "
          "frictionloss, damping and armature are the default friction and armature"),
    Field("example_robot_data", STRING, "example-robot-data robot name (instead of urdf)"),
    Field("floating_base", BOOLEAN, "keep a floating root (a free-flyer on the world) "
          "floating: refused, floating bases are out of scope; false fixes it to the world",
          default=False),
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


def listed_robot_names() -> dict[str, list[str]]:
    """The robots to offer a user: ``{"bundled": [...], "example_robot_data": [...]}``.

    The example-robot-data names are those that load as arms here (fixed-base arms and arms
    on a floating root, which is fixed), less the bundled names (a bundled name resolves to
    its robot file first). Which load is the static table that ``studies/conformance.py``
    writes into :mod:`tdcac_arm._conformance` (listing stays instant: loading all 72 takes a
    minute); a name the installed example-robot-data has and the table does not know (a newer
    release) is listed too, untested.
    """
    from ._conformance import LOADS, OUT_OF_SCOPE

    bundled = bundled_robot_names()
    erd = [n for n in example_robot_data_names()
           if n not in bundled and (n in LOADS or n not in OUT_OF_SCOPE)]
    return {"bundled": bundled, "example_robot_data": erd}


@dataclass(frozen=True)
class RobotSource:
    """What a robot name (or a robot file's model entry) stands for.

    Attributes:
        kind: ``"robot_file"`` (a robot TOML), ``"example_robot_data"``, ``"urdf"`` or
            ``"mjcf"``.
        where: the file path, or the example-robot-data name.
    """

    kind: Literal["robot_file", "example_robot_data", "urdf", "mjcf"]
    where: Path | str


def resolve_robot(name: str | Path) -> RobotSource:
    """Resolve ``name`` to a bundled robot file, an example-robot-data name or a file.

    Tried in that order: ``robots/<name>.toml``, an example-robot-data name, then a path to
    a ``.urdf``, ``.toml`` or MJCF ``.xml``/``.mjcf`` file (any other existing path is read
    as a URDF).
    Raises FormatError for a missing file and UnknownNameError for anything else.
    """
    if not isinstance(name, (str, PurePath)):  # str(None) would be looked up as "None"
        raise ConfigError("robot", name, "a robot name or path (a string)")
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
    if s.endswith((".urdf", ".toml") + MJCF_SUFFIXES) or os.path.lexists(p):
        reason = missing_reason(p)
        if reason is not None and reason != "is a directory":
            raise FormatError(f"robot file {s!r} {reason}")
        return RobotSource("robot_file" if p.suffix == ".toml" else "mjcf"
                           if p.suffix.lower() in MJCF_SUFFIXES else "urdf", p)
    listed = listed_robot_names()  # did-you-mean over every name, the listing over arms
    raise UnknownNameError("robot", s, bundled + erd,
                           groups={"bundled": bundled,
                                   "example-robot-data": listed["example_robot_data"]})


# -------------------------------------------------------------------------- robot TOML
@dataclass(frozen=True)
class RobotFile:
    """A validated robot TOML file (format: robots/*.toml, docs/robots.md).

    Attributes:
        path: the file.
        model: where the model comes from: a ``"urdf"`` or ``"mjcf"`` path (resolved
            against the file's folder) or an ``"example_robot_data"`` name.
        package_dirs: mesh folders, resolved against the file's folder.
        options: keyword arguments of ``Robot.from_urdf`` / ``from_mjcf`` /
            ``from_example_robot_data`` (name, locked_joints, home, floating_base, and the
            armature/friction/actuator/encoder tables).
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
    given = sorted(set(spec) & set(MODEL_KEYS))
    if len(given) != 1:
        raise ConfigError(f"{p.name}: source", given, "give exactly one of 'urdf' or 'mjcf' (a "
                          "path) or 'example_robot_data' (a name)")
    options = dict(name=spec.get("name", p.stem), locked_joints=spec.get("locked_joints", ()),
                   friction=fr, armature=spec.get("armature"), actuator=spec.get("actuator"),
                   encoder=spec.get("sensor"), home=spec.get("home"),
                   floating_base=spec.get("floating_base", False))
    if "package_dirs" in spec and "urdf" not in spec:
        raise ConfigError(f"{p.name}: package_dirs", spec["package_dirs"],
                          "only with 'urdf' (MJCF files name their mesh folder themselves, "
                          "example-robot-data finds its own)")
    if "mjcf" in spec:
        return RobotFile(p, RobotSource("mjcf", p.parent / spec["mjcf"]), (), options)
    if "urdf" in spec:
        dirs = tuple(p.parent / d for d in spec.get("package_dirs", []))
        for i, d in enumerate(dirs):
            if not d.is_dir():
                raise ConfigError(f"{p.name}: package_dirs[{i}]", spec["package_dirs"][i],
                                  f"a folder (relative to the robot file); {str(d)!r} "
                                  + ("is not a folder" if d.exists() else "does not exist"))
        return RobotFile(p, RobotSource("urdf", p.parent / spec["urdf"]), dirs, options)
    return RobotFile(p, RobotSource("example_robot_data", spec["example_robot_data"]), (), options)


