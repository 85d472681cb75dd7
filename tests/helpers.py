"""Plain helpers and constants shared by the test modules (``from helpers import ...``).

pytest's default ``prepend`` import mode puts this folder (tests/ has no __init__.py) on
sys.path before it imports a test module, so a plain import works from the repo root
(``pytest -q``) and from tests/. Fixtures live in conftest.py; nothing here is one.
"""

from tdcac_arm import Actuator, Robot

# The paper's 1-DOF linear motor (robots/linear_motor.toml, eq. 25).
A_TRUE = 3.0 * 15.2 / 16.0  # M R / K_T: the inertia the voltage command sees, V s^2 / m
PAPER = dict(kp=100.0, kd=20.0)  # Table 1's TDC / TDCAC gains


def force_driven_motor(coulomb: float = 10.0, static: float | None = None, viscous: float = 0.0,
                       **friction) -> Robot:
    """The linear motor's 3 kg mover driven directly by a force (no back-EMF)."""
    return Robot.load("linear_motor").with_params(
        actuator=Actuator.torque(1),
        friction=dict(coulomb=coulomb, static=static, viscous=viscous, **friction))
