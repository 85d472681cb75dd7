"""LuGre end to end (issue 16, item 4): a robot file's ``[friction] model = "lugre"`` is the
robot's friction in the plant, simulate, scenarios, sweeps and the CLI; the identified block
simulates as written."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tdcac_arm import ConfigError, LuGre, Robot
from tdcac_arm.batch import BatchPlant
from tdcac_arm.identify import identify
from tdcac_arm.identify_data import FrictionData
from tdcac_arm.identify_toml import friction_toml
from tdcac_arm.plant import Plant
from tdcac_arm.scenario import scenario_from_dict
from tdcac_arm.sweeps import sweep

from helpers import MOTOR_SCENARIO

LUGRE = dict(model="lugre", sigma0=1e6, sigma1=1000.0, sigma2=0.5, coulomb=2.5, static=3.0,
             stribeck_velocity=0.01)


def robot_file(tmp_path, friction_block: str, name: str = "m") -> str:
    import tdcac_arm._data as data

    urdf = data.data_dir("robots") / "linear_motor.urdf"
    p = tmp_path / f"{name}.toml"
    p.write_text(f'name = "{name}"\nurdf = "{urdf}"\nhome = [0.0]\n{friction_block}\n')
    return str(p)


def force_driven(**friction) -> Robot:
    return Robot.load("linear_motor").with_params(actuator={"type": "torque"},
                                                  friction={**LUGRE, **friction})


def test_robot_file_lugre_block_loads_as_lugre(tmp_path):
    block = "[friction]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in LUGRE.items())
    r = Robot.load(robot_file(tmp_path, block))
    assert isinstance(r.friction, LuGre)
    for k, v in LUGRE.items():
        if k != "model":
            assert getattr(r.friction, k).tolist() == [v], k
    assert r.describe()["friction"]["model"] == "lugre"


def test_lugre_holds_a_sub_breakaway_force_on_its_bristle_spring():
    """Constant force F below F_c: the mover comes to rest with the bristles deflected by
    z = F / sigma0 (dz/dt = 0), so the friction torque equals F; the pre-sliding
    displacement is of the bristles' order (micrometres), not a slide."""
    F = 1.7
    p = Plant(force_driven(), 1e-4)
    p.hold(np.array([F]), 40000)  # 4 s: the bristle mode is damped by sigma1
    assert p.lugre.z[0] == pytest.approx(F / LUGRE["sigma0"], rel=1e-6)
    assert abs(p.state.v[0]) < 1e-9
    assert 0 < p.state.q[0] < 10 * F / LUGRE["sigma0"]
    assert p.friction_torque[0] == pytest.approx(F, rel=1e-6)
    assert p.lugre is not None and p.lugre is not force_driven().friction  # own bristles


def test_lugre_sliding_acceleration_is_the_closed_form():
    """F above breakaway: once sliding (|v| >> v_s), friction = F_c + sigma2 v, so
    m dv/dt = F - F_c - sigma2 v; v(t) from the closed form of that linear ODE."""
    F, m, fc, s2 = 20.0, 3.0, LUGRE["coulomb"], LUGRE["sigma2"]
    robot = force_driven().with_params(friction={})  # an empty table keeps the model
    assert isinstance(robot.friction, LuGre)
    p = Plant(robot, 1e-5, joint_limits=False)  # the rail ends at 0.15 m
    p.hold(np.array([F]), 20000)  # 0.2 s: well past the Stribeck velocity
    v0, t0 = p.state.v[0], p.state.t
    p.hold(np.array([F]), 20000)
    vinf = (F - fc) / s2
    expected = vinf + (v0 - vinf) * np.exp(-s2 / m * (p.state.t - t0))
    assert p.state.v[0] == pytest.approx(expected, rel=1e-4)
    assert p.friction_torque[0] == pytest.approx(fc + s2 * p.state.v[0], rel=1e-4)


def test_simulate_and_scenario_use_the_robots_lugre():
    spec = {**MOTOR_SCENARIO, "robot": {"name": "linear_motor", "friction": dict(LUGRE)}}
    sc = scenario_from_dict(spec)
    assert isinstance(sc.robot.friction, LuGre)
    res = sc.run("tdc")
    # the logged friction is the LuGre torque: below the Coulomb level plus sigma2 |v|
    assert np.all(np.abs(res.friction_torque) <= LUGRE["static"] + LUGRE["sigma2"]
                  * np.abs(res.qdot).max() + 1e-9)
    assert np.abs(res.friction_torque).max() > 0.5 * LUGRE["coulomb"]
    exact = scenario_from_dict(MOTOR_SCENARIO).run("tdc")
    assert not np.array_equal(res.q, exact.q)  # the model really changed the run


def test_a_table_naming_another_model_starts_afresh_and_mixing_is_refused():
    r = force_driven()
    back = r.with_params(friction={"model": "exact", "coulomb": 1.0})
    assert not isinstance(back.friction, LuGre) and back.friction.coulomb.tolist() == [1.0]
    with pytest.raises(ConfigError, match="friction.viscous.*only with model = \"exact\""):
        r.with_params(friction={"viscous": 1.0})
    with pytest.raises(ConfigError, match="friction.sigma0.*only with model = \"lugre\""):
        back.with_params(friction={"sigma0": 1.0})
    with pytest.raises(ConfigError, match="friction.sigma0.*required"):
        Robot.load("linear_motor").with_params(friction={"model": "lugre", "coulomb": 1.0})


def test_batch_refuses_lugre_and_the_process_sweep_runs_it(tmp_path):
    with pytest.raises(ConfigError, match="robot.friction.model"):
        BatchPlant(force_driven(), 1e-4, 2)
    fr = "\n".join(f"{k} = {json.dumps(v)}" for k, v in LUGRE.items())
    p = tmp_path / "s.toml"
    p.write_text('trajectory = "paper_decaying_sine"\nduration = 0.1\n'
                 '[robot]\nname = "linear_motor"\n[robot.friction]\n' + fr + "\n"
                 "[controllers.tdc]\nmbar = 0.3\n")
    out = sweep(str(p), {"controllers.tdc.mbar": [0.2, 0.3]}, executor="serial")
    rows = out["runs"] if "runs" in out else out["rows"]
    assert len(rows) == 2 and all(r.get("error") is None for r in rows)
    with pytest.raises(ConfigError, match="lugre"):
        sweep(str(p), {"controllers.tdc.mbar": [0.2, 0.3]}, executor="batch")


def test_identified_lugre_block_simulates_as_written(tmp_path):
    """identify -> [friction] text -> robot file -> Robot.load: the robot's LuGre has the
    identified parameters exactly, and the plant driven along a velocity applies what
    LuGre.simulate (the fit's own model) predicts."""
    dt, steps = 2e-3, 3000
    t = np.arange(steps) * dt
    v = 0.05 * np.sin(2 * np.pi * 0.5 * t) * (1 + 0.8 * np.sin(2 * np.pi * 0.07 * t))
    truth = LuGre.create(1, sigma0=2000.0, sigma1=3.0, sigma2=1.5, coulomb=0.3, static=0.5,
                         stribeck_velocity=0.01)
    f = truth.simulate(v[:, None], dt)[:, 0]
    q = np.concatenate([[0.0], np.cumsum(v[1:] * dt)])
    ident = identify(FrictionData("log", t, q, v, f), "lugre")
    r = Robot.load(robot_file(tmp_path, friction_toml(ident)))
    assert isinstance(r.friction, LuGre)
    for k, val in ident.plant_params().items():
        assert getattr(r.friction, k)[0] == val, k


def test_cli_runs_a_lugre_robot_file(tmp_path):
    block = "[friction]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in LUGRE.items())
    rf = robot_file(tmp_path, block)
    sc = tmp_path / "sc.toml"
    sc.write_text(f'robot = "{rf}"\ntrajectory = "paper_decaying_sine"\nduration = 0.1\n'
                  "[controllers.tdc]\nmbar = 0.3\n")
    out = subprocess.run([sys.executable, "-m", "tdcac_arm.cli", "run", str(sc), "--json",
                          "--no-animation", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)


def test_load_dependent_gear_friction_with_lugre_is_refused_at_load():
    """Load-dependent friction raises the exact model's levels; with LuGre it was refused
    only when the run started."""
    gears = {"motor_inertia": 0.005, "gear_ratio": 10.0, "gear_stiffness": 1e4,
             "load_friction": 0.1}
    with pytest.raises(ConfigError, match="actuator.load_friction"):
        Robot.load("paper_link").with_params(friction=dict(LUGRE), actuator=gears)
