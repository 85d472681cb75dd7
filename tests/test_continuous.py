"""Continuous joints in the plant (issue 14): one coordinate per joint, the multi-turn angle.

Pinocchio keeps a continuous joint as (cos, sin) (nq = 2, nv = 1); the plant integrates the
angle and hands Pinocchio ``Robot.configuration(q)``. Known answers: adding dt v+ to the
angle is ``pin.integrate`` on (cos, sin) to 1e-12 over several turns; a frictionless
continuous pendulum conserves energy and swings exactly as the same pendulum on a revolute
joint; the encoder reports the multi-turn angle (3.5 turns -> 7 pi, quantised); a continuous
joint has no stops; the batch plant equals the single run.
"""

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import Encoder, Robot
from tdcac_arm._kernels import joint_configuration
from tdcac_arm.batch import simulate_batch
from tdcac_arm.controllers import TDC, Controller
from tdcac_arm.plant import Plant, stop_positions
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine

DT = 1e-4
LINK = ('<inertial><origin xyz="0 0 -0.5"/><mass value="1"/><inertia ixx="0.01" ixy="0" '
        'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')


def urdf(tmp_path, first="continuous", second=None, axis="1 0 0"):
    """A pendulum (a 1 kg bob 0.5 m below its axis) on joint j1 of type ``first``, with a
    second link on a revolute j2 when ``second`` is its axis."""
    limit = '<limit lower="-1000" upper="1000" effort="50" velocity="10"/>'
    text = f"""<?xml version="1.0"?><robot name="pendulum"><link name="base"/>
<link name="l1">{LINK}</link>
<joint name="j1" type="{first}"><parent link="base"/><child link="l1"/><axis xyz="{axis}"/>
  {limit if first == "revolute" else ""}</joint>"""
    if second:
        text += f"""<link name="l2">{LINK}</link>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 -0.5"/>
  <axis xyz="{second}"/><limit lower="-1.5" upper="1.5" effort="50" velocity="10"/></joint>"""
    path = tmp_path / f"{first}_{second}.urdf"
    path.write_text(text + "</robot>")
    return Robot.from_urdf(path)


class Constant(Controller):
    """Commands ``u`` and records the positions it is given."""

    name = "constant"

    def __init__(self, n, u):
        super().__init__(n)
        self.u, self.seen = np.asarray(u, float), []

    def update(self, obs):
        self.seen.append(obs.q.copy())
        return self.u.copy()


def energy(robot, q, v):
    model = robot.model
    data = model.createData()
    config = robot.configuration(q)
    return (pin.computeKineticEnergy(model, data, config, v)
            + pin.computePotentialEnergy(model, data, config))


def test_the_robot_has_one_coordinate_per_joint(tmp_path):
    robot = urdf(tmp_path)
    assert robot.n == 1 and robot.model.nq == 2 and robot.joint_kinds == ("continuous",)
    assert stop_positions(robot) == ([-np.inf], [np.inf])  # no stops


def test_adding_dt_v_to_the_angle_is_pin_integrate(tmp_path):
    """Spinning over the top for 4+ turns: configuration(q_k) equals the (cos, sin) pair
    integrated step by step with the plant's velocities."""
    robot = urdf(tmp_path)
    plant = Plant(robot, DT)
    plant.reset(q=[0.3], v=[12.0])
    config = robot.configuration(plant.state.q)
    worst = 0.0
    for _ in range(30000):
        plant.step(np.zeros(1))
        config = pin.integrate(robot.model, config, plant.state.v * DT)
        worst = max(worst, np.abs(robot.configuration(plant.state.q) - config).max())
    assert plant.state.q[0] > 4 * 2 * np.pi  # several turns, kept as one growing angle
    assert worst < 1e-12


def test_the_compiled_configuration_is_robot_configuration(tmp_path, rng):
    robot = urdf(tmp_path, second="0 1 0")
    plant = Plant(robot, DT)
    for q in rng.uniform(-30, 30, (20, 2)):
        out = np.empty(robot.model.nq)
        joint_configuration(q, out, plant._config_index, plant._config_cos_sin)
        np.testing.assert_allclose(out, robot.configuration(q), rtol=0, atol=1e-15)


def test_a_frictionless_continuous_pendulum_conserves_energy_as_the_revolute_one(tmp_path):
    """Semi-implicit Euler is symplectic: over 3 s of full turns the energy stays within
    1e-3 of the kinetic energy, and the angle is the revolute pendulum's."""
    runs = []
    for kind in ("continuous", "revolute"):
        robot = urdf(tmp_path, first=kind)
        plant = Plant(robot, DT, friction=False)
        plant.reset(q=[0.0], v=[9.0])  # enough to go over the top (needs ~8.9 rad/s)
        e0 = energy(robot, plant.state.q, plant.state.v)
        drift, qs = 0.0, []
        for k in range(30000):
            plant.step(np.zeros(1))
            if k % 100 == 0:
                drift = max(drift, abs(energy(robot, plant.state.q, plant.state.v) - e0))
                qs.append(plant.state.q[0])
        runs.append(np.array(qs))
        assert drift <= 1e-3 * 0.5 * 0.26 * 9.0**2
    assert runs[0][-1] > 4 * np.pi  # full turns
    np.testing.assert_allclose(runs[0], runs[1], rtol=0, atol=1e-9)


def test_the_encoder_reports_the_multi_turn_angle(tmp_path):
    """A vertical-axis continuous joint driven past 3.5 turns: the controller sees the
    quantised multi-turn angle, never wrapped into (-pi, pi]."""
    enc = Encoder.from_dict(1, {"counts_per_rev": 4096})
    assert enc.read(np.array([7 * np.pi]), None)[0] == pytest.approx(7 * np.pi, rel=1e-15)
    assert enc.read(np.array([7 * np.pi + 0.4 * 2 * np.pi / 4096]), None)[0] == \
        enc.read(np.array([7 * np.pi]), None)[0]
    robot = urdf(tmp_path, axis="0 0 1").with_params(encoder={"counts_per_rev": 4096})
    ctl = Constant(1, [0.05])
    r = simulate(robot, ctl, DecayingSine.create(1, 0.0, 0.25), 3.0, error_bound=1e3)
    seen, true = np.array(ctl.seen)[:, 0], r.q[:, 0]
    assert true[-1] > 3.5 * 2 * np.pi and not r.stop_torque.any()
    np.testing.assert_array_equal(seen, np.rint(true * 4096 / (2 * np.pi)) * (2 * np.pi / 4096))


def test_the_batch_equals_single_runs_with_a_continuous_joint(tmp_path):
    robot = urdf(tmp_path, second="0 1 0").with_params(
        friction={"coulomb": 0.2, "static": 0.3}, armature=0.05)
    traj = DecayingSine.create(2, [1.0, 0.3], 0.5)
    ctls = lambda: [TDC(2, mbar=m, kp=100.0, kd=20.0) for m in (0.3, 0.6)]  # noqa: E731
    rows = simulate_batch(robot, ctls(), traj, 0.3)
    for row, ctl in zip(rows, ctls()):
        one = simulate(robot, ctl, traj, 0.3).summary()
        assert row["max_abs_error"] == one["max_abs_error"]  # bit for bit
        np.testing.assert_allclose(row["rms_error"], one["rms_error"], rtol=1e-12)
