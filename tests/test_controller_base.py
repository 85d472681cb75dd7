"""The controller contract (controllers/base.py) and batch gain stacking."""

import numpy as np
import pytest

from tdcac_arm.batch import stack_controllers
from tdcac_arm.controllers import CONTROLLERS, PID, TDCAC, TDCSA, Controller


def test_a_subclass_without_update_cannot_be_constructed():
    class Forgetful(Controller):
        name = "forgetful"

    with pytest.raises(TypeError, match="abstract"):
        Forgetful(2)


def test_a_minimal_subclass_runs_and_reports_its_gains():
    class P(Controller):
        name = "p_only"
        gain_names = ("kp",)

        def __init__(self, n, kp):
            super().__init__(n)
            self.kp = np.full(n, float(kp))

        def update(self, obs):
            return self.kp * (obs.q_d - obs.q)

    c = P(3, 2.5)
    c.reset(1e-3)
    assert c.params() == {"kp": [2.5, 2.5, 2.5]}


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_params_are_exactly_the_declared_gains(name):
    cls = CONTROLLERS[name]
    assert cls.gain_names, f"{name} declares no gains"
    if name == "computed_torque":
        from tdcac_arm import Robot

        c = cls(1, model_robot=Robot.load("linear_motor"))
        assert set(c.params()) == {*cls.gain_names, "model", "friction_compensation"}
        return
    c = cls(2, mbar=0.5) if "mbar" in cls.gain_names else cls(2, kp=1.0)
    assert list(c.params()) == list(cls.gain_names)
    for g in cls.gain_names:
        assert c.params()[g] == getattr(c, g).tolist() and len(c.params()[g]) == 2


def test_reset_creates_signals_and_run_state_afresh():
    c = TDCAC(2, mbar=1.0, gamma=10.0)
    c.reset(1e-3)
    assert set(c.signals) == {"H_hat", "eps_hat"} and not c.signals["eps_hat"].any()
    c._eps_hat = np.ones(2)
    c.reset(2e-3)
    assert c.period == 2e-3 and not c._eps_hat.any()


def test_stacking_follows_gain_names_only():
    runs = [TDCSA(2, mbar=m, K=k, phi=0.1) for m, k in ((0.1, 1.0), (0.2, 2.0), (0.3, 3.0))]
    for c in runs:
        c.note = np.zeros(2)  # an (n,) array that is not a gain must not be stacked
    s = stack_controllers(runs)
    for g in TDCSA.gain_names:
        np.testing.assert_array_equal(getattr(s, g), np.stack([getattr(c, g) for c in runs]))
    assert s.note.shape == (2,)
    np.testing.assert_array_equal(s.mbar[:, 0], [0.1, 0.2, 0.3])


def test_stacking_refuses_mixed_or_centralised_controllers():
    from tdcac_arm import ConfigError

    with pytest.raises(ConfigError, match="one decentralised controller type"):
        stack_controllers([PID(1, kp=1.0), TDCAC(1, mbar=1.0)])
