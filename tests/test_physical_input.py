"""Physically impossible input and the Python entry points (issue 12).

A model with a negative mass, an impossible inertia, crossed limits or a joint that moves
no inertia is refused when the Robot is built, naming the link or joint; simulate refuses a
reference above the Nyquist frequency or outside the joint limits, a duration that is not a
whole number of periods, a bad q0 and a bad disturbance before its loop; a run that leaves
the joint limits has diverged; Plant, BatchPlant and Controller check their arguments
before compiled code or run state is touched.
"""

from dataclasses import replace

import numpy as np
import pytest

from tdcac_arm import ConfigError, DivergenceError, Plant, Robot, ShapeError, TdcacError
from tdcac_arm.batch import BatchPlant
from tdcac_arm.controllers import CONTROLLERS, PID, TDC, TDCAC, Controller
from tdcac_arm.controllers.base import Observation
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import DecayingSine

from helpers import force_driven_motor

INERTIA = (0.01, 0.01, 0.01)


def inertial(mass, moments=INERTIA):
    ixx, iyy, izz = moments
    return (f'<inertial><origin xyz="0.1 0 0"/><mass value="{mass}"/><inertia ixx="{ixx}" '
            f'ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


ONE_KG = inertial(1.0)


def arm_urdf(tmp_path, *, l1=ONE_KG, l2=ONE_KG, tool="", j1="revolute",
             j2="revolute", limits2=(-1.0, 1.0), axis2="0 0 1"):
    """Base, two links on two joints (j1, j2) and a tool link fixed to l2."""
    lo, hi = limits2
    text = f"""<?xml version="1.0"?>
<robot name="arm">
  <link name="base">{inertial(5.0)}</link>
  <link name="l1">{l1}</link>
  <link name="l2">{l2}</link>
  <link name="tool">{tool}</link>
  <joint name="j1" type="{j1}"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="j2" type="{j2}"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>
    <axis xyz="{axis2}"/><limit lower="{lo}" upper="{hi}" effort="10" velocity="1"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="l2"/><child link="tool"/>
    <origin xyz="0 0 0.1"/></joint>
</robot>
"""
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def refused(path, **kw):
    with pytest.raises(ConfigError) as info:
        Robot.from_urdf(path, **kw)
    return info.value


# ------------------------------------------------------------------ the model at build time
def test_a_valid_arm_with_massless_tool_and_link_loads(tmp_path):
    """Massless links are legitimate when every joint still moves inertia: a bare tool
    frame, and a massless first link whose joint moves the second one."""
    robot = Robot.from_urdf(arm_urdf(tmp_path, l1=""))
    assert robot.n == 2 and robot.mass_matrix(robot.home).diagonal().min() > 0


def test_negative_mass_names_the_link(tmp_path):
    err = refused(arm_urdf(tmp_path, l2=inertial(-1.0)))
    assert err.field == "link l2 (joint j2) mass" and err.value == -1.0 and ">= 0 kg" in str(err)


def test_negative_mass_of_a_link_merged_through_a_fixed_joint_names_it(tmp_path):
    """Pinocchio adds the tool into l2 (1 - 0.3 kg > 0): the link is still found."""
    err = refused(arm_urdf(tmp_path, tool=inertial(-0.3, (0.001,) * 3)))
    assert err.field == "link tool (joint j2) mass" and err.value == pytest.approx(-0.3)


def test_zero_mass_on_the_last_moving_link_names_its_joint(tmp_path):
    """Today's symptom was an error about mbar; now the joint that moves nothing."""
    path = arm_urdf(tmp_path, l2=inertial(0.0, (0.0, 0.0, 0.0)))
    err = refused(path)
    assert err.field == "joint j2 moved inertia" and "l2, tool" in str(err)
    assert "armature" in err.allowed
    assert Robot.from_urdf(path, armature=[0.0, 0.1]).n == 2  # a rotor makes it legitimate


def test_a_joint_whose_motion_another_joint_duplicates_is_singular(tmp_path):
    """Two prismatic joints along x with a massless link between them: M = [[m, m], [m, m]]
    is singular, though each diagonal entry is m > 0; the parent joint is named."""
    err = refused(arm_urdf(tmp_path, l1="", j1="prismatic", j2="prismatic", axis2="0 0 1"))
    assert err.field == "joint j1 moved inertia" and "singular" in str(err)


def test_an_inertia_that_is_not_positive_semi_definite_is_refused(tmp_path):
    err = refused(arm_urdf(tmp_path, l2=inertial(1.0, (-0.01, 0.01, 0.01))))
    assert err.field == "link l2 (joint j2) inertia" and "positive semi-definite" in str(err)


def test_an_inertia_breaking_the_triangle_inequality_is_refused(tmp_path):
    err = refused(arm_urdf(tmp_path, l2=inertial(1.0, (1.0, 0.1, 0.1))))
    assert err.field == "link l2 (joint j2) inertia" and err.value == [0.1, 0.1, 1.0]
    assert "triangle inequality" in str(err)


def test_an_inertia_on_the_triangle_bound_is_accepted(tmp_path):
    """A thin disc (I_zz = I_xx + I_yy) and a point mass sit on the bound: physical."""
    Robot.from_urdf(arm_urdf(tmp_path, l2=inertial(1.0, (0.01, 0.01, 0.02))))
    Robot.from_urdf(arm_urdf(tmp_path, l2=inertial(1.0, (0.0, 0.0, 0.0))))


def test_crossed_limits_name_the_joint(tmp_path):
    err = refused(arm_urdf(tmp_path, limits2=(1.0, -1.0)))
    assert err.field == "joint j2 limits" and err.value == [1.0, -1.0]


def test_nan_limit_and_home_outside_or_nan_are_refused(tmp_path):
    robot = Robot.from_urdf(arm_urdf(tmp_path))
    model = robot.model.copy()
    model.upperPositionLimit[1] = np.nan
    with pytest.raises(ConfigError, match="joint j2 limits"):
        replace(robot, model=model)
    with pytest.raises(ConfigError, match="home on joint j2 = 1.5 .*inside the joint limits"):
        replace(robot, home=np.array([0.0, 1.5]))
    with pytest.raises(ConfigError, match=r"home.* = nan"):
        Robot.from_urdf(arm_urdf(tmp_path), home=[np.nan, 0.0])
    for bad in ("zero", [True, False], [[0.0, 0.0]]):
        with pytest.raises(ConfigError, match="home"):
            Robot.from_urdf(arm_urdf(tmp_path), home=bad)


def test_with_params_is_checked_too(tmp_path):
    robot = Robot.from_urdf(arm_urdf(tmp_path, l2=inertial(0.0, (0.0,) * 3)), armature=[0, 0.1])
    with pytest.raises(ConfigError, match="joint j2 moved inertia"):
        robot.with_params(armature=[0.0, 0.0])


@pytest.mark.parametrize("name", ["linear_motor", "ur5", "panda", "z1", "xarm7", "talos_arm"])
def test_bundled_and_example_robot_data_arms_still_load(name):
    robot = Robot.load(name)
    assert np.all((robot.lower <= robot.home) & (robot.home <= robot.upper))


def test_a_default_home_outside_the_limits_is_clipped_into_them():
    """The bare Panda's neutral elbow angle 0 is above its upper limit -0.0698 rad."""
    panda = Robot.from_example_robot_data("panda", locked_joints=["panda_finger_joint1",
                                                                  "panda_finger_joint2"])
    assert panda.home[3] == panda.upper[3] and panda.home[0] == 0.0


# ------------------------------------------------------------------------------ simulate
@pytest.fixture(scope="module")
def mover():
    return force_driven_motor(coulomb=1.0)  # 3 kg on a +-0.15 m rail


def sim(robot, traj=None, duration=0.02, **kw):
    traj = traj if traj is not None else DecayingSine.create(1, 0.01, 0.25)
    return simulate(robot, TDC(1, mbar=3.0), traj, duration, **kw)


class NoBounds:
    """A user trajectory without bounds(): q_d = f(t) on one joint."""

    n = 1

    def __init__(self, f):
        self.f = f

    def sample(self, t):
        shape = (np.shape(t)[0], 1) if np.ndim(t) else (1,)  # (N, 1) -> (N, n); t -> (n,)
        q = np.broadcast_to(np.asarray(self.f(np.asarray(t, float)), float), shape)
        return q, np.zeros_like(q), np.zeros_like(q)

    def to_dict(self):
        return {"type": "user"}


def test_a_reference_above_the_nyquist_frequency_is_refused(mover):
    """1 kHz at L = 1 ms: every sample of the sine is the same while its velocity is not."""
    with pytest.raises(ConfigError, match="Nyquist"):
        sim(mover, DecayingSine.create(1, 0.001, 1000.0))
    sim(mover, DecayingSine.create(1, 0.001, 100.0))  # below 500 Hz: accepted


def test_a_reference_outside_the_joint_limits_is_refused(mover):
    with pytest.raises(ConfigError, match="joint slider"):
        sim(mover, DecayingSine.create(1, 0.2, 0.25))


def test_a_user_reference_without_bounds_is_sampled_at_the_controller_times(mover):
    ramp = NoBounds(lambda t: 10.0 * t)  # leaves 0.15 m at t = 15 ms
    with pytest.raises(ConfigError) as info:
        sim(mover, ramp, duration=0.02)
    assert info.value.field == "trajectory at t = 0.016 s on joint slider"
    sim(mover, ramp, duration=0.015)  # the run ends at 14 ms: inside
    with pytest.raises(ConfigError, match="trajectory q_d at t = 0.005 s"):
        sim(mover, NoBounds(lambda t: np.where(t >= 0.005, np.nan, 0.0)))


def test_a_user_reference_of_the_wrong_shape_is_a_shape_error(mover):
    class TwoColumns(NoBounds):
        def sample(self, t):
            q = np.zeros((np.shape(t)[0] if np.ndim(t) else 1, 2))
            return q, q, q

    with pytest.raises(ShapeError, match="trajectory q_d shape"):
        sim(mover, TwoColumns(None))


def test_duration_must_be_a_whole_number_of_periods(mover):
    with pytest.raises(ConfigError) as info:
        sim(mover, duration=0.0105)
    assert info.value.field == "duration" and "0.01, 0.011 s" in str(info.value)
    for bad in (True, "1", np.nan, -1.0, 1.7e308):
        with pytest.raises(ConfigError, match="duration"):
            sim(mover, duration=bad)
    assert sim(mover, duration=0.021).t.shape == (21,)


def test_q0_is_checked(mover):
    with pytest.raises(ShapeError, match="q0 shape"):
        sim(mover, q0=[0.0, 0.0])
    with pytest.raises(ConfigError, match="q0"):
        sim(mover, q0=[np.nan])
    with pytest.raises(ConfigError, match="q0 on joint slider"):
        sim(mover, q0=[0.2])


def test_a_bad_disturbance_is_named(mover):
    with pytest.raises(ShapeError, match="disturbance shape"):
        sim(mover, disturbance=lambda t: np.zeros(3))
    with pytest.raises(ConfigError, match="disturbance"):
        sim(mover, disturbance=5.0)
    with pytest.raises(ShapeError, match=r"disturbance \(at t = 0.01 s\) shape"):
        sim(mover, disturbance=lambda t: np.zeros(1 if t < 0.01 else 2))
    # NaN later in the run: an error, not a frozen q (friction would hold a NaN torque)
    with pytest.raises(ConfigError, match=r"disturbance.*t = 0.012 s"):
        sim(mover, disturbance=lambda t: np.array([np.nan if t > 0.0115 else 0.0]))


def test_a_run_that_leaves_the_joint_limits_has_diverged(mover):
    """No command, 400 N on 3 kg: the mover passes 0.15 m at t ~ 47 ms."""
    def run(**kw):
        return simulate(mover, PID(1, kp=0.0), DecayingSine.create(1, 0.0, 0.25), 0.2,
                        disturbance=lambda t: np.array([400.0]), error_bound=10.0,
                        joint_limits=False, **kw)  # with the hard stops it rests on one

    with pytest.raises(DivergenceError, match="left the joint limits"):
        run()
    r = run(on_divergence="return")
    assert r.diverged.joint == "slider" and 0 < len(r.t) < 200
    assert np.abs(r.q).max() <= 0.15 and r.metadata["all_samples"]["samples"] == len(r.t)


def test_wrong_argument_types_are_config_errors(mover):
    traj = DecayingSine.create(1, 0.01, 0.25)
    with pytest.raises(ConfigError, match="controller"):
        simulate(mover, "tdc", traj, 0.01)
    with pytest.raises(ConfigError, match="trajectory"):
        simulate(mover, TDC(1, mbar=3.0), "paper_decaying_sine", 0.01)
    with pytest.raises(ConfigError, match="robot"):
        simulate("linear_motor", TDC(1, mbar=3.0), traj, 0.01)


# ------------------------------------------------------------------------ Plant, BatchPlant
@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@pytest.mark.parametrize("tau", [np.ones(5), 5.0, np.zeros((1, 1))])
def test_plant_step_with_the_wrong_shape_is_a_shape_error(mover, tau):
    plant = Plant(mover, 1e-4)
    with pytest.raises(ShapeError, match="tau shape"):
        plant.step(tau)
    assert plant.state.t == 0.0  # nothing was stepped


@pytest.mark.parametrize("values", [0, 2, 7])
def test_plant_entry_points_check_the_joint_count_on_the_ur5(ur5, values):
    plant = Plant(ur5, 1e-4)
    for call in (lambda: plant.step(np.zeros(values)), lambda: plant.hold(np.zeros(values), 3),
                 lambda: plant.run(np.zeros(values), 3)):
        with pytest.raises(ShapeError, match=r"expected \(6,\)"):
            call()
    for name in ("q", "v"):
        with pytest.raises(ShapeError, match=f"{name} shape"):
            plant.reset(**{name: np.zeros(values)})


def test_plant_refuses_non_numbers_and_non_finite_values(mover):
    plant = Plant(mover, 1e-4)
    for tau in ([True], "5", [1j], [None]):
        with pytest.raises(ConfigError, match="tau"):
            plant.step(tau)
    for tau in ([np.nan], [np.inf]):
        with pytest.raises(ConfigError, match=r"tau\[0\]"):
            plant.step(tau)
    with pytest.raises(ConfigError, match="q"):
        plant.reset(q=[np.nan])
    for steps in (-1, 2.5, True, "3"):
        with pytest.raises(ConfigError, match="steps"):
            plant.hold(np.zeros(1), steps)
    plant.state.v[:] = np.nan  # set by hand behind reset's back
    with pytest.raises(ConfigError, match="plant state on joint slider"):
        plant.step([0.0])
    plant.reset()
    assert plant.step([1, ]).t == pytest.approx(1e-4)  # a list of ints is fine


def test_a_state_that_overflows_is_a_divergence(mover):
    plant = Plant(mover, 1e-2, joint_limits=False)  # with the stops it rests on one
    with pytest.raises(DivergenceError, match="non-finite plant state"):
        plant.run([1.7e308], 2000)


def test_batch_plant_checks_its_entry_points(ur5):
    plant = BatchPlant(ur5, 1e-4, 3)
    for tau in (np.zeros((3, 5)), np.zeros(6), np.zeros((2, 6))):
        with pytest.raises(ShapeError, match=r"TAU shape .* expected \(3, 6\)"):
            plant.hold(tau, 1)
    with pytest.raises(ConfigError, match=r"TAU\[1, 2\]"):
        tau = np.zeros((3, 6))
        tau[1, 2] = np.nan
        plant.hold(tau, 1)
    with pytest.raises(ConfigError, match="steps"):
        plant.hold(np.zeros((3, 6)), -1)
    with pytest.raises(ShapeError, match="q shape"):
        plant.reset(np.zeros(5))
    for kw in ({"batch": 0}, {"batch": 2.5}, {"batch": 2, "threads": 0}):
        with pytest.raises(ConfigError):
            BatchPlant(ur5, 1e-4, **kw)
    plant.hold([[0.0] * 6] * 3, 2)  # lists convert


# --------------------------------------------------------------------------- controllers
def controller(name, n=1):
    if name == "computed_torque":
        return CONTROLLERS[name](n, model_robot=Robot.load("linear_motor"))
    return CONTROLLERS[name](n, mbar=0.3) if name != "pid" else CONTROLLERS[name](n, kp=1.0)


OBS = Observation(0.0, *[np.zeros(1)] * 7)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_update_before_reset_is_a_clear_error(name):
    ctl = controller(name)
    with pytest.raises(TdcacError, match=r"update was called before reset\(period\)"):
        ctl.update(OBS)
    ctl.reset(1e-3)
    assert "update" not in vars(ctl)  # the guard is gone: no per-sample cost
    assert np.shape(ctl.update(OBS)) == (1,)


def test_reset_checks_the_period_and_a_subclass_forgetting_super_is_told():
    with pytest.raises(ConfigError, match="controller period"):
        TDCAC(1, mbar=0.3).reset(0.0)

    class Forgetful(Controller):
        name = "forgetful"

        def reset(self, period):  # does not call super().reset
            self.state = 0.0

        def update(self, obs):
            return obs.q

    ctl = Forgetful(1)
    ctl.reset(1e-3)
    with pytest.raises(TdcacError, match=r"super\(\).reset\(period\)"):
        ctl.update(OBS)


@pytest.mark.parametrize("n", [0, -1, 1.5, True, "2"])
def test_a_controller_needs_a_positive_whole_joint_count(n):
    with pytest.raises(ConfigError, match="controller joints"):
        TDC(n, mbar=0.3)


# --------------------------------------------------------------------------- the rest
def test_mass_matrix_checks_q(ur5):
    with pytest.raises(ShapeError, match="q shape"):
        ur5.mass_matrix(np.zeros(5))
    with pytest.raises(ConfigError, match=r"q\[1\]"):
        ur5.mass_matrix([0.0, np.nan, 0, 0, 0, 0])


def test_a_sensor_delay_must_be_below_the_run_and_bounded(mover):
    from tdcac_arm import Encoder

    with pytest.raises(ConfigError, match="sensor.delay .*below the 20 samples"):
        sim(mover, encoder=Encoder.create(1, delay=20))
    with pytest.raises(ConfigError, match="sensor.delay"):
        Encoder.create(1, delay=10**10)  # would allocate a 1e10-entry delay line
    assert len(sim(mover, encoder=Encoder.create(1, delay=19)).t) == 20
