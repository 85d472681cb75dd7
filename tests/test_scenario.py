"""tdcac_arm.scenario: dotted-key overrides, the bundled files left alone, controllers built
from the scenario (gain overrides, M_bar = "auto"), payload on the plant only."""

import copy

import numpy as np

import pytest

from tdcac_arm import ConfigError, UnknownNameError
from tdcac_arm._data import data_dir
from tdcac_arm.controllers import make_controller
from tdcac_arm.io import load_toml
from tdcac_arm.scenario import apply_override, bundled_scenarios, load_scenario, scenario_from_dict

from helpers import A_TRUE

MOTOR = {"robot": "linear_motor", "trajectory": "paper_decaying_sine", "duration": 0.1,
         "controllers": {"tdc": {"mbar": 0.3}, "tdcac": {"mbar": 0.3, "gamma": 10.0}}}


def test_apply_override_sets_dotted_keys_and_creates_tables():
    spec = {"duration": 8.0, "controllers": {"tdcac": {"mbar": 0.3, "gamma": 1333.0}}}
    apply_override(spec, "controllers.tdcac.gamma", 5.0)
    apply_override(spec, "controllers.tdc.kp", 50.0)  # a new table
    apply_override(spec, "sensor.noise_std", 1e-6)
    apply_override(spec, "duration", 0.5)
    assert spec == {"duration": 0.5, "sensor": {"noise_std": 1e-6},
                    "controllers": {"tdcac": {"mbar": 0.3, "gamma": 5.0}, "tdc": {"kp": 50.0}}}


def test_apply_override_turns_a_robot_name_into_a_table():
    spec = {"robot": "ur5"}
    apply_override(spec, "robot.friction.coulomb", 2.0)
    assert spec == {"robot": {"name": "ur5", "friction": {"coulomb": 2.0}}}


@pytest.mark.parametrize("key, needle", [
    ("bogus.key", "unknown top-level key 'bogus'"),
    ("nonsense", "unknown top-level key 'nonsense'"),
    ("controllers..gamma", "dotted key"),
    ("duration.x", "'duration' is not a table"),
])
def test_apply_override_errors_name_the_key(key, needle):
    spec = {"duration": 1.0}
    with pytest.raises(ConfigError) as info:
        apply_override(spec, key, 1.0)
    assert needle in str(info.value) and key in str(info.value)


def test_unknown_override_key_is_a_config_error_naming_it():
    with pytest.raises(ConfigError) as info:
        load_scenario("paper_linear_motor", {"durration": 1.0})
    assert "durration" in str(info.value)
    with pytest.raises(ConfigError) as info:  # a known table, an unknown key inside it
        load_scenario("paper_linear_motor", {"robot.mass": 3.0})
    assert "robot.mass" in str(info.value)


def test_overrides_do_not_change_the_bundled_file():
    path = data_dir("scenarios") / "paper_linear_motor.toml"
    before = path.read_bytes()
    spec_before = copy.deepcopy(load_toml(path))
    sc = load_scenario("paper_linear_motor", {"duration": 0.5, "controllers.tdcac.gamma": 5.0,
                                              "robot.friction.coulomb": 1.0})
    assert sc.duration == 0.5 and sc.controller("tdcac").gamma[0] == 5.0
    assert sc.robot.friction.coulomb[0] == 1.0
    assert path.read_bytes() == before and load_toml(path) == spec_before
    fresh = load_scenario("paper_linear_motor")
    assert fresh.duration == 8.0 and fresh.controller("tdcac").gamma[0] == 1333.0
    assert fresh.robot.friction.coulomb[0] == pytest.approx(2.6893)
    assert "paper_linear_motor" in bundled_scenarios()


def test_scenario_from_dict_leaves_its_argument_alone():
    spec = copy.deepcopy(MOTOR)
    spec["controllers"]["tdc"] = {"mbar": "auto", "mbar_scale": 0.5}
    kept = copy.deepcopy(spec)
    scenario_from_dict(spec).controller("tdc")
    assert spec == kept


def test_controller_with_gains_override_is_fresh_and_does_not_stick():
    sc = scenario_from_dict(MOTOR)
    a = sc.controller("tdcac", {"gamma": 100.0, "kp": 7.0})
    assert a.name == "tdcac" and a.gamma[0] == 100.0 and a.kp[0] == 7.0 and a.mbar[0] == 0.3
    b = sc.controller("tdcac")
    default = make_controller("tdcac", 1, mbar=0.3, gamma=10.0)
    assert b is not a and b.gamma[0] == 10.0 and b.kp[0] == default.kp[0] != 7.0
    assert sc.controller_specs["tdcac"] == {"mbar": 0.3, "gamma": 10.0}
    with pytest.raises(UnknownNameError, match="pid"):
        sc.controller("pid")
    with pytest.raises(ConfigError, match="controllers.tdcac"):
        sc.controller("tdcac", {"gamma": -1.0})


def test_mbar_auto_is_the_tuning_suggestion_on_the_nominal_robot():
    """On the motor, suggest_mbar(target) = (1 + target) M_u (see test_tuning.py), scaled by
    mbar_scale; a 1 kg payload changes the plant but not the nominal model."""
    spec = {**MOTOR, "payload": 1.0,
            "controllers": {"tdc": {"mbar": "auto", "mbar_scale": 0.5}, "tdcac": {"mbar": "auto"}}}
    sc = scenario_from_dict(spec)
    assert sc.controller("tdcac").mbar[0] == pytest.approx(1.9 * A_TRUE, rel=1e-8)
    assert sc.controller("tdc").mbar[0] == pytest.approx(0.5 * 1.9 * A_TRUE, rel=1e-8)
    assert sc.robot.mass_matrix(sc.robot.home)[0, 0] == pytest.approx(4.0)
    assert sc.nominal.mass_matrix(sc.nominal.home)[0, 0] == pytest.approx(3.0)
    low = scenario_from_dict({**spec, "tuning_target": 0.5})
    assert low.controller("tdcac").mbar[0] == pytest.approx(1.5 * A_TRUE, rel=1e-8)
    with pytest.raises(ConfigError, match="mbar_scale"):
        scenario_from_dict({**MOTOR, "controllers": {"tdc": {"mbar": 0.3, "mbar_scale": 2.0}}})


def test_controller_type_key_and_loop_settings():
    sc = scenario_from_dict({**MOTOR, "period": 5e-4, "substeps": 4, "seed": 3, "settle": 0.02,
                             "controllers": {"slow": {"type": "tdcac", "mbar": 0.3,
                                                      "gamma": 1.0}}})
    assert sc.controller_names == ["slow"] and sc.controller("slow").name == "tdcac"
    assert (sc.options.period, sc.options.substeps, sc.options.seed) == (5e-4, 4, 3)
    assert sc.settle == 0.02 and sc.window == 0.1
    r = sc.run()
    assert r.metadata["scenario"] == "scenario" and r.metadata["controller_key"] == "slow"
    assert len(r.t) == 200 and r.t[1] == pytest.approx(5e-4)
    assert r.metadata["options"]["period"] == 5e-4 and r.metadata["options"]["seed"] == 3


@pytest.mark.parametrize("name", bundled_scenarios())
def test_bundled_scenarios_pass_the_checks_across_keys(name):
    """Whole number of periods, reference below Nyquist, settle below the duration."""
    sc = load_scenario(name)
    periods = sc.duration / sc.options.period
    assert periods == pytest.approx(round(periods), abs=1e-9)
    assert sc.trajectory.max_frequency_hz < 0.5 / sc.options.period
    assert sc.settle < sc.duration


def test_defaults_come_from_the_schema():
    """An absent key takes the default that docs/scenarios.md shows."""
    from tdcac_arm.scenario import SCENARIO_SCHEMA

    defaults = {f.name: f.default for f in SCENARIO_SCHEMA.fields}
    sc = scenario_from_dict({k: v for k, v in MOTOR.items() if k != "duration"})
    assert sc.duration == defaults["duration"] == 10.0
    assert (sc.options.period, sc.options.substeps, sc.options.seed) == (
        defaults["period"], defaults["substeps"], defaults["seed"])
    assert (sc.window, sc.tuning_target) == (defaults["window"], defaults["tuning_target"])
    # settle: five time constants of s^2 + 20 s + 100 = (s + 10)^2 (default K_P, K_D): 0.5 s
    assert defaults["settle"] is None and sc.settle == pytest.approx(0.5, rel=1e-12)
    assert "5 time constants tau = 0.1 s" in sc.settle_note


def test_samples_file_is_found_beside_the_scenario_and_never_extrapolated(tmp_path, monkeypatch):
    """`file` is relative to the TOML naming it (not the current folder); a run longer than
    the file (its last sample at duration - period) is refused when the scenario loads."""
    from tdcac_arm.references.samples import write_csv

    t = np.linspace(0, 0.2, 21)
    write_csv(tmp_path / "log.csv", t, (0.001 * np.sin(10 * t))[:, None], ["slider"])
    text = ('robot = "linear_motor"\nduration = {d}\n[trajectory]\ntype = "samples"\n'
            'file = "log.csv"\n[controllers.tdc]\nmbar = 0.3\n')
    (tmp_path / "ok.toml").write_text(text.format(d=0.201))
    monkeypatch.chdir("/")
    with pytest.warns(UserWarning, match="starts moving"):  # the file starts at 0.01 m/s
        sc = load_scenario(str(tmp_path / "ok.toml"))
    r = sc.run("tdc")
    assert len(r.t) == 201 and r.t[-1] == pytest.approx(0.2)
    # at the file's times (every 10th sample) the reference is the file, bit for bit or nearly
    np.testing.assert_allclose(r.q_ref[::10, 0], 0.001 * np.sin(10 * t), rtol=0, atol=1e-15)
    (tmp_path / "long.toml").write_text(text.format(d=0.3))
    with pytest.raises(ConfigError, match=r"duration = 0.3 .*at most 0.201 s.*never extrapolated"):
        load_scenario(str(tmp_path / "long.toml"))  # refused before the start-up check


def test_explicit_settle_is_kept_and_the_default_is_stated():
    sc = scenario_from_dict({**MOTOR, "settle": 0.0})
    assert sc.settle == 0.0 and sc.settle_note == ""
    sc = scenario_from_dict({**MOTOR, "duration": 2.0})
    assert sc.settle == pytest.approx(0.5) and "default" in sc.settle_note


def test_scenario_joint_limits_key_switches_the_hard_stops():
    """An unstable TDC (mbar far above the motor's inertia) drives the mover into its
    +-0.15 m rail: with the default hard stops it stays on the rail, with
    ``joint_limits = false`` it passes it and the run is a divergence."""
    from helpers import MOTOR_SCENARIO

    base = {**MOTOR_SCENARIO, "duration": 0.5, "error_bound": 10.0,
            "controllers": {"tdc": {"mbar": 7.0}},
            "robot": {"name": "linear_motor", "actuator": {"voltage_limit": float("inf")}}}
    held = scenario_from_dict(base).run("tdc")
    assert held.diverged is None and np.abs(held.q).max() <= 0.15
    free = scenario_from_dict({**base, "joint_limits": False}).run("tdc")
    assert free.diverged is not None and "joint limits" in free.diverged.reason
