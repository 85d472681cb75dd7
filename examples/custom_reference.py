"""Your own reference: a Trajectory subclass tracked by TDC and TDCAC on the UR5, then a
tool path (a circle by inverse kinematics) with the errors at the tool.

    python examples/custom_reference.py [--smoke]
"""

import argparse

import numpy as np

from tdcac_arm import Robot
from tdcac_arm.controllers import TDC, TDCAC
from tdcac_arm.simulation import simulate
from tdcac_arm.task_space import task_space_metrics
from tdcac_arm.references.base import blend_in
from tdcac_arm.trajectory import Trajectory, trajectory_from_dict
from tdcac_arm.tuning import suggest_mbar


class Square(Trajectory):
    """A smoothed square wave of amplitude a (rad) and frequency f (Hz) on every joint about
    ``offset``: a tanh(k sin(w t)), blended in from rest over half a period (it starts with
    a velocity: without the ramp the start-up transient would be ~30 mrad)."""

    def __init__(self, n: int, a: float, f: float, offset: np.ndarray) -> None:
        self._n, self.a, self.f, self.offset = n, a, f, np.asarray(offset, float)

    @property
    def n(self) -> int:
        return self._n

    @property
    def max_frequency_hz(self) -> float:
        return 5 * self.f  # the smoothing keeps the harmonics below 5 f

    def sample(self, t):
        t = np.asarray(t, float)
        w, k = 2 * np.pi * self.f, 5.0
        x = np.tanh(k * np.sin(w * t))
        dx = (1 - x**2) * k * w * np.cos(w * t)
        ddx = -2 * x * dx * k * w * np.cos(w * t) - (1 - x**2) * k * w * w * np.sin(w * t)
        one = np.ones(self._n)
        raw = (self.offset + self.a * x * one, self.a * dx * one, self.a * ddx * one)
        return blend_in(t, 0.5 / self.f, raw, self.offset)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--smoke", action="store_true", help="short runs")
    args = ap.parse_args()
    duration = 0.5 if args.smoke else 4.0
    ur5 = Robot.load("ur5")
    mbar = 0.5 * suggest_mbar(ur5, samples=20 if args.smoke else 100)[0]
    square = Square(ur5.n, 0.05, 0.5, ur5.home)
    for ctl in (TDC(ur5.n, mbar=mbar), TDCAC(ur5.n, mbar=mbar, gamma=300.0)):
        r = simulate(ur5, ctl, square, duration, substeps=4)
        print(f"square wave, {ctl.name}: max |e| = {np.abs(r.error).max() * 1e3:.3f} mrad "
              f"(trajectory metadata: {r.metadata['trajectory']['type']})")
    circle = trajectory_from_dict({"type": "circle", "frame": "tool0", "radius": 0.05,
                                   "normal": [0, 0, 1], "turns": 1, "duration": 2.0},
                                  ur5.n, robot=ur5)
    print(f"circle: IK residual {circle.ik_residual['max_position_residual_m']:.2g} m")
    for ctl in (TDC(ur5.n, mbar=mbar), TDCAC(ur5.n, mbar=mbar, gamma=300.0)):
        r = simulate(ur5, ctl, circle, 2.0 if args.smoke else 3.0, substeps=4)
        ts = task_space_metrics(r, ur5, settle=0.5)
        print(f"circle, {ctl.name}: max tool error {ts['max_position_error_mm']:.3f} mm, "
              f"orientation {ts['max_orientation_error_mrad']:.3f} mrad")


if __name__ == "__main__":
    main()
