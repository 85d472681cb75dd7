"""The paper's simulated 1-DOF link (Fig. 5, robots/paper_link) and Fig. 7 on it: the model
against the closed form of a 1 kg point mass at 1 m, and the compensator's high-pass
action on the TDE error (eq. 22: the low-frequency part is cancelled)."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from tdcac_arm import Robot
from tdcac_arm.paper import link_run
from tdcac_arm.paper_result import PaperSetup


def test_the_link_is_a_point_mass_at_one_metre():
    link = Robot.load("paper_link")
    assert link.n == 1 and link.joint_kinds == ("revolute",)
    assert link.mass_matrix(link.home)[0, 0] == pytest.approx(1.0 + 1.6e-4, rel=1e-12)
    q = np.array([0.3])
    g = pin.computeGeneralizedGravity(link.model, link.model.createData(), link.configuration(q))
    assert g[0] == pytest.approx(1.0 * 9.81 * 1.0 * np.sin(0.3), rel=1e-3)  # m g l sin q
    assert link.friction.coulomb[0] == 1.0 and link.actuator.kind == "torque"
    assert link.encoder.resolution[0] == pytest.approx(2 * np.pi / 65536, rel=1e-15)


def test_fig7_on_the_link_cancels_the_low_frequency_tde_error():
    """Below 5 Hz (gamma / 2 pi = 212 Hz) eps_tilde keeps < 1 % of eps's power, and the run
    tracks (max error < 1 mrad)."""
    setup = replace(PaperSetup(), duration=4.0)
    r, (eps, eps_tilde) = link_run(setup)
    assert r.diverged is None and np.abs(r.error).max() < 1e-3
    f = np.fft.rfftfreq(eps.size, setup.period)
    low = (f > 0) & (f < 5.0)
    power = lambda x: (np.abs(np.fft.rfft(x - x.mean())) ** 2)[low].sum()
    assert power(eps_tilde) < 0.01 * power(eps)
    np.testing.assert_allclose(eps_tilde + eps, r.eps_hat[:-1, 0], atol=1e-9)
