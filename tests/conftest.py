"""Fixtures shared by the test modules (plain helpers are in helpers.py).

Each fixture name is defined once in the suite: a test module that needs another
variant gives it another name (test_viz.py's ``ur5`` is the bundled UR5, ``bare_ur5``
here the bare model).
"""

import numpy as np
import pytest

from tdcac_arm import Robot


@pytest.fixture(scope="session")
def bare_ur5() -> Robot:
    """The bare example-robot-data UR5: no friction, no armature (tests add what they need)."""
    return Robot.from_example_robot_data("ur5")


@pytest.fixture(scope="session")
def motor() -> Robot:
    """The bundled linear motor (robots/linear_motor.toml)."""
    return Robot.load("linear_motor")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
