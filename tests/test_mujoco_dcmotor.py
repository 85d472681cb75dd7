"""Cross-check of the armature electrics against MuJoCo's ``dcmotor`` actuator (issue 17):
the linear motor (3 kg, K = 16 N/A = V s/m, R = 15.2 ohm, L = 15.2 mH: L/R = 1 ms), no
friction, a 10 V step from rest. MuJoCo integrates the current with Euler, this framework
exactly per step with the velocity held, so the two differ by O(dt): the difference must be
tiny and halve with dt (the models coincide in the limit). Skipped without mujoco."""

import numpy as np
import pytest

from tdcac_arm import Robot
from tdcac_arm.drive import DrivenPlant

mujoco = pytest.importorskip("mujoco")

XML = """<mujoco><option timestep="{dt}" integrator="Euler">
<flag contact="disable" gravity="disable"/></option>
<worldbody><body><joint name="j" type="slide" axis="1 0 0"/>
<geom type="sphere" size=".1" mass="3"/></body></worldbody>
<actuator><dcmotor joint="j" motorconst="16" resistance="15.2" inductance="0.0152"/></actuator>
</mujoco>"""


def max_differences(dt, duration=0.05, volts=10.0):
    """(max |q_mujoco - q|, max |i_mujoco - i|, max |i|) over ``duration`` s."""
    m = mujoco.MjModel.from_xml_string(XML.format(dt=dt))
    d = mujoco.MjData(m)
    if m.na != 1:
        pytest.skip("this mujoco's dcmotor has no current state")
    d.ctrl[:] = volts
    robot = Robot.load("linear_motor").with_params(friction={"coulomb": 0.0},
                                                   actuator={"inductance": 0.0152})
    plant = DrivenPlant(robot, dt, joint_limits=False)
    plant.reset(q=np.zeros(1))
    dq = di = imax = 0.0
    for _ in range(int(round(duration / dt))):
        mujoco.mj_step(m, d)
        plant.hold(np.array([volts]), 1)
        dq = max(dq, abs(d.qpos[0] - plant.state.q[0]))
        di = max(di, abs(d.act[0] - plant.current[0]))
        imax = max(imax, abs(plant.current[0]))
    return dq, di, imax


def test_electrics_agree_with_mujoco_dcmotor_to_first_order_in_dt():
    dq1, di1, imax = max_differences(2e-5)
    dq2, di2, _ = max_differences(1e-5)
    assert imax > 0.5  # the current rises to nearly u/R = 0.66 A before the back-EMF builds
    assert di2 < 1e-4 * imax and dq2 < 1e-5
    assert di1 / di2 == pytest.approx(2.0, rel=0.15)  # first order: the models coincide
    assert dq1 / dq2 == pytest.approx(2.0, rel=0.15)
