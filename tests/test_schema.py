"""tdcac_arm.schema and the schemas of scenario, robot and trajectory files: types and ranges
at the boundary, names that become file names, the checks across keys, the generated
reference (docs/scenarios.md) and a Hypothesis attack on every field derived from the schemas.
"""

import copy
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import tomlkit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdcac_arm import ConfigError, FormatError, Robot, ShapeError, TdcacError, UnknownNameError
from tdcac_arm._params import per_joint, positive_float, positive_int
from tdcac_arm.robot_loading import ROBOT_FILE_SCHEMA
from tdcac_arm.scenario import (MAX_PLANT_STEPS, MAX_SAMPLES, SCENARIO_SCHEMA, load_scenario,
                                scenario_from_dict)
from tdcac_arm.schema import (BOOLEAN, IDENTIFIER, INTEGER, JOINTS, NAME_OR_TABLE, NUMBER, NUMBERS,
                              STRING, STRINGS, TABLE, TABLES, reference_markdown, walk)
from tdcac_arm.trajectory import TRAJECTORY_SCHEMA, load_trajectory, trajectory_from_dict

from helpers import MOTOR_SCENARIO

ROOT = Path(__file__).resolve().parent.parent
MOTOR_URDF = str(ROOT / "robots" / "linear_motor.urdf")
SINE = {"type": "decaying_sine", "amplitude": 0.01, "frequency_hz": 0.25}
QUINTIC = {"type": "quintic", "start": 0.0, "goal": 0.01, "duration": 0.05}


def scen(**changes):
    return lambda _tmp: scenario_from_dict({**copy.deepcopy(MOTOR_SCENARIO), **changes})


def ctl(gains, key="tdc"):
    return scen(controllers={key: gains})


def robot_table(**tables):
    return scen(robot={"name": "linear_motor", **tables})


def robot_file(text, bom=False):
    def load(tmp):
        p = tmp / "r.toml"
        p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
        return Robot.from_toml(p)
    return load


def motor_file(extra=""):
    return robot_file(f'urdf = "{MOTOR_URDF}"\n{extra}')


def traj(**spec):
    return lambda _tmp: trajectory_from_dict(spec, 1)


# case -> (call, error type, text the message must contain: the field, often more)
CASES = {
    # a boolean is not a number, a string is not a number
    "payload_bool": (scen(payload=True), ConfigError, "payload"),
    "duration_bool": (scen(duration=True), ConfigError, "duration"),
    "seed_bool": (scen(seed=False), ConfigError, "seed"),
    "substeps_text": (scen(substeps="10"), ConfigError, "substeps"),
    "mbar_scale_text": (ctl({"mbar": "auto", "mbar_scale": "half"}), ConfigError,
                        "controllers.tdc.mbar_scale"),
    "gain_bool": (ctl({"mbar": True}), ConfigError, "controllers.tdc.mbar"),
    "gain_text_number": (ctl({"mbar": "0.3"}), ConfigError, "controllers.tdc.mbar"),
    "gain_list_of_bool": (ctl({"mbar": 0.3, "kp": [True]}), ConfigError, "controllers.tdc.kp[0]"),
    "gain_nested_list": (ctl({"mbar": [[0.3]]}), ConfigError, "controllers.tdc.mbar[0]"),
    "gain_table": (ctl({"mbar": {"a": 1}}), ConfigError, "controllers.tdc.mbar"),
    "friction_level_bool": (robot_table(friction={"coulomb": True}), ConfigError,
                            "robot.friction.coulomb"),
    "armature_text": (robot_table(armature="1"), ConfigError, "robot.armature"),
    "sensor_delay_bool": (scen(sensor={"delay": True}), ConfigError, "sensor.delay"),
    "amplitude_text": (traj(**{**SINE, "amplitude": "0.01"}), ConfigError, "trajectory.amplitude"),
    "quintic_duration_bool": (traj(**{**QUINTIC, "duration": True}), ConfigError,
                              "trajectory.duration"),
    "payload_com_text": (scen(payload=1.0, payload_com=[0, 0, "x"]), ConfigError, "payload_com[2]"),
    "payload_com_length": (scen(payload_com=[0, 0]), ConfigError, "payload_com"),
    # a list (or a number) is not a string, a number is not a table, a string is not a boolean
    "controller_type_list": (ctl({"type": ["tdc"], "mbar": 0.3}, "x"), ConfigError,
                             "controllers.x.type"),
    "robot_number": (scen(robot=5), ConfigError, "robot"),
    "robot_name_number": (scen(robot={"name": 5}), ConfigError, "robot.name"),
    "trajectory_number": (scen(trajectory=5), ConfigError, "trajectory"),
    "trajectory_type_number": (traj(type=5), ConfigError, "trajectory.type"),
    "scenario_name_list": (scen(name=["a"]), ConfigError, "name"),
    "controllers_list": (scen(controllers=["tdc"]), ConfigError, "controllers"),
    "controller_gains_number": (scen(controllers={"tdc": 1.0}), ConfigError, "controllers.tdc"),
    "sensor_list": (scen(sensor=[1]), ConfigError, "sensor"),
    "plots_text": (scen(outputs={"plots": "no"}), ConfigError, "outputs.plots"),
    "animation_number": (scen(outputs={"animation": 0}), ConfigError, "outputs.animation"),
    "friction_flag_number": (scen(friction=0), ConfigError, "friction"),
    "friction_compensation_text": (ctl({"friction_compensation": "no"}, "computed_torque"),
                                   ConfigError, "controllers.computed_torque.friction_compensation"),
    "ct_model_unknown": (ctl({"model": "perfect"}, "computed_torque"), ConfigError,
                         "controllers.computed_torque.model"),
    "outputs_csv_text": (scen(outputs={"csv": "false"}), ConfigError, "outputs.csv"),
    "outputs_unknown_key": (scen(outputs={"pdf": True}), ConfigError,
                            "outputs.pdf = True is invalid: unknown outputs key"),
    "scenario_not_table": (lambda t: scenario_from_dict([1]), ConfigError, "scenario"),
    "trajectory_not_table": (lambda t: trajectory_from_dict([1], 1), ConfigError, "trajectory"),
    "unknown_controller_type": (ctl({"mbar": 1.0}, "nope"), UnknownNameError, "controllers.nope.type"),
    "missing_required_gain": (ctl({"kd": 1.0}, "pid"), ConfigError, "controllers.pid.kp"),
    "missing_frequency": (traj(type="decaying_sine", amplitude=0.01), ConfigError,
                          "trajectory.frequency_hz"),
    # robot files
    "robot_file_urdf_number": (robot_file("urdf = 5\n"), ConfigError, "r.toml: urdf"),
    "robot_file_home_text": (motor_file('home = "zero"\n'), ConfigError, "r.toml: home"),
    "robot_file_home_nan": (motor_file("home = [nan]\n"), ConfigError, "r.toml: home[0]"),
    "robot_file_friction_number": (motor_file("friction = 5\n"), ConfigError, "r.toml: friction"),
    "robot_file_locked_text": (motor_file('locked_joints = "j1"\n'), ConfigError,
                               "r.toml: locked_joints"),
    "robot_file_package_dir_number": (motor_file("package_dirs = [1]\n"), ConfigError,
                                      "r.toml: package_dirs[0]"),
    "robot_file_actuator_type_list": (motor_file('[actuator]\ntype = ["torque"]\n'), ConfigError,
                                      "r.toml: actuator.type"),
    "robot_file_erd_number": (robot_file("example_robot_data = 3\n"), ConfigError,
                              "r.toml: example_robot_data"),
    "robot_file_counts_zero": (motor_file("[sensor]\ncounts_per_rev = 0\n"), ConfigError,
                               "r.toml: sensor.counts_per_rev"),
    "robot_file_voltage_negative": (motor_file('[actuator]\ntype = "dc_motor"\ntorque_constant = 1\n'
                                               "resistance = 1\nback_emf = 1\nvoltage_limit = -1\n"),
                                    ConfigError, "r.toml: actuator.voltage_limit"),
    "robot_api_home_text": (lambda t: Robot.from_urdf(MOTOR_URDF, home="zero"), ConfigError, "home"),
    "robot_file_bom_then_garbage": (robot_file("x = [", bom=True), FormatError, "r.toml"),
    # finiteness and ranges
    "payload_nan": (scen(payload=float("nan")), ConfigError, "payload"),
    "payload_absurd": (scen(payload=1e5), ConfigError, "payload"),
    "error_bound_inf": (scen(error_bound=float("inf")), ConfigError, "error_bound"),
    "gain_inf": (ctl({"mbar": 0.3, "kp": float("inf")}), ConfigError, "controllers.tdc.kp"),
    "frequency_negative": (traj(**{**SINE, "frequency_hz": -1.0}), ConfigError,
                           "trajectory.frequency_hz"),
    "amplitude_absurd": (traj(**{**SINE, "amplitude": 1e300}), ConfigError, "trajectory.amplitude"),
    "tuning_target_one": (scen(tuning_target=1.0), ConfigError, "tuning_target"),
    "seed_huge": (scen(seed=2**64), ConfigError, "seed"),
    "substeps_fraction": (scen(substeps=2.5), ConfigError, "substeps"),
    # absurd sizes, refused up front
    "period_subnormal": (scen(period=5e-324), ConfigError, "period"),
    "period_too_long": (scen(period=2.0, duration=4.0), ConfigError, "period"),
    "duration_huge": (scen(duration=1.7e308), ConfigError, "duration"),
    "sensor_delay_absurd": (scen(sensor={"delay": 1e10}), ConfigError, "sensor.delay"),
    "too_many_samples": (scen(duration=1e6, period=1e-3), ConfigError, "at most 1e8 samples"),
    "too_many_plant_steps": (scen(duration=1e4, substeps=1000), ConfigError, "substeps"),
    "too_many_joints_in_list": (ctl({"mbar": [0.3] * 1001}), ConfigError, "controllers.tdc.mbar"),
    "string_too_long": (scen(robot="x" * 5000), ConfigError, "robot"),
    # checks across keys
    "duration_not_whole_periods": (scen(duration=0.10049), ConfigError,
                                   "nearest valid durations: 0.1, 0.101 s"),
    "duration_below_one_period": (scen(duration=4e-4), ConfigError, "nearest valid durations: 0.001"),
    "settle_beyond_duration": (scen(settle=0.2), ConfigError, "settle"),
    "settle_equal_duration": (scen(settle=0.1), ConfigError, "settle"),
    "sensor_delay_beyond_run": (scen(sensor={"delay": 100}), ConfigError, "sensor.delay"),
    "nyquist_sine": (scen(trajectory={**SINE, "amplitude": 0.001, "frequency_hz": 1000.0}),
                     ConfigError, "trajectory.frequency_hz"),
    "nyquist_exactly": (scen(trajectory={**SINE, "amplitude": 0.001, "frequency_hz": 500.0}),
                        ConfigError, "Nyquist"),
    "nyquist_quintic": (scen(trajectory={**QUINTIC, "duration": 0.0015}), ConfigError,
                        "trajectory.duration"),
    "mbar_scale_without_auto": (ctl({"mbar": 0.3, "mbar_scale": 0.5}), ConfigError,
                                "controllers.tdc.mbar_scale"),
    # names that become file names
    "key_path_escape": (ctl({"type": "tdc", "mbar": 0.3}, "x/../../../escaped"), ConfigError,
                        "controllers key"),
    "key_300_characters": (ctl({"type": "tdc", "mbar": 0.3}, "a" * 300), ConfigError,
                           "controllers key"),
    "key_nul": (ctl({"type": "tdc", "mbar": 0.3}, "a\x00b"), ConfigError, "controllers key"),
    "key_empty": (ctl({"type": "tdc", "mbar": 0.3}, ""), ConfigError, "controllers key"),
    "key_dot": (ctl({"type": "tdc", "mbar": 0.3}, "a.b"), ConfigError, "controllers key"),
    "key_leading_digit": (ctl({"type": "tdc", "mbar": 0.3}, "1tdc"), ConfigError, "controllers key"),
    "key_space": (ctl({"type": "tdc", "mbar": 0.3}, "my tdc"), ConfigError, "controllers key"),
    "key_non_ascii": (ctl({"type": "tdc", "mbar": 0.3}, "tdc\u00e9"), ConfigError, "controllers key"),
    "key_backslash": (ctl({"type": "tdc", "mbar": 0.3}, "a\\b"), ConfigError, "controllers key"),
    "robot_name_nul": (scen(robot="linear\x00motor"), ConfigError, "robot"),
    "trajectory_name_nul": (scen(trajectory="a\x00.toml"), ConfigError, "trajectory"),
    "scenario_name_nul": (lambda t: load_scenario("a\x00.toml"), ConfigError, "scenario"),
    "trajectory_api_name_number": (lambda t: load_trajectory(5, 1), ConfigError, "trajectory"),
    # the Python API below the files: booleans and strings are not numbers there either
    "per_joint_bool": (lambda t: per_joint("friction.coulomb", True, 1), ConfigError,
                       "friction.coulomb"),
    "per_joint_text": (lambda t: per_joint("friction.coulomb", "5", 1), ConfigError,
                       "friction.coulomb"),
    "per_joint_bool_array": (lambda t: per_joint("armature", np.array([True]), 1), ConfigError,
                             "armature"),
    "per_joint_huge_int": (lambda t: per_joint("armature", 10**400, 1), ConfigError, "armature"),
    "per_joint_length": (lambda t: per_joint("armature", [1.0, 2.0], 3), ShapeError, "armature"),
    "positive_float_bool": (lambda t: positive_float("duration", True), ConfigError, "duration"),
    "positive_float_text": (lambda t: positive_float("duration", "1"), ConfigError, "duration"),
    "positive_int_cap": (lambda t: positive_int("samples", 10**10, max_value=10**6), ConfigError,
                         "samples"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_names_the_field(case, tmp_path):
    fn, exc, needle = CASES[case]
    with pytest.raises(exc) as info:
        fn(tmp_path)
    assert isinstance(info.value, TdcacError)
    assert needle in str(info.value), str(info.value)


def test_gain_overrides_get_the_file_checks():
    sc = scenario_from_dict(MOTOR_SCENARIO)
    assert sc.controller("tdc", {"kp": 50}).kp[0] == 50.0
    for bad in ({"kp": True}, {"kp": "50"}, {"kq": 1.0}, {"kp": float("nan")}):
        with pytest.raises(ConfigError, match="controllers.tdc.k"):
            sc.controller("tdc", bad)


def test_valid_edges_are_accepted():
    """What the schema allows loads (edges included), with integral floats as integers."""
    sc = scenario_from_dict({**MOTOR_SCENARIO, "period": 5e-4, "duration": 0.1, "seed": 3.0,
                             "substeps": 4.0, "settle": 0.0999, "payload": 0,
                             "sensor": {"delay": 199}, "outputs": {"plots": False, "csv": False},
                             "controllers": {"Fast_tdc-2": {"type": "tdc", "mbar": [0.3]}}})
    assert (sc.options.seed, sc.options.substeps) == (3, 4) and type(sc.options.seed) is int
    assert sc.controller_names == ["Fast_tdc-2"] and sc.outputs == {"plots": False, "csv": False}
    assert sc.robot.encoder.delay == 199
    key = "k" + "x" * 63  # 64 characters: the longest key
    assert scenario_from_dict({**MOTOR_SCENARIO, "controllers": {key: {"type": "tdc", "mbar": 1}}})
    ok = scenario_from_dict({**MOTOR_SCENARIO, "trajectory": {**SINE, "frequency_hz": 499.0,
                                                              "amplitude": 1e-4}})
    assert ok.trajectory.max_frequency_hz == 499.0


def test_utf8_bom_is_accepted_in_every_file_kind(tmp_path):
    bom = b"\xef\xbb\xbf"
    traj_path = tmp_path / "t.toml"
    traj_path.write_bytes(bom + b'type = "decaying_sine"\namplitude = 0.01\nfrequency_hz = 0.25\n')
    assert load_trajectory(str(traj_path), 1).max_frequency_hz == 0.25
    robot_path = tmp_path / "r.toml"
    robot_path.write_bytes(bom + f'urdf = "{MOTOR_URDF}"\n'.encode())
    assert Robot.from_toml(robot_path).n == 1
    sc_path = tmp_path / "s.toml"
    sc_path.write_bytes(bom + tomlkit.dumps({**MOTOR_SCENARIO, "robot": str(robot_path),
                                             "trajectory": str(traj_path)}).encode())
    assert load_scenario(sc_path).controller_names == ["tdc"]


def test_reference_doc_is_in_sync_with_the_schemas():
    """docs/scenarios.md is generated: `python -m tdcac_arm.schema > docs/scenarios.md`."""
    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert doc == reference_markdown(), "docs/scenarios.md is stale: regenerate it"
    for schema in (SCENARIO_SCHEMA, ROBOT_FILE_SCHEMA, TRAJECTORY_SCHEMA):
        for path, f, _ in walk(schema):
            assert f"`{path}`" in doc and f.doc


# ------------------------------------------------------------------ Hypothesis attack
def _leaves(schema):
    return [(path, f, variant) for path, f, variant in walk(schema)]


def _is_number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type_ok(f, v):
    """Whether ``v`` has the kind ``f`` asks for (ranges aside); written apart from the
    schema code so the test does not grade it with itself."""
    if f.kind == NUMBER:
        return _is_number(v)
    if f.kind == INTEGER:
        return _is_number(v) and (isinstance(v, int) or float(v).is_integer())
    if f.kind == BOOLEAN:
        return isinstance(v, bool)
    if f.kind == STRING:
        return isinstance(v, str)
    if f.kind == JOINTS:
        return (_is_number(v) or v in f.special
                or (isinstance(v, list) and len(v) > 0 and all(map(_is_number, v))))
    if f.kind == NUMBERS:
        return isinstance(v, list) and all(map(_is_number, v))
    if f.kind == STRINGS:
        return isinstance(v, list) and all(isinstance(x, str) for x in v)
    if f.kind in (TABLE, TABLES):
        return isinstance(v, dict)
    if f.kind == NAME_OR_TABLE:
        return isinstance(v, (str, dict))
    raise AssertionError(f.kind)


def _out_of_range(f, v):
    """A number (or list element) outside the field's declared range or not finite."""
    values = v if isinstance(v, list) else [v]
    for x in values:
        if not _is_number(x):
            continue
        try:
            x = float(x)
        except OverflowError:
            return True
        if math.isnan(x) or (math.isinf(x) and not (f.allow_inf and x > 0)):
            return True
        if f.lo is not None and (x <= f.lo if f.lo_open else x < f.lo):
            return True
        if f.hi is not None and not math.isinf(x) and (x >= f.hi if f.hi_open else x > f.hi):
            return True
    return False


EXTREMES = [0, -1, 1, 0.0, -0.0, 5e-324, -5e-324, 1e-12, 1.7e308, -1.7e308, 1e10, -1e10,
            2**63 - 1, -(2**63), 2**64, 10**400, float("nan"), float("inf"), float("-inf")]
WRONG_TYPES = st.one_of(
    st.booleans(), st.none(), st.sampled_from(["", "auto", "no", "1", "nan", "a\x00b", "x" * 5000]),
    st.text(max_size=4), st.lists(st.booleans(), min_size=1, max_size=2),
    st.lists(st.text(max_size=2), min_size=1, max_size=2), st.just([]), st.just([[1.0]]),
    st.dictionaries(st.sampled_from(["a", "name", "type"]), st.integers(-2, 2), max_size=2))


def values_for(f):
    """Wrong types and extreme values for one field, with its own range edges."""
    edges = [b for b in (f.lo, f.hi) if b is not None]
    near = [x for b in edges for x in (b, math.nextafter(b, -math.inf), math.nextafter(b, math.inf),
                                       b * 10 + 1)]
    numbers = st.sampled_from(EXTREMES + near)
    return st.one_of(numbers, WRONG_TYPES, st.lists(numbers, min_size=1, max_size=3))


def _set(doc, path, value):
    parts = path.replace("<key>", "c").split(".")
    node = doc
    for p in parts[:-1]:
        node = node[p]
    node[parts[-1]] = value


def _scenario_base(path, variant):
    doc = {**copy.deepcopy(MOTOR_SCENARIO), "robot": {"name": "linear_motor"}}
    tag = variant.split(" = ")[1] if variant else None
    if path.startswith("trajectory."):
        doc["trajectory"] = dict(QUINTIC if tag == "quintic" else SINE)
    if path.startswith("controllers."):
        kind = tag or "tdc"
        doc["controllers"] = {"c": {"type": kind, **({"kp": 100.0} if kind == "pid" else {}),
                                    **({"mbar": 0.3} if kind.startswith("tdc") else {})}}
    for table in ("friction", "sensor", "actuator"):
        if path.startswith(f"robot.{table}."):
            doc["robot"][table] = {}
    if path.startswith(("sensor.", "outputs.")):
        doc[path.split(".")[0]] = {}
    return doc


def _expect(f, value, load):
    try:
        load()
    except TdcacError:
        return
    assert _type_ok(f, value), f"accepted a wrong type: {value!r}"
    assert not _out_of_range(f, value), f"accepted a value outside the range: {value!r}"


FAST = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FAST
@given(st.sampled_from(_leaves(SCENARIO_SCHEMA)).flatmap(
    lambda leaf: st.tuples(st.just(leaf), values_for(leaf[1]))))
def test_every_scenario_field_rejects_wrong_types_and_extremes(case):
    (path, f, variant), value = case
    doc = _scenario_base(path, variant)
    _set(doc, path, value)
    _expect(f, value, lambda: scenario_from_dict(doc))


@FAST
@given(st.sampled_from(_leaves(TRAJECTORY_SCHEMA)).flatmap(
    lambda leaf: st.tuples(st.just(leaf), values_for(leaf[1]))))
def test_every_trajectory_field_rejects_wrong_types_and_extremes(case):
    (path, f, variant), value = case
    doc = dict(QUINTIC if variant.endswith("quintic") else SINE)
    doc[path] = value
    _expect(f, value, lambda: trajectory_from_dict(doc, 1))


def _robot_base(path):
    doc = {"urdf": MOTOR_URDF}
    if path.startswith("actuator."):
        doc["actuator"] = ({"type": "torque"} if path in ("actuator.limit", "actuator.unit") else
                           {"type": "dc_motor", "torque_constant": 16.0, "resistance": 15.2,
                            "back_emf": 16.0})
    elif path.startswith(("friction.", "sensor.")):
        doc[path.split(".")[0]] = {}
    if path == "example_robot_data":
        del doc["urdf"]
    return doc


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_leaves(ROBOT_FILE_SCHEMA)).flatmap(
    lambda leaf: st.tuples(st.just(leaf), values_for(leaf[1]).filter(lambda v: v is not None))))
def test_every_robot_file_field_rejects_wrong_types_and_extremes(case):
    (path, f, _), value = case
    doc = _robot_base(path)
    _set(doc, path, value)
    try:
        text = tomlkit.dumps(doc)
    except Exception:  # noqa: BLE001 (a value TOML cannot hold never reaches the loader)
        return
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "r.toml"
        p.write_text(text, encoding="utf-8")
        _expect(f, value, lambda: Robot.from_toml(p))


@settings(max_examples=100, deadline=None)
@given(st.one_of(st.text(max_size=70), st.from_regex(IDENTIFIER, fullmatch=True)))
def test_controller_keys_are_accepted_only_as_safe_file_names(key):
    try:
        sc = scenario_from_dict({**MOTOR_SCENARIO, "controllers": {key: {"type": "tdc", "mbar": 1}}})
    except ConfigError as exc:
        assert "controllers" in exc.field
        return
    assert re.fullmatch(IDENTIFIER, key) and sc.controller_names == [key]
    assert Path(f"result_{key}.npz").name == f"result_{key}.npz" and "." not in key


def test_caps_are_what_the_docs_say():
    assert (MAX_SAMPLES, MAX_PLANT_STEPS) == (10**8, 10**9)
    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert "at most 1e8 samples" in doc and "at most 1e9 plant steps" in doc
