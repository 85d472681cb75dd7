"""Plain helpers and constants shared by the test modules (``from helpers import ...``).

pyproject.toml's ``[tool.pytest.ini_options] pythonpath = ["tests"]`` puts this folder on
sys.path, so a plain import works in every import mode (prepend, append, importlib), from
the repo root (``pytest -q``) and from tests/. Fixtures live in conftest.py; nothing here
is one.
"""

import base64
import re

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


# exported meshcat pages: the embedded scene commands (test_viz, test_animation)
def scene_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in an exported page, decoded (msgpack)."""
    import umsgpack  # meshcat's dependency

    blobs = re.findall(r'__tdcac_cmd\("([A-Za-z0-9+/=]+)"\)', page)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def animation_tracks(page: str) -> dict[str, dict[str, list]]:
    """path -> {track name: [values per key]} of the page's set_animation command."""
    anims = [c for c in scene_commands(page) if c.get("type") == "set_animation"]
    assert len(anims) == 1
    out: dict[str, dict[str, list]] = {}
    for a in anims[0]["animations"]:
        out[a["path"]] = {t["name"]: [k["value"] for k in t["keys"]] for t in a["clip"]["tracks"]}
    return out
