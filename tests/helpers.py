"""Plain helpers and constants shared by the test modules (``from helpers import ...``).

pyproject.toml's ``[tool.pytest.ini_options] pythonpath = ["tests"]`` puts this folder on
sys.path, so a plain import works in every import mode (prepend, append, importlib), from
the repo root (``pytest -q``) and from tests/. Fixtures live in conftest.py; nothing here
is one.
"""

from tdcac_arm import Actuator, Robot

# The paper's 1-DOF linear motor (robots/linear_motor.toml, eq. 25).
A_TRUE = 3.0 * 15.2 / 16.0  # M R / K_T: the inertia the voltage command sees, V s^2 / m
PAPER = dict(kp=100.0, kd=20.0)  # Table 1's TDC / TDCAC gains
# A short scenario on the bundled motor (scenario_from_dict input; tests add keys to it).
MOTOR_SCENARIO = {"robot": "linear_motor", "trajectory": "paper_decaying_sine", "duration": 0.1,
                  "controllers": {"tdc": {"mbar": 0.3}}}


def force_driven_motor(coulomb: float = 10.0, static: float | None = None, viscous: float = 0.0,
                       **friction) -> Robot:
    """The linear motor's 3 kg mover driven directly by a force (no back-EMF)."""
    return Robot.load("linear_motor").with_params(
        actuator=Actuator.torque(1),
        friction=dict(coulomb=coulomb, static=static, viscous=viscous, **friction))


# a scenario file for subprocess tests: the paper motor with TDC and TDCAC (format name, duration)
TWO_CONTROLLER_SPEC = """name = "{name}"
robot = "linear_motor"
trajectory = "paper_decaying_sine"
duration = {duration}
[controllers.tdc]
mbar = 0.3
[controllers.tdcac]
mbar = 0.3
gamma = 1333.0
"""
