"""Robot: a Pinocchio model plus per-joint friction, actuator and sensor parameters.

Owns the :class:`Robot` value, the one conversion from parameter tables (robot TOML,
scenario overrides, keyword arguments) to Friction / Actuator / Encoder objects
(:meth:`Robot.with_params`), payloads, and the joint kinds (:func:`joint_kind`).
Finding robot files is :mod:`tdcac_arm.robot_loading`'s job, parsing them into models
:mod:`tdcac_arm.robot_models`'s.

Fixed-base arms whose joints are revolute, continuous or prismatic (fixed joints merge
their links) are supported. The framework keeps one coordinate per joint: ``q`` has
``robot.n = model.nv`` entries, a continuous joint's being its multi-turn angle;
:meth:`Robot.configuration` maps ``q`` to Pinocchio's configuration (identity when nq == nv).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from ._params import per_joint, positive_float
from .actuators import Actuator
from .errors import ConfigError, ShapeError, UnknownNameError
from .friction import Friction, LuGre
from .checks import check_physical, coordinate_limits, joint_array
from .robot_loading import read_robot_file, resolve_robot
from .robot_models import (LoadedModel, VisualSource, load_example_robot_data, load_mjcf,
                           load_urdf)
from .param_tables import (actuator_from_table, effort_limit, encoder_from_table,
                           friction_from_table, update_from_table)
from .sensors import Encoder

__all__ = ["Robot", "joint_kind", "JOINT_KINDS"]

# Pinocchio joint type (shortname without "JointModel") -> kind. RUB* are the unbounded
# revolute joints URDF calls "continuous" (cos/sin coordinates, nq = 2).
_KIND_OF_TYPE = {
    **dict.fromkeys(("RX", "RY", "RZ", "RevoluteUnaligned"), "revolute"),
    **dict.fromkeys(("PX", "PY", "PZ", "PrismaticUnaligned"), "prismatic"),
    **dict.fromkeys(("RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned"), "continuous"),
    **dict.fromkeys(("HX", "HY", "HZ", "HelicalUnaligned"), "helical"),
    **dict.fromkeys(("Spherical", "SphericalZYX"), "spherical"),
    "Planar": "planar", "FreeFlyer": "free", "Translation": "translation",
    "Universal": "universal", "Ellipsoid": "ellipsoid", "Mimic": "mimic",
    "Composite": "composite",
}
JOINT_KINDS = frozenset(_KIND_OF_TYPE.values()) | {"unknown"}


def joint_kind(model: pin.Model, joint_id: int) -> str:
    """Kind of joint ``joint_id`` of ``model`` (1 is the first joint; 0 is the universe).

    One of :data:`JOINT_KINDS`: "revolute" (q in rad), "prismatic" (q in m), "continuous",
    "helical", "planar", "spherical", "free", ..., or "unknown" for a type not listed here.
    """
    return _KIND_OF_TYPE.get(model.joints[joint_id].shortname().removeprefix("JointModel"),
                             "unknown")


@dataclass(frozen=True)
class Robot:
    """An n-joint fixed-base arm ready for the plant and the controllers.

    Attributes:
        name: display name.
        model: Pinocchio model (armature = reflected rotor inertia already set).
        friction: exact dry/viscous friction per joint (:class:`Friction`), or the LuGre
            bristle model (:class:`LuGre`, friction ``model = "lugre"``; the plant copies it).
        actuator: drive per joint (command -> torque).
        encoder: position sensor per joint.
        home: default initial joint positions, shape (n,), rad or m (a continuous joint's
            angle; Pinocchio's configuration is ``configuration(home)``).
        source: where it came from (for metadata); ``source["notes"]`` says what the loader
            changed (a floating root fixed, mimic joints locked).
    """

    name: str
    model: pin.Model
    friction: Friction | LuGre
    actuator: Actuator
    encoder: Encoder
    home: np.ndarray
    source: dict = field(default_factory=dict)
    _visual: VisualSource | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Refuse a physically impossible model or home (see
        :func:`tdcac_arm.checks.check_physical`). Every Robot passes here, each
        :meth:`with_params` copy too (about 0.5 ms for 7 joints)."""
        vis = self._visual  # a locked joint's home value is only in the full model's
        if vis is not None and not np.isfinite(vis.q_ref).all():
            full, i = vis.full_model, int(np.flatnonzero(~np.isfinite(vis.q_ref))[0])
            j = max(j for j in range(1, full.njoints) if full.idx_qs[j] <= i)
            raise ConfigError(f"home on joint {full.names[j]}", float(vis.q_ref[i]),
                              "a finite value, rad or m")
        check_physical(self.model, self.home)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name: str | Path, **overrides: Any) -> "Robot":
        """Load a bundled robot, an example-robot-data robot, a URDF, an MJCF or a robot TOML.

        ``name`` is tried in that order: ``robots/<name>.toml``, an example-robot-data
        name, then a path to a ``.urdf``, MJCF ``.xml`` or ``.toml`` file.
        Keyword overrides are those of :meth:`with_params` (another is a ConfigError).
        """
        allowed = _with_params_keywords()
        unknown = sorted(set(overrides) - set(allowed))
        if unknown:
            raise ConfigError("Robot.load keyword", unknown[0], f"allowed: {', '.join(allowed)}")
        src = resolve_robot(name)
        if src.kind == "robot_file":
            robot = cls.from_toml(src.where)
        elif src.kind == "example_robot_data":
            robot = cls.from_example_robot_data(str(src.where))
        elif src.kind == "mjcf":
            robot = cls.from_mjcf(src.where)
        else:
            robot = cls.from_urdf(src.where)
        return robot.with_params(**overrides) if overrides else robot

    @classmethod
    def from_urdf(cls, path: str | Path, package_dirs: Sequence[str | Path] = (), *,
                  name: str | None = None, locked_joints: Sequence[str] = (),
                  friction: Friction | dict | None = None, armature: Any = None,
                  actuator: Actuator | dict | None = None, encoder: Encoder | dict | None = None,
                  home: Any = None, floating_base: bool = False) -> "Robot":
        """Load any fixed-base URDF arm (a floating root is fixed to the world, mimic joints
        are locked at home: see :mod:`tdcac_arm.robot_models`).

        Args:
            path: URDF file.
            package_dirs: folders searched for ``package://`` meshes (visuals only).
            locked_joints: joint names frozen at ``home`` (reduced model).
            friction: :class:`Friction` or a dict of its ``create`` arguments (N*m or N).
            armature: reflected rotor inertia per joint, kg*m^2 (kg for prismatic).
            actuator, encoder: objects or dicts as in the robot TOML.
            home: initial joint positions of the full model, one per joint, rad or m
                (default: neutral, clipped into the joint limits).
            floating_base: True (keep a floating root floating) is refused: floating bases
                are out of scope.
        """
        loaded = _default_home(load_urdf(path, package_dirs, locked_joints, home, floating_base),
                               home)
        return cls._from_loaded(name or Path(path).stem, loaded, friction=friction,
                                armature=armature, actuator=actuator, encoder=encoder)

    @classmethod
    def from_example_robot_data(cls, erd_name: str, **kwargs: Any) -> "Robot":
        """Load an example-robot-data robot by name (``ur5``, ``panda``, ``z1``, ...).

        Keyword arguments are those of :meth:`from_urdf` except ``package_dirs``.
        """
        return cls._from_file(load_example_robot_data, erd_name, erd_name, kwargs)

    @classmethod
    def from_mjcf(cls, path: str | Path, **kwargs: Any) -> "Robot":
        """Load a MuJoCo MJCF arm (:mod:`tdcac_arm.mjcf`).

        Joint ``frictionloss`` and ``damping`` are the default Coulomb (N*m or N) and viscous
        (N*m*s/rad or N*s/m) friction, a ``friction`` dict updates them; ``armature``
        (kg*m^2 or kg) and ``range`` (limits) are the model's. Keyword arguments are those of
        :meth:`from_urdf` except ``package_dirs``.
        """
        return cls._from_file(load_mjcf, path, Path(path).stem, kwargs)

    @classmethod
    def _from_file(cls, loader: Any, where: Any, name: str, kwargs: dict) -> "Robot":
        """``loader(where, locked_joints, home, floating_base)`` -> Robot (from_urdf's keywords)."""
        opts = dict(kwargs)
        home = opts.pop("home", None)
        loaded = _default_home(loader(where, opts.pop("locked_joints", ()), home,
                                      opts.pop("floating_base", False)), home)
        return cls._from_loaded(opts.pop("name", None) or name, loaded, **opts)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Robot":
        """Load a robot parameter file (see robots/*.toml and docs/robots.md for the format)."""
        f = read_robot_file(path)
        if f.model.kind == "urdf":
            robot = cls.from_urdf(f.model.where, f.package_dirs, **f.options)
        elif f.model.kind == "mjcf":
            robot = cls.from_mjcf(f.model.where, **f.options)
        else:
            robot = cls.from_example_robot_data(str(f.model.where), **f.options)
        return replace(robot, source={**robot.source, "robot_file": str(f.path.resolve())})

    @classmethod
    def _from_loaded(cls, name: str, loaded: LoadedModel, *, friction: Any = None,
                     armature: Any = None, actuator: Any = None, encoder: Any = None) -> "Robot":
        """Apply the parameters to the defaults through with_params (the joints are checked
        by :func:`~tdcac_arm.checks.check_physical` when the Robot is built)."""
        model = loaded.model
        n = model.nv
        if n == 0:
            raise ConfigError("joints", [], "the model has no movable joint")
        if armature is not None:  # before the base Robot: a rotor may be all a joint moves
            model.armature = per_joint("armature", armature, n, min_value=0.0).copy()
        # defaults: the file's friction (MJCF) or none, torque drive at the file's effort
        # limits, ideal sensor
        fr = Friction.none(n) if loaded.friction is None else Friction.create(n, **loaded.friction)
        base = cls(name, model, fr, Actuator.torque(n, effort_limit(model)),
                   Encoder.create(n), loaded.home, loaded.source, loaded.visual)
        return base.with_params(friction=friction, actuator=actuator, encoder=encoder)

    # --------------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Joint names in the order of ``q`` (universe excluded)."""
        return [self.model.names[j] for j in range(1, self.model.njoints)]

    @property
    def joint_kinds(self) -> tuple[str, ...]:
        """Kind of each joint in :attr:`joint_names` order: "revolute" (rad), "continuous"
        (rad, unbounded multi-turn angle) or "prismatic" (m).

        See :func:`joint_kind` for the other kinds a Pinocchio model can hold.
        """
        return tuple(joint_kind(self.model, j) for j in range(1, self.model.njoints))

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits per joint, rad or m (-inf for a continuous joint)."""
        return coordinate_limits(self.model)[0]

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits per joint, rad or m (+inf for a continuous joint)."""
        return coordinate_limits(self.model)[1]

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint velocity limits from the model, rad/s or m/s."""
        return np.array(self.model.velocityLimit)

    @property
    def effort_limit(self) -> np.ndarray:
        """Largest joint torque the drive can produce at rest, N*m or N."""
        return self.actuator.gain * self.actuator.limit

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia per joint, kg*m^2 (kg for prismatic)."""
        return np.array(self.model.armature)

    def joint_index(self, name: str) -> int:
        """Position of joint ``name`` in ``q`` (0-based); UnknownNameError if absent."""
        names = self.joint_names
        if name not in names:
            raise UnknownNameError("joint", name, names)
        return names.index(name)

    def configuration(self, q: Any) -> np.ndarray:
        """Pinocchio configuration of joint coordinates ``q``, shape (..., n) -> (..., model.nq).

        The framework's ``q`` holds one coordinate per joint (rad or m): a continuous joint's
        multi-turn angle becomes Pinocchio's (cos, sin) pair, every other joint is copied.
        Without continuous joints (nq == nv) ``q`` itself is returned (no copy), so results
        of such models are bit-identical to passing ``q`` to Pinocchio directly.
        """
        model = self.model
        if np.shape(q)[-1:] != (model.nv,):  # a wrong length would pass through silently
            raise ShapeError("q shape", np.shape(q), f"expected (..., {model.nv}): one value "
                             "per joint, rad or m")
        if model.nq == model.nv:
            return q
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape[:-1] + (model.nq,))
        for j in range(1, model.njoints):
            iq, iv = model.idx_qs[j], model.idx_vs[j]
            if model.nqs[j] == 2 and model.nvs[j] == 1:
                out[..., iq], out[..., iq + 1] = np.cos(q[..., iv]), np.sin(q[..., iv])
            else:
                out[..., iq:iq + model.nqs[j]] = q[..., iv:iv + model.nvs[j]]
        return out

    def coordinates(self, config: Any) -> np.ndarray:
        """Inverse of :meth:`configuration`: joint coordinates (..., n) of a Pinocchio
        configuration (..., model.nq); a continuous joint's angle is atan2(sin, cos) in (-pi, pi]."""
        model = self.model
        if model.nq == model.nv:
            return np.asarray(config, dtype=float)
        config = np.asarray(config, dtype=float)
        out = np.empty(config.shape[:-1] + (model.nv,))
        for j in range(1, model.njoints):
            iq, iv = model.idx_qs[j], model.idx_vs[j]
            if model.nqs[j] == 2 and model.nvs[j] == 1:
                out[..., iv] = np.arctan2(config[..., iq + 1], config[..., iq])
            else:
                out[..., iv:iv + model.nvs[j]] = config[..., iq:iq + model.nqs[j]]
        return out

    def mass_matrix(self, q: np.ndarray, data: Any = None) -> np.ndarray:
        """Joint-space inertia M(q) including armature (symmetric), kg*m^2 (kg for prismatic).

        ``q`` (n,) is in rad or m; ``data`` is an optional reusable ``model.createData()``.
        """
        data = data or self.model.createData()
        q = joint_array("q", q, (self.n,), "rad or m")
        M = pin.crba(self.model, data, self.configuration(q))
        return np.triu(M) + np.triu(M, 1).T

    # -------------------------------------------------------------- variations
    def with_params(self, *, friction: Friction | dict | None = None, armature: Any = None,
                    actuator: Actuator | dict | None = None, encoder: Encoder | dict | None = None,
                    payload: float | None = None, payload_com: Sequence[float] = (0.0, 0.0, 0.0),
                    name: str | None = None, **unknown: Any) -> "Robot":
        """A copy with some parameters replaced; this is the one place tables become objects.

        Objects replace the current ones. Dicts update the current values: friction as
        :meth:`Friction.replace` (N*m or N, rad/s or m/s); an actuator table of the current
        ``type`` keeps the other drive parameters, one naming another ``type`` starts afresh
        (a torque drive then defaults to the URDF effort limits); a sensor table keeps the
        other sensor fields (``counts_per_rev`` replaces ``resolution``). ``armature`` is
        kg*m^2 (kg for prismatic). ``payload`` adds a point mass (kg) at ``payload_com``
        (m, in the last joint's frame).
        """
        if unknown:
            raise ConfigError("Robot.with_params keyword", sorted(unknown)[0],
                              f"allowed: {', '.join(_with_params_keywords())}")
        n = self.n
        model = self.model.copy()
        if armature is not None:
            model.armature = per_joint("armature", armature, n, min_value=0.0).copy()
        if payload:
            _add_payload(model, payload, payload_com)
        for field_, value, typ in (("friction", friction, (Friction, LuGre)),
                                   ("actuator", actuator, Actuator), ("sensor", encoder, Encoder)):
            if value is not None and not isinstance(value, (dict, typ)):
                raise ConfigError(field_, value, f"a table of {field_} parameters")
        fr = update_from_table(self.friction, friction,
                               lambda t: friction_from_table(self.friction, t, n))
        act = update_from_table(self.actuator, actuator,
                                lambda t: actuator_from_table(self.actuator, t, model))
        if isinstance(encoder, dict) and "counts_per_rev" in encoder:
            prismatic = [j for j, k in zip(self.joint_names, self.joint_kinds) if k == "prismatic"]
            if prismatic:
                raise ConfigError("sensor.counts_per_rev", encoder["counts_per_rev"],
                                  f"counts per revolution are for revolute joints; joint(s) "
                                  f"{', '.join(prismatic)} are prismatic: give resolution, m")
        enc = update_from_table(self.encoder, encoder,
                                lambda t: encoder_from_table(self.encoder, t, n))
        for what, obj in (("friction", fr), ("actuator", act)):
            if obj.n != n:
                raise ConfigError(what, obj.n, f"parameters for {n} joints are needed")
        if isinstance(fr, LuGre) and act.gears is not None and np.any(act.gears.load_friction):
            raise ConfigError("actuator.load_friction", act.gears.load_friction.tolist(),
                              "0 with LuGre friction (load-dependent friction raises the exact "
                              "model's levels; LuGre has none to raise)")
        return replace(self, name=name or self.name, model=model, friction=fr, actuator=act,
                       encoder=enc)

    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry matching :attr:`model` (meshes loaded on first use)."""
        if self._visual is None:
            raise ConfigError("visual model", self.name,
                              "this Robot was built without a visual source; load it with Robot.load")
        return self._visual.geometry()

    def describe(self) -> dict:
        """Plain-data summary for reports and metadata (SI units: rad or m, kg*m^2, N*m or N)."""
        return {"name": self.name, "n": self.n, "joints": self.joint_names,
                "joint_types": list(self.joint_kinds),
                "armature": self.armature.tolist(), "friction": ({"model": "lugre", **self.friction.to_dict()}
                             if isinstance(self.friction, LuGre) else self.friction.to_dict()),
                "actuator": {"kind": self.actuator.kind, **self.actuator.params},
                "encoder": self.encoder.to_dict(), "home": self.home.tolist(),
                "source": self.source}


def _with_params_keywords() -> list[str]:
    """The keywords Robot.with_params (and Robot.load) take."""
    return [k for k, p in inspect.signature(Robot.with_params).parameters.items()
            if k != "self" and p.kind is p.KEYWORD_ONLY]


def _default_home(loaded: LoadedModel, home: Any) -> LoadedModel:
    """``loaded`` with its default home (neutral, used when ``home`` is None) clipped into the
    joint limits: a neutral 0 can lie outside them (the Panda's elbow)."""
    if home is not None:
        return loaded
    clipped = np.clip(loaded.home, *coordinate_limits(loaded.model))
    if not np.array_equal(clipped, loaded.home):
        clipped.setflags(write=False)
        return replace(loaded, home=clipped)
    return loaded


def _add_payload(model: pin.Model, payload: Any, payload_com: Any) -> None:
    """Add a point mass (kg) at ``payload_com`` (m, last joint's frame) to ``model`` in place."""
    m = positive_float("payload", payload, strict=False)
    try:
        com = np.asarray(payload_com, float)
    except (TypeError, ValueError):
        com = np.full(1, np.nan)
    if com.shape != (3,) or not np.isfinite(com).all():
        raise ConfigError("payload_com", payload_com, "expected 3 finite numbers, m")
    last = model.njoints - 1
    model.inertias[last] = model.inertias[last] + pin.Inertia(m, com, np.zeros((3, 3)))
