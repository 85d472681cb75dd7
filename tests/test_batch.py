"""The batch executor agrees with per-run simulation (issue 7)."""

import numpy as np
import pytest

from tdcac_arm.runner import sweep


def agree(a, b):
    assert len(a["runs"]) == len(b["runs"])
    for x, y in zip(a["runs"], b["runs"]):
        assert x["params"] == y["params"] and x["diverged"] == y["diverged"]
        assert x["max_abs_error"] == y["max_abs_error"]  # max: bit for bit
        np.testing.assert_allclose(x["rms_error"], y["rms_error"], rtol=1e-12)


def test_batch_matches_serial_on_the_motor():
    p = {"controllers.tdcac.gamma": [10.0, 300.0, 1333.0]}
    agree(sweep("paper_linear_motor", p, "tdcac", executor="batch", workers=2),
          sweep("paper_linear_motor", p, "tdcac", executor="serial"))


def test_batch_matches_serial_on_the_ur5_with_noise(tmp_path):
    spec = tmp_path / "ur5_short.toml"
    spec.write_text('robot = "ur5"\ntrajectory = "ur5_reversals"\nduration = 0.6\nsettle = 0.2\n'
                    'error_bound = 0.05\n[sensor]\nnoise_std = 2e-5\n'
                    '[controllers.tdcac]\nmbar = "auto"\nmbar_scale = 0.5\ngamma = 300.0\n')
    p = {"controllers.tdcac.gamma": [100.0, 1000.0], "controllers.tdcac.mbar_scale": [0.5, 1.0]}
    agree(sweep(str(spec), p, "tdcac", executor="batch", workers=2),
          sweep(str(spec), p, "tdcac", executor="serial"))


def test_batch_reports_divergence_like_serial(tmp_path):
    spec = tmp_path / "motor.toml"
    # mbar = 7 is unstable: its error grows until the bound (before the rail's end stops it)
    spec.write_text('trajectory = "paper_decaying_sine"\nduration = 0.5\nerror_bound = 0.05\n'
                    '[robot]\nname = "linear_motor"\nactuator = { voltage_limit = inf }\n'
                    '[controllers.tdc]\nmbar = 0.3\n')
    p = {"controllers.tdc.mbar": [0.3, 7.0]}
    b = sweep(str(spec), p, "tdc", executor="batch")
    agree(b, sweep(str(spec), p, "tdc", executor="serial"))
    assert [r["diverged"] for r in b["runs"]] == [False, True]


def test_batch_rejects_non_gain_params():
    from tdcac_arm import ConfigError

    with pytest.raises(ConfigError, match="batch executor"):
        sweep("paper_linear_motor", {"duration": [0.5]}, "tdcac", executor="batch")


def test_simulate_batch_checks_the_reference_as_simulate_does():
    """A reference outside the joint limits, or with the wrong joint count, is refused by
    the batch executor before any run (it once ran and reported max |e| = 0)."""
    from tdcac_arm import ConfigError, Robot
    from tdcac_arm.batch import simulate_batch
    from tdcac_arm.controllers import TDC
    from tdcac_arm.trajectory import Trajectory

    class Offset(Trajectory):
        def __init__(self, n, value):
            self._n, self.value = n, value

        @property
        def n(self):
            return self._n

        def sample(self, t):
            q = np.zeros(np.shape(t)[:-1] + (self._n,)) + self.value
            return q, 0 * q, 0 * q

    ur5 = Robot.load("ur5")
    with pytest.raises(ConfigError, match="inside the joint limits"):
        simulate_batch(ur5, [TDC(6, mbar=1.0)] * 2, Offset(6, 10.0), 0.01)
    with pytest.raises(ConfigError, match="6: the robot has 6 joints"):
        simulate_batch(ur5, [TDC(6, mbar=1.0)] * 2, Offset(5, 0.0), 0.01)
