"""Scenario files (TOML): robot, controllers, trajectory, loop settings, payload, outputs.

A scenario is checked against :data:`SCENARIO_SCHEMA` (every key: type, range, default,
unit; the reference is docs/scenarios.md, generated from it) and the checks across keys of
:data:`SAMPLE_LIMITS`, then parsed into a :class:`Scenario`; every unknown key or bad value
raises a ConfigError naming the dotted key and the value, before anything runs. Bundled
scenarios live in ``scenarios/<name>.toml`` and are found by name. Example::

    name = "ur5_reversals"
    duration = 10.0          # s
    period = 0.001           # controller period L, s
    substeps = 10
    seed = 0
    payload = 1.0            # kg at the flange, unknown to the controllers
    robot = "ur5"            # or a table: [robot] name = "ur5", armature = ..., [robot.friction] ...
    trajectory = "ur5_reversals"   # a name in trajectories/, or an inline table with `type`
    [controllers.tdc]
    mbar = "auto"            # tuning.suggest_mbar on the nominal robot
    [controllers.tdcac]
    mbar = "auto"
    gamma = 100.0
"""

from __future__ import annotations

import copy
import inspect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._data import bundled_names, data_dir
from .controllers import CONTROLLERS, Controller, make_controller
from .errors import ConfigError, UnknownNameError
from .io import load_toml
from .result import Result
from .robot import Robot
from .robot_loading import ACTUATOR_SCHEMA, FRICTION_SCHEMA, SENSOR_SCHEMA
from .schema import (BOOLEAN, IDENTIFIER, INTEGER, JOINTS, NAME_OR_TABLE, NUMBER, NUMBERS,
                     STRING, TABLE, TABLES, Field, Schema, check_field, file_integers, num,
                     validate)
from .references.base import start_state
from .references.startup import TRANSIENT_WARN, default_settle, startup_transient
from .simulation import SimOptions, simulate
from .trajectory import (TRAJECTORY_SCHEMA, Trajectory, check_below_nyquist, check_time_range,
                         check_within_limits, load_trajectory, trajectory_from_dict)

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "apply_override", "bundled_scenarios",
           "SCENARIO_SCHEMA", "CONTROLLER_SCHEMA", "MAX_SAMPLES", "MAX_PLANT_STEPS"]

# Caps on one run, refused when the scenario is loaded (why: SAMPLE_LIMITS; the speeds are
# the long run of docs/robustness.md, 3.6e6 samples of 10 substeps in 600 s).
MAX_SAMPLES = 10**8
MAX_PLANT_STEPS = 10**9
SAMPLE_LIMITS = (  # the checks across keys, as documented in docs/scenarios.md
    "`duration` is a whole number of periods (the error names the nearest valid durations).",
    f"`duration / period` is at most {num(MAX_SAMPLES)} samples and `duration / period * "
    f"substeps` at most {num(MAX_PLANT_STEPS)} plant steps: about 5 h of wall time each (the "
    "1-DOF motor runs ~6,000 samples/s with 10 substeps), and a scenario run logs every sample "
    "(80 bytes per joint and sample). Longer runs: `simulate(..., log_every=k)` from Python.",
    "`settle` is below `duration`; `sensor.delay` is below the number of samples.",
    "The trajectory's highest frequency (`frequency_hz`, a chirp's end frequency, 1 / the "
    "shortest move of a quintic, waypoints or a path, a circle's turns per second, 1 / (2 "
    "`ramp`) of a ramp) is below the Nyquist frequency 1 / (2 `period`), for a path before its "
    "inverse kinematics; the trajectory stays inside the joint limits; a samples file covers "
    "the run (never extrapolated).",
    "A trajectory starting with a velocity (a `ramp = 0` sine, a file) is warned about with the "
    "expected start-up transient when it exceeds 1e-6 rad or m; a start-up `ramp` not shorter "
    "than `duration` is warned about (the reference never reaches its amplitude).",
    f"Controller keys become file names (`result_<key>.npz`): they match `{IDENTIFIER}` (a "
    "letter or `_`, then letters, digits, `_` or `-`; at most 64 characters).",
)

# Gain docs and units ("cmd" is the command unit: N*m, N or V); "type.gain" before "gain".
_GAINS: dict[str, tuple[str, str]] = {
    "mbar": ('M_bar, the constant inertia estimate of the TDE (eq. 9); "auto": '
             "tuning.suggest_mbar on the nominal robot", "cmd*s^2/rad or cmd*s^2/m"),
    "kp": ("K_P of the desired error dynamics", "1/s^2"),
    "kd": ("K_D of the desired error dynamics", "1/s"),
    "gamma": ("adaptation gain of the compensator (eqs. 18-19)", "rad/s"),
    "K": ("switching gain K of K sat(s / phi)", "rad/s^2 or m/s^2"),
    "phi": ("boundary layer phi of K sat(s / phi)", "rad/s or m/s"),
    "Gamma": ("ideal-velocity-feedback gain", "1/s"),
    "pid.kp": ("proportional gain", "cmd/rad or cmd/m"),
    "pid.ki": ("integral gain", "cmd/(rad*s) or cmd/(m*s)"),
    "pid.kd": ("derivative gain", "cmd*s/rad or cmd*s/m"),
    "friction_compensation": ("add the model's kinetic friction at the reference velocity", ""),
}
_POSITIVE_GAINS = {"mbar", "phi"}  # > 0; the other known gains >= 0


def _controller_fields(kind: str, cls: type) -> tuple[Field, ...]:
    """The keys of a [controllers.<key>] table of this type, from its constructor's keywords."""
    fields: list[Field] = []
    for p in inspect.signature(cls).parameters.values():
        if p.kind is not p.KEYWORD_ONLY:
            continue
        if p.name == "model_robot":  # built by the scenario from `model`
            fields.append(Field("model", STRING, "the controller's model: the nominal robot or "
                                "the exact plant (payload included)", default="nominal",
                                choices=("nominal", "exact")))
            continue
        known = _GAINS.get(f"{kind}.{p.name}") or _GAINS.get(p.name)
        doc, unit = known or (f"gain of {cls.__name__}", "")
        default = None if p.default is p.empty else p.default
        if isinstance(default, bool):
            fields.append(Field(p.name, BOOLEAN, doc, default=default))
            continue
        fields.append(Field(p.name, JOINTS, doc, unit, default=default,
                            required=p.default is p.empty, lo=0.0 if known else None,
                            lo_open=p.name in _POSITIVE_GAINS,
                            special=("auto",) if p.name == "mbar" else ()))
        if p.name == "mbar":
            fields.append(Field("mbar_scale", NUMBER, 'factor on mbar = "auto" (only with it)',
                                default=1.0, lo=0.0, lo_open=True, hi=1e6))
    return tuple(fields)


CONTROLLER_SCHEMA = Schema("controller", (
    Field("type", STRING, "controller type; default: the table's key", choices=tuple(CONTROLLERS)),
), tag="type", tag_from_key=True, tag_what="controller type",
    variants={k: _controller_fields(k, c) for k, c in CONTROLLERS.items()})
_ROBOT_TABLE = Schema("robot", (
    Field("name", STRING, "robot name or path (as `robot = ...`)", required=True),
    Field("armature", JOINTS, "reflected rotor inertia, replaces the robot file's",
          "kg*m^2 or kg", lo=0.0),
    Field("friction", TABLE, "updates the robot's friction", table=FRICTION_SCHEMA),
    Field("sensor", TABLE, "updates the robot's sensor", table=SENSOR_SCHEMA),
    Field("actuator", TABLE, "updates the robot's drive (same type) or replaces it",
          table=ACTUATOR_SCHEMA),
))
SCENARIO_SCHEMA = Schema("scenario", (
    Field("name", STRING, "display name; default: the file name"),
    Field("description", STRING, "free text, not used", allow_empty=True),
    Field("robot", NAME_OR_TABLE, "bundled or example-robot-data robot, a .urdf/.toml path, or "
          "a table", required=True, table=_ROBOT_TABLE),
    Field("trajectory", NAME_OR_TABLE, "a name in trajectories/, a .toml path (relative to "
          "the scenario file, else to the current folder), or an inline table with `type`",
          required=True, table=TRAJECTORY_SCHEMA),
    Field("controllers", TABLES, "[controllers.<key>] tables of gains; keys become file names",
          required=True, pattern=IDENTIFIER, table=CONTROLLER_SCHEMA),
    Field("duration", NUMBER, "simulated time, a whole number of periods", "s", default=10.0,
          lo=0.0, lo_open=True, hi=1e7),
    Field("period", NUMBER, "controller period L", "s", default=1e-3, lo=1e-6, hi=1.0),
    Field("substeps", INTEGER, "plant steps per period (dt = period / substeps)", default=10,
          lo=1, hi=100_000),
    Field("seed", INTEGER, "seed of the sensor noise", default=0, lo=0, hi=2**63 - 1),
    Field("payload", NUMBER, "point mass at the flange, unknown to the controllers", "kg",
          default=0.0, lo=0.0, hi=1e4),
    Field("payload_com", NUMBERS, "payload position in the last joint's frame", "m",
          default=[0.0, 0.0, 0.0], size=3, lo=-100.0, hi=100.0),
    Field("sensor", TABLE, "updates the robot's sensor (after robot.sensor)", table=SENSOR_SCHEMA),
    Field("settle", NUMBER, "metrics ignore t < settle; below duration; default: five time "
          "constants of the slowest K_P, K_D error dynamics of the controllers (at most half the "
          "run)", "s", lo=0.0, hi=1e7),
    Field("window", NUMBER, "reversal errors within this time of a velocity reversal", "s",
          default=0.1, lo=0.0, lo_open=True, hi=1e7),
    Field("outputs", TABLE, "optional files of `tdcac-arm run` (result*.npz, metrics.json: always)",
          table=Schema("outputs", (
              Field("plots", BOOLEAN, "PNG plots", default=True),
              Field("animation", BOOLEAN, "animation.html", default=True),
              Field("csv", BOOLEAN, "metrics.csv", default=True)))),
    Field("friction", BOOLEAN, "false runs the plant without friction", default=True),
    Field("joint_limits", BOOLEAN, "true: the joint limits are exact hard stops; false: the "
          "joints may pass them (leaving them then counts as divergence)", default=True),
    Field("error_bound", NUMBER, "|error| beyond this on any joint counts as divergence",
          "rad or m", default=1.0, lo=0.0, lo_open=True),
    Field("tuning_target", NUMBER, 'Hsia margin aimed at by mbar = "auto"', default=0.9,
          lo=0.0, hi=1.0, lo_open=True, hi_open=True),
    Field("velocity_cutoff", NUMBER, "first-order low-pass on the estimated velocity; "
          "default: none", "rad/s", lo=0.0, lo_open=True),
    Field("acceleration_cutoff", NUMBER, "first-order low-pass on the estimated acceleration; "
          "default: none", "rad/s", lo=0.0, lo_open=True),
))
_DEFAULTS = {f.name: f.default for f in SCENARIO_SCHEMA.fields}
_TOP = set(_DEFAULTS)


_MBAR_CACHE: dict[tuple[str, float], np.ndarray] = {}


def bundled_scenarios() -> list[str]:
    """Names of the scenario files in scenarios/."""
    return bundled_names("scenarios")


@dataclass
class Scenario:
    """A validated scenario. ``robot`` is the true plant (payload included); ``nominal`` is
    what model-based parts (M_bar = "auto", computed torque) are given."""

    name: str
    spec: dict
    robot: Robot
    nominal: Robot
    trajectory: Trajectory
    controller_specs: dict[str, dict]
    duration: float
    options: SimOptions
    settle: float = 0.0
    window: float = 0.1
    outputs: dict = field(default_factory=dict)
    tuning_target: float = 0.9
    settle_note: str = ""
    _mbar_auto: np.ndarray | None = None

    @property
    def controller_names(self) -> list[str]:
        """Keys of the scenario's [controllers] tables, in file order."""
        return list(self.controller_specs)

    def auto_mbar(self) -> np.ndarray:
        """tuning.suggest_mbar on the nominal robot (cached per process: sweeps re-parse the
        scenario for every run, and the workspace search costs ~1 s for a 6-DOF arm)."""
        if self._mbar_auto is None:
            import json

            key = json.dumps(self.nominal.describe(), sort_keys=True)
            if (key, self.tuning_target) not in _MBAR_CACHE:
                from .tuning import suggest_mbar

                _MBAR_CACHE[key, self.tuning_target] = suggest_mbar(
                    self.nominal, target=self.tuning_target, samples=100)[0]
            self._mbar_auto = _MBAR_CACHE[key, self.tuning_target]
        return self._mbar_auto

    def controller(self, name: str, gains_override: dict[str, Any] | None = None) -> Controller:
        """A fresh controller of the scenario by its key in [controllers], optionally with some
        of its gains replaced (``{"gamma": 100.0}``)."""
        if name not in self.controller_specs:
            raise UnknownNameError(f"controller of scenario {self.name}", name, self.controller_specs)
        gains = {**self.controller_specs[name], **(gains_override or {})}
        if gains_override:  # e.g. sweep values: the same checks as the file's
            gains = validate(CONTROLLER_SCHEMA, gains, f"controllers.{name}.", key=name)
        kind = gains.pop("type", name)
        if gains.get("mbar") == "auto":
            gains["mbar"] = self.auto_mbar() * float(gains.pop("mbar_scale", 1.0))
        elif "mbar_scale" in gains:
            raise ConfigError(f"controllers.{name}.mbar_scale", gains["mbar_scale"],
                              "only valid together with mbar = \"auto\"")
        if kind == "computed_torque":
            which = gains.pop("model", "nominal")
            if which not in ("nominal", "exact"):
                raise ConfigError(f"controllers.{name}.model", which, "allowed: nominal, exact")
            gains["model_robot"] = self.nominal if which == "nominal" else self.robot
        try:
            return make_controller(kind, self.robot.n, **gains)
        except ConfigError as exc:
            raise ConfigError(f"controllers.{name}: {exc.field}", exc.value, exc.allowed) from None

    def run(self, name: str | None = None, *, on_divergence: str = "return",
            progress: Any = None) -> Result:
        """Simulate one controller (default: the first)."""
        name = name or self.controller_names[0]
        r = simulate(self.robot, self.controller(name), self.trajectory, self.duration,
                     options=self.options, on_divergence=on_divergence, progress=progress)
        r.metadata["scenario"] = self.name
        r.metadata["controller_key"] = name
        return r


def _check_samples(duration: float, opts: SimOptions, settle: float, delay: int) -> None:
    """The checks across keys of :data:`SAMPLE_LIMITS` that concern time."""
    L = opts.period
    exact = duration / L
    if exact > MAX_SAMPLES:
        raise ConfigError("duration", duration, f"gives {exact:.3g} samples at period = {L:g} s; "
                          f"at most {num(MAX_SAMPLES)} samples per run (about 5 h of wall time, "
                          "80 bytes of log per joint and sample)")
    k = round(exact)
    if k < 1 or abs(exact - k) > 1e-9 * k:  # 1e-9: rounding of e.g. 8.0 / 0.001
        near = sorted({m for m in (math.floor(exact), math.ceil(exact)) if m >= 1})
        raise ConfigError("duration", duration, f"must be a whole number of periods (period = "
                          f"{L:g} s; this is {exact:.6g} periods); nearest valid durations: "
                          + ", ".join(f"{m * L:.12g}" for m in near) + " s")
    if k * opts.substeps > MAX_PLANT_STEPS:
        raise ConfigError("substeps", opts.substeps, f"duration / period * substeps = "
                          f"{k * opts.substeps:.3g} plant steps; at most {num(MAX_PLANT_STEPS)} "
                          "per run (about 5 h of wall time)")
    if settle >= duration:
        raise ConfigError("settle", settle, f"must be below duration = {duration:g} s (the "
                          "metrics use the samples after settle)")
    if delay >= k:
        raise ConfigError("sensor.delay", delay, f"must be below the {k} samples of the run "
                          "(the controller would never see the robot move)")


def scenario_from_dict(spec: dict, name: str = "scenario",
                       base_dir: str | Path | None = None) -> Scenario:
    """Validate a scenario dict (as read from TOML) against :data:`SCENARIO_SCHEMA` and the
    checks across keys (:data:`SAMPLE_LIMITS`), then build the robot, trajectory (a relative
    samples ``file`` is found in ``base_dir``, the scenario file's folder) and every
    controller once, so that nothing fails after simulating has started."""
    s = validate(SCENARIO_SCHEMA, spec)
    spec = copy.deepcopy(spec)

    def get(key: str) -> Any:
        return s.get(key, _DEFAULTS[key])

    name = s.get("name", name)
    rspec = s["robot"] if isinstance(s["robot"], dict) else {"name": s["robot"]}
    nominal = Robot.load(rspec["name"])
    overrides = {k: rspec[k] for k in ("armature", "friction", "actuator") if k in rspec}
    enc = dict(rspec.get("sensor", {}))
    enc.update(s.get("sensor", {}))
    if enc:
        overrides["encoder"] = enc
    try:
        nominal = nominal.with_params(**overrides) if overrides else nominal
    except ConfigError as exc:
        # a key of the top-level [sensor] table is named as it was written
        top = any(str(exc.field) == f"sensor.{k}" or str(exc.field).startswith(f"sensor.{k}[")
                  for k in s.get("sensor", {}))
        field = str(exc.field) if top else f"robot.{exc.field}"
        raise type(exc)(field, exc.value, exc.allowed) from None
    robot = nominal.with_params(payload=get("payload"), payload_com=get("payload_com"))
    opts = SimOptions(period=get("period"), substeps=get("substeps"), seed=get("seed"),
                      error_bound=get("error_bound"), friction=get("friction"),
                      joint_limits=get("joint_limits"),
                      velocity_cutoff=get("velocity_cutoff"),
                      acceleration_cutoff=get("acceleration_cutoff"))
    tspec = s["trajectory"]  # a path named in the file is relative to the file, as a samples file
    traj = (load_trajectory(tspec, robot.n, robot=robot, base_dir=base_dir, period=opts.period)
            if isinstance(tspec, str) else trajectory_from_dict(
                tspec, robot.n, robot=robot, base_dir=base_dir, period=opts.period))
    check_within_limits(traj, robot.lower, robot.upper, robot.joint_names)
    ctls = s["controllers"]
    duration = float(get("duration"))
    explicit = s.get("settle")
    settle = 0.0 if explicit is None else float(explicit)
    _check_samples(duration, opts, settle, robot.encoder.delay)
    check_below_nyquist(traj, opts.period)
    check_time_range(traj, duration, opts.period)
    sc = Scenario(name, spec, robot, nominal, traj, dict(ctls), duration, opts, settle,
                  float(get("window")), dict(s.get("outputs", {})), float(get("tuning_target")))
    built = {key: sc.controller(key) for key in ctls}  # bad gains fail now, not mid-run
    gains = {k: (getattr(c, "kp"), getattr(c, "kd")) for k, c in built.items()
             if _imposes_error_dynamics(c)}
    if explicit is None:
        sc.settle, sc.settle_note = default_settle(list(gains.values()), duration)
    _warn_startup(traj, gains, robot)
    _warn_long_ramp(traj, duration)
    return sc


def _warn_long_ramp(traj: Trajectory, duration: float) -> None:
    """A UserWarning when a start-up ramp lasts the whole run: the reference never reaches
    the amplitude and frequency the file asks for (a default ramp of a very low frequency,
    or a ramp longer than meant)."""
    import warnings

    ramp = getattr(traj, "ramp", None)
    if isinstance(ramp, float) and ramp >= duration and getattr(traj, "task_space", None) is None:
        warnings.warn(f"trajectory.ramp = {ramp:.4g} s is not shorter than the run ({duration:g} "
                      "s): the reference is still being blended in from rest when the run ends, "
                      "so it never reaches the amplitude asked for; set a shorter ramp (0: none) "
                      "or a longer duration", UserWarning, stacklevel=3)


def _imposes_error_dynamics(ctl: Controller) -> bool:
    """Whether ``ctl`` imposes e'' + K_D e' + K_P e = 0 (TDE family, computed torque)."""
    from .controllers.baselines import ComputedTorque
    from .controllers.tde import TDEController

    return isinstance(ctl, (TDEController, ComputedTorque))


def _warn_startup(traj: Trajectory, gains: dict[str, tuple[Any, Any]], robot: Robot) -> None:
    """A UserWarning with the expected start-up transient when the reference starts moving."""
    import warnings

    worst: tuple[float, str, int] = (0.0, "", 0)
    for key, (kp, kd) in gains.items():
        peak = startup_transient(traj, kp, kd)
        j = int(np.argmax(peak))
        if peak[j] > worst[0]:
            worst = (float(peak[j]), key, j)
    if worst[0] > TRANSIENT_WARN:
        size, key, j = worst
        unit = "mm" if robot.joint_kinds[j] == "prismatic" else "mrad"
        v0 = float(start_state(traj)[0][j])
        warnings.warn(f"the reference starts moving (qdot_d(0) = {v0:.4g} on joint "
                      f"{robot.joint_names[j]}) while the robot starts at rest: expected start-up "
                      f"transient about {size * 1e3:.3g} {unit} ({key}'s K_P, K_D error dynamics); "
                      "start the reference at rest (sine, chirp: trajectory.ramp > 0) or keep it "
                      "out of the metrics with settle", UserWarning, stacklevel=3)


def load_scenario(name: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A bundled scenario by name or a TOML path, with optional dotted-key overrides."""
    s = check_field(Field("scenario", STRING, "name or path"),
                    str(name) if isinstance(name, Path) else name, "scenario")
    if s in bundled_scenarios():
        path = data_dir("scenarios") / f"{s}.toml"
    elif s.endswith(".toml") or Path(s).exists():
        path = Path(s)
    else:
        raise UnknownNameError("scenario", s, bundled_scenarios())
    spec = load_toml(path, "scenario file")
    with file_integers():  # in a file an integer is written as one (10, not 10.0)
        validate(SCENARIO_SCHEMA, spec)
    for key, value in (overrides or {}).items():
        apply_override(spec, key, value)
    return scenario_from_dict(spec, name=path.stem, base_dir=path.resolve().parent)


def apply_override(spec: dict, dotted: str, value: Any) -> None:
    """Set ``spec[a][b][c] = value`` for ``dotted = "a.b.c"`` (tables are created)."""
    parts = dotted.split(".")
    if not all(parts):
        raise ConfigError("--param", dotted, "a dotted key like controllers.tdcac.gamma")
    if parts[0] not in _TOP:
        raise ConfigError(f"--param {dotted}", value,
                          f"unknown top-level key {parts[0]!r}; allowed: {', '.join(sorted(_TOP))}")
    node = spec
    for p in parts[:-1]:
        nxt = node.get(p)
        if isinstance(nxt, str) and p == "robot":
            nxt = {"name": nxt}
        if nxt is None:
            nxt = {}
        if not isinstance(nxt, dict):
            raise ConfigError(f"--param {dotted}", value, f"{p!r} is not a table")
        node[p] = nxt
        node = nxt
    node[parts[-1]] = value
