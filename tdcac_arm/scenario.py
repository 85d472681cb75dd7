"""Scenario files (TOML): robot, controllers, trajectory, loop settings, payload, outputs.

A scenario is parsed into a validated :class:`Scenario`; every unknown key or bad value
raises a ConfigError naming the dotted key and the value. Bundled scenarios live in
``scenarios/<name>.toml`` and are found by name. Example::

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
from .simulation import SimOptions, simulate
from .trajectory import Trajectory, check_within_limits, load_trajectory, trajectory_from_dict

__all__ = ["Scenario", "load_scenario", "scenario_from_dict", "apply_override", "bundled_scenarios"]

_TOP = {"name", "description", "robot", "trajectory", "controllers", "duration", "period",
        "substeps", "seed", "payload", "payload_com", "sensor", "settle", "window", "outputs",
        "friction", "error_bound", "tuning_target", "velocity_cutoff", "acceleration_cutoff"}
_ROBOT = {"name", "armature", "friction", "sensor", "actuator"}
_OUTPUTS = {"plots", "animation", "csv"}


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
        kind = gains.pop("type", name)
        if kind not in CONTROLLERS:
            raise UnknownNameError("controller", kind, CONTROLLERS)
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


def _check_keys(d: dict, allowed: set[str], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise ConfigError(f"{where}{k}", d[k], f"unknown key; allowed: {', '.join(sorted(allowed))}")


def scenario_from_dict(spec: dict, name: str = "scenario") -> Scenario:
    """Validate a scenario dict (as read from TOML)."""
    spec = copy.deepcopy(spec)
    _check_keys(spec, _TOP, "")
    name = str(spec.get("name", name))
    rspec = spec.get("robot")
    if rspec is None:
        raise ConfigError("robot", None, "a scenario needs a robot (a name, a path or a table)")
    if isinstance(rspec, str):
        rspec = {"name": rspec}
    if not isinstance(rspec, dict):
        raise ConfigError("robot", rspec, "a robot name or a table")
    _check_keys(rspec, _ROBOT, "robot.")
    if "name" not in rspec:
        raise ConfigError("robot.name", None, "the robot table needs a name")
    nominal = Robot.load(rspec["name"])
    overrides = {k: rspec[k] for k in ("armature", "friction", "actuator") if k in rspec}
    for where, table in (("robot.sensor", rspec.get("sensor", {})),
                         ("sensor", spec.get("sensor", {})), ("outputs", spec.get("outputs", {}))):
        if not isinstance(table, dict):
            raise ConfigError(where, table, "a table")
    enc = dict(rspec.get("sensor", {}))
    enc.update(spec.get("sensor", {}))
    if enc:
        overrides["encoder"] = enc
    try:
        nominal = nominal.with_params(**overrides) if overrides else nominal
    except ConfigError as exc:
        raise ConfigError(f"robot.{exc.field}", exc.value, exc.allowed) from None
    payload = spec.get("payload", 0.0)
    try:
        robot = nominal.with_params(payload=payload, payload_com=spec.get("payload_com", (0, 0, 0)))
    except ConfigError as exc:
        raise ConfigError(exc.field, exc.value, exc.allowed) from None
    tspec = spec.get("trajectory")
    if tspec is None:
        raise ConfigError("trajectory", None, "a scenario needs a trajectory (a name or a table)")
    traj = (load_trajectory(tspec, robot.n) if isinstance(tspec, str)
            else trajectory_from_dict(tspec, robot.n) if isinstance(tspec, dict)
            else None)
    if traj is None:
        raise ConfigError("trajectory", tspec, "a trajectory name or a table with `type`")
    check_within_limits(traj, robot.lower, robot.upper, robot.joint_names)
    ctls = spec.get("controllers")
    if not isinstance(ctls, dict) or not ctls:
        raise ConfigError("controllers", ctls, "a table of at least one controller, e.g. "
                          "[controllers.tdcac] with its gains")
    for key, gains in ctls.items():
        if not isinstance(gains, dict):
            raise ConfigError(f"controllers.{key}", gains, "a table of gains")
        kind = gains.get("type", key)
        if kind not in CONTROLLERS:
            raise UnknownNameError("controller", str(kind), CONTROLLERS)
    if not isinstance(spec.get("friction", True), bool):
        raise ConfigError("friction", spec["friction"], "true or false (run without friction)")
    try:
        opts = SimOptions(period=spec.get("period", 1e-3), substeps=spec.get("substeps", 10),
                          seed=spec.get("seed", 0), error_bound=spec.get("error_bound", 1.0),
                          friction=spec.get("friction", True),
                          velocity_cutoff=spec.get("velocity_cutoff"),
                          acceleration_cutoff=spec.get("acceleration_cutoff"))
    except ConfigError as exc:
        raise ConfigError(exc.field, exc.value, exc.allowed) from None
    from ._params import positive_float

    duration = positive_float("duration", spec.get("duration", 10.0))
    settle = positive_float("settle", spec.get("settle", 0.0), strict=False)
    window = positive_float("window", spec.get("window", 0.1))
    outputs = dict(spec.get("outputs", {}))
    _check_keys(outputs, _OUTPUTS, "outputs.")
    target = spec.get("tuning_target", 0.9)
    if not isinstance(target, (int, float)) or not 0 < target < 1:
        raise ConfigError("tuning_target", target, "a number in (0, 1)")
    sc = Scenario(name, spec, robot, nominal, traj, dict(ctls), duration, opts, settle, window,
                  outputs, float(target))
    for key in ctls:  # build every controller once so bad gains fail now, not mid-run
        sc.controller(key)
    return sc


def load_scenario(name: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """A bundled scenario by name or a TOML path, with optional dotted-key overrides."""
    s = str(name)
    if s in bundled_scenarios():
        path = data_dir("scenarios") / f"{s}.toml"
    elif s.endswith(".toml") or Path(s).exists():
        path = Path(s)
    else:
        raise UnknownNameError("scenario", s, bundled_scenarios())
    spec = load_toml(path, "scenario file")
    for key, value in (overrides or {}).items():
        apply_override(spec, key, value)
    return scenario_from_dict(spec, name=path.stem)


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
