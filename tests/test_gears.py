"""tdcac_arm.gears: the two-mass flexible joint with backlash and motor-side friction, against
closed forms (resonance and anti-resonance, the backlash gap's crossing time and angle,
exact stick below breakaway), an invariant (energy balance with every element on) and a limit
(k -> inf: the rigid joint with the reflected inertia N^2 J_m as armature).

Coordinates (tdcac_arm.gears): theta = q_m / N, delta = theta - q. With the link inertia J_l
and J_r = N^2 J_m, ``J_l q'' = k delta``, ``J_r theta'' = tau - k delta``: the relative motion
oscillates at w_r = sqrt(k (1/J_l + 1/J_r)) (resonance: the poles of theta / tau); the zeros
of theta / tau = (J_l s^2 + k) / (s^2 (J_l J_r s^2 + k (J_l + J_r))) are at
w_a = sqrt(k / J_l) (anti-resonance), the link's oscillation with the motor held still.
"""

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import ConfigError, Robot
from tdcac_arm.controllers import TDC
from tdcac_arm.drive import DrivenPlant
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory

H = 1e-4  # plant step, s
N, JM, K = 10.0, 0.005, 1e4  # gear ratio, motor inertia kg m^2, stiffness N m/rad


def link(friction=None, **gears):
    """The paper's 1-DOF link (J_l = 1.00016 kg m^2) without gravity, geared as ``gears``."""
    spec = {"motor_inertia": JM, "gear_ratio": N, "gear_stiffness": K, **gears}
    robot = Robot.load("paper_link").with_params(friction=friction or {"coulomb": 0.0},
                                                 actuator=spec)
    robot.model.gravity = pin.Motion.Zero()
    return robot


def link_inertia(robot):
    return float(pin.crba(robot.model, robot.model.createData(), np.zeros(1))[0, 0])


def crossing_frequency(x, h):
    """Mean angular frequency from the downward zero crossings (linear interpolation)."""
    z = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0))
    tz = (z + x[z] / (x[z] - x[z + 1])) * h
    return 2 * np.pi / np.diff(tz).mean()


def run(plant, steps, tau=0.0):
    out = np.empty((steps, 4))
    u = np.atleast_1d(np.asarray(tau, float))
    for k in range(steps):
        plant.hold(u, 1)
        g = plant.gears
        out[k] = plant.state.q[0], plant.state.v[0], g.theta[0], g.w[0]
    return out


def test_free_oscillation_is_at_the_two_mass_resonance():
    robot = link()
    jl, jr = link_inertia(robot), N**2 * JM
    plant = DrivenPlant(robot, H)
    plant.reset(q=np.zeros(1), motor_q=np.array([0.01]))
    x = run(plant, 4000)
    w_r = np.sqrt(K * (1 / jl + 1 / jr))
    assert crossing_frequency(x[:, 2] - x[:, 0], H) == pytest.approx(w_r, rel=5e-3)
    # the centre of mass keeps its (zero) momentum: J_l v + J_r w = 0 to rounding
    np.testing.assert_allclose(jl * x[:, 1] + jr * x[:, 3], 0.0, atol=1e-12)


def test_motor_held_by_its_friction_gives_the_anti_resonance():
    """Motor Coulomb far above the spring torque: the motor sticks exactly (w = 0 at every
    step) and the link oscillates at w_a = sqrt(k / J_l)."""
    robot = link(motor_friction_coulomb=1e3)
    plant = DrivenPlant(robot, H)
    plant.reset(q=np.array([0.01]), motor_q=np.zeros(1))
    x = run(plant, 4000)
    assert (x[:, 3] == 0.0).all() and (x[:, 2] == 0.0).all()
    w_a = np.sqrt(K / link_inertia(robot))
    assert crossing_frequency(x[:, 0], H) == pytest.approx(w_a, rel=5e-3)


def test_motor_friction_holds_exactly_below_breakaway():
    """A drive torque below N F_m (link side) leaves the motor exactly at rest, and the link
    with it; just above it, the motor moves with acceleration (tau - N F_m) / J_r at first."""
    fm = 0.2  # N m at the motor shaft: N F_m = 2 N m at the link
    robot = link(motor_friction_coulomb=fm, motor_viscous=1e-3)
    plant = DrivenPlant(robot, H)
    plant.reset(q=np.zeros(1))
    x = run(plant, 500, tau=0.999 * N * fm)
    assert (x == 0.0).all()
    np.testing.assert_allclose(plant.gears.motor_friction, 0.999 * N * fm, rtol=1e-12)
    plant.reset(q=np.zeros(1))
    x = run(plant, 1, tau=1.1 * N * fm)
    jr = N**2 * JM
    # one step from rest: J_r w+ = h (tau - N F_m - N^2 b_m w+ - tau_c(w+)), tau_c ~ k h^2 w+
    assert x[0, 3] == pytest.approx(H * 0.1 * N * fm / jr, rel=1e-2)


def test_backlash_gap_is_crossed_at_the_right_angle_and_time():
    """Motor at constant speed w0 from the lower flank (delta = -b), link at rest: no torque
    until delta reaches +b, at t = 2 b / w0 (to one plant step); only then the link moves."""
    backlash = np.radians(1 / 60) * 10  # 10 arcmin total, rad
    b, w0 = backlash / 2, 0.05  # rad, rad/s (link side)
    robot = link(backlash=backlash)
    plant = DrivenPlant(robot, H)
    plant.reset(q=np.zeros(1), motor_q=np.array([-b]), motor_v=np.array([w0]))
    x = run(plant, 1000)
    moving = np.flatnonzero(x[:, 1] != 0.0)
    first = moving[0] + 1  # plant steps until the end of the first step with contact
    t_contact = 2 * b / w0
    assert abs(first * H - t_contact) <= H
    # at rest and untouched before: the motor kept its speed exactly
    assert (x[:first - 1, 0] == 0.0).all() and (x[:first - 1, 3] == w0).all()
    assert x[first - 1, 2] - x[first - 1, 0] == pytest.approx(b, abs=w0 * H)
    assert x[first - 1, 1] > 0  # pushed forward


def energy_residual(h, duration=0.3):
    """Input work - (kinetic + spring + dissipated) with every element on; J, and the work."""
    fr = {"coulomb": 0.3, "viscous": 0.05}
    robot = link(friction=fr, gear_damping=5.0, backlash=np.radians(0.05),
                 motor_friction_coulomb=0.02, motor_viscous=1e-3, load_friction=0.05)
    g = robot.actuator.gears
    jl, jr = link_inertia(robot), float(g.reflected_inertia[0])
    plant = DrivenPlant(robot, h)
    plant.reset(q=np.zeros(1))
    work = dissipated = 0.0
    for k in range(int(round(duration / h))):
        tau = 20.0 * np.sin(2 * np.pi * 2.0 * k * h)
        plant.hold(np.array([tau]), 1)
        gt = plant.gears
        q, v, th, w = plant.state.q[0], plant.state.v[0], gt.theta[0], gt.w[0]
        work += h * tau * w
        d = th - q
        spring = np.sign(d) * g.stiffness[0] * max(abs(d) - g.half_gap[0], 0.0)
        dissipated += h * (gt.motor_friction[0] * w + g.reflected_viscous[0] * w * w
                           + plant.plant.friction_torque[0] * v
                           + (gt.tau_c[0] - spring) * (w - v))
    energy = 0.5 * jl * v * v + 0.5 * jr * w * w + g.spring_energy(np.array([d]))[0]
    return work - energy - dissipated, work


def test_energy_balance_with_every_element_on_is_first_order_in_dt():
    r1, work = energy_residual(2e-4)
    r2, _ = energy_residual(1e-4)
    assert work > 1.0
    assert abs(r1) < 0.005 * work  # the semi-implicit step's O(h) error (measured 0.14 %)
    assert 1.8 < r1 / r2 < 2.2  # halves with the step: first order (measured 1.97)


def test_stiff_gear_is_the_rigid_joint_with_reflected_armature():
    """k -> large: the closed loop (TDC, through simulate) on the geared link tracks like the
    rigid link with armature N^2 J_m, within 1 % of the error's scale and of the motion."""
    ref = load_trajectory("paper_decaying_sine", 1)
    stiff = link(friction={"coulomb": 0.5}, gear_stiffness=1e8)
    rigid = Robot.load("paper_link").with_params(friction={"coulomb": 0.5},
                                                 armature=[N**2 * JM])
    rigid.model.gravity = pin.Motion.Zero()
    runs = [simulate(r, TDC(1, mbar=1.5), ref, 0.5, period=1e-3, substeps=10)
            for r in (stiff, rigid)]
    qs, qr = (r.q[:, 0] for r in runs)
    es, er = (np.abs(r.q_ref[:, 0] - r.q[:, 0]) for r in runs)
    assert np.abs(qs - qr).max() < 0.01 * np.abs(qr).max()
    assert es.max() == pytest.approx(er.max(), rel=0.01)


def test_encoder_on_the_motor_reports_theta():
    from tdcac_arm.gears import Gears

    robot = link()
    gears = Gears.create(1, gear_ratio=N, motor_inertia=JM, gear_stiffness=K,
                         encoder_on="motor")
    plant = DrivenPlant(robot.with_params(actuator=robot.actuator.__class__(
        **{**robot.actuator.__dict__, "gears": gears})), H)
    plant.reset(q=np.zeros(1), motor_q=np.array([0.003]))
    assert plant.sensed_position[0] == 0.003 and plant.state.q[0] == 0.0


@pytest.mark.parametrize("spec, field", [
    ({"motor_inertia": JM}, "actuator.gear_stiffness"),
    ({"motor_inertia": JM, "gear_stiffness": 0.0}, "actuator.gear_stiffness"),
    ({"gear_stiffness": K}, "actuator.motor_inertia"),
    ({"gear_ratio": 10.0}, "actuator.gear_ratio"),
    ({"motor_inertia": JM, "gear_stiffness": K, "backlash": -1.0}, "actuator.backlash"),
])
def test_bad_gear_keys_name_the_key(spec, field):
    with pytest.raises(ConfigError) as err:
        Robot.load("paper_link").with_params(actuator=spec)
    assert err.value.field == field


def test_encoder_on_motor_needs_a_geared_joint():
    """"motor" (a string) puts every geared joint's encoder on its motor, rigid joints read
    the link; a list naming "motor" on a rigid joint, or "motor" with no geared joint, is an
    error (a rigid joint has no motor state)."""
    from tdcac_arm.gears import Gears

    g = Gears.create(2, gear_ratio=N, motor_inertia=[JM, 0.0], gear_stiffness=K,
                     encoder_on="motor")
    assert g.encoder_on_motor.tolist() == [True, False]
    for jm, place in (([JM, 0.0], ["motor", "motor"]), (0.0, "motor")):
        with pytest.raises(ConfigError, match="encoder_on"):
            Gears.create(2, gear_ratio=N, motor_inertia=jm, gear_stiffness=K,
                         encoder_on=place)


def test_robot_file_keys_build_the_gears(tmp_path):
    """The [actuator] keys of a robot file (ACTUATOR_SCHEMA) reach the model with their
    units: backlash is the total width 2 b; motor-side values are reflected by N, N^2."""
    src = Robot.load("paper_link")
    urdf = tmp_path / "link.urdf"
    urdf.write_text((__import__("pathlib").Path(__file__).parents[1] / "robots" /
                     "paper_link.urdf").read_text())
    (tmp_path / "geared.toml").write_text(
        'urdf = "link.urdf"\n[actuator]\ntype = "torque"\nmotor_inertia = 0.005\n'
        'gear_ratio = 10.0\ngear_stiffness = 1e4\nbacklash = 0.002\n'
        'motor_friction_coulomb = 0.2\nmotor_viscous = 0.001\nload_friction = 0.05\n')
    robot = Robot.load(str(tmp_path / "geared.toml"))
    g = robot.actuator.gears
    assert robot.actuator.driven and robot.n == src.n == 1
    assert g.half_gap[0] == 0.001 and g.reflected_inertia[0] == pytest.approx(0.5)
    assert g.reflected_coulomb[0] == pytest.approx(2.0)
    assert g.reflected_viscous[0] == pytest.approx(0.1)
    # the parameters survive a with_params round trip (the actuator table is re-read)
    again = robot.with_params(actuator={"gear_damping": 3.0}).actuator.gears
    assert again.damping[0] == 3.0 and again.half_gap[0] == 0.001


def test_the_batch_executor_refuses_gears():
    from tdcac_arm.batch import simulate_batch

    with pytest.raises(ConfigError) as err:
        simulate_batch(link(), [TDC(1, mbar=1.5)], load_trajectory("paper_decaying_sine", 1),
                       0.01)
    assert err.value.field == "executor"


def test_an_encoder_on_the_motor_regulates_theta_and_the_link_sags_by_g_over_k():
    """Holding 0.3 rad against gravity with the encoder on the motor: TDC holds theta = q_m / N
    at the reference, so the link sags by the gear's static deflection, e = q_d - q ~ g(q) / k
    (the error is always the link's). Within 15 %: TDC's own residual on theta after 3 s is
    ~3e-5 rad. (With the encoder on the link the same loop is not collocated and oscillates:
    docs/arms.md.)"""
    from tdcac_arm.trajectory import DecayingSine

    ref = DecayingSine.create(1, 0.0, 0.25, offset=0.3)  # constant 0.3 rad
    spec = {"motor_inertia": JM, "gear_ratio": N, "gear_stiffness": K, "gear_damping": 20.0,
            "encoder_on": "motor"}
    robot = Robot.load("paper_link").with_params(friction={"coulomb": 0.0}, actuator=spec)
    r = simulate(robot, TDC(1, mbar=0.1), ref, 3.0, period=1e-3, substeps=10)
    e = r.q_ref[-1, 0] - r.q[-1, 0]
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), r.q[-1])[0]
    assert e == pytest.approx(g / K, rel=0.15)
    assert np.abs(r.q_ref[-500:, 0] - r.q[-500:, 0] - e).max() < 1e-5  # settled, not swinging


def test_tuning_counts_the_rotor_behind_the_gear():
    """mbar = "auto" / tune on a geared 1-DOF link: Hsia's margin 0.9 at the low-frequency
    inertia J_l + N^2 J_m, so M_bar = 1.9 (J_l + N^2 J_m) (it once ignored the rotor)."""
    from tdcac_arm.tuning import suggest_mbar

    robot = link()
    mbar, margin = suggest_mbar(robot)
    assert mbar[0] == pytest.approx(1.9 * (link_inertia(robot) + N**2 * JM), rel=1e-9)
    assert margin.norm == pytest.approx(0.9, abs=1e-9)
