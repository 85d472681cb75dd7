"""Per-joint friction laws, vectorised over joints.

Two kinds of model live here:

* :class:`Friction` -- the *exact* dry-friction family (Coulomb, optionally
  asymmetric; static breakaway; Stribeck curve; viscous). The plant enforces it as
  a set-valued law with a per-joint impulse inside a box, so a joint whose net
  torque stays inside its breakaway bound has exactly zero velocity (no creep).
  The bound on joint i's friction torque is

      mu_i(v) = F_c,i + (F_s,i - F_c,i) * exp(-|v / v_s,i| ** delta_i),

  evaluated at the joint velocity at the start of the step, with the Coulomb level
  of the direction of motion (``coulomb`` for v >= 0, ``coulomb_negative`` for
  v < 0). At rest ``mu = F_s``. Viscous ``b * v`` is applied implicitly.
* :class:`LuGre` -- the smooth dynamic alternative with an internal bristle state
  ``z``. It creeps under a constant sub-breakaway load (as the real LuGre model
  does), which is exactly why it is not the default. :meth:`LuGre.simulate` runs the
  same update along a whole velocity history (identification by output error,
  tdcac_arm.identify), bit for bit equal to calling :meth:`LuGre.step` per sample.

Units: N (prismatic) or N*m (revolute) for forces, m/s or rad/s for velocities.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._params import call_with_keywords, per_joint
from .errors import ConfigError

__all__ = ["Friction", "LuGre", "gaz_sigmoid_friction"]


@dataclass(frozen=True)
class Friction:
    """Exact dry + viscous friction parameters, one entry per joint.

    Attributes:
        coulomb: Coulomb level for positive velocity, N or N*m (>= 0).
        coulomb_negative: Coulomb level (magnitude) for negative velocity.
        static: breakaway level F_s >= both Coulomb levels.
        stribeck_velocity: v_s > 0, m/s or rad/s; 0 stands for "no Stribeck curve":
            the bound jumps from F_s at rest to F_c as soon as the joint slides
            (classic static + Coulomb breakaway). Pass ``None`` to ``create`` for it.
        stribeck_exponent: delta > 0 (2 is Gaussian-shaped).
        viscous: b >= 0, N*s/m or N*m*s/rad.
    """

    coulomb: np.ndarray
    coulomb_negative: np.ndarray
    static: np.ndarray
    stribeck_velocity: np.ndarray
    stribeck_exponent: np.ndarray
    viscous: np.ndarray

    @classmethod
    def create(cls, n: int, *, coulomb: Any = 0.0, static: Any = None, viscous: Any = 0.0,
               stribeck_velocity: Any = None, stribeck_exponent: Any = 2.0,
               coulomb_negative: Any = None) -> "Friction":
        """Validated parameters for ``n`` joints; scalars broadcast.

        ``static`` defaults to the larger Coulomb level (no Stribeck dip) and
        ``coulomb_negative`` to ``coulomb`` (symmetric); ``stribeck_velocity=None``
        means a plain static/Coulomb jump (no Stribeck curve).
        """
        fc = per_joint("friction.coulomb", coulomb, n, min_value=0.0)
        fcn = fc if coulomb_negative is None else per_joint(
            "friction.coulomb_negative", coulomb_negative, n, min_value=0.0)
        fs = np.maximum(fc, fcn) if static is None else per_joint(
            "friction.static", static, n, min_value=0.0)
        if (fs < np.maximum(fc, fcn) - 1e-12).any():
            raise ConfigError("friction.static", static,
                              f"static friction F_s must be >= Coulomb F_c ({np.maximum(fc, fcn).tolist()})")
        vs = np.zeros(n) if stribeck_velocity is None else per_joint(
            "friction.stribeck_velocity", stribeck_velocity, n, min_value=0.0, strict=True)
        dl = per_joint("friction.stribeck_exponent", stribeck_exponent, n, min_value=0.0, strict=True)
        b = per_joint("friction.viscous", viscous, n, min_value=0.0)
        return cls(fc, fcn, np.maximum(fs, np.maximum(fc, fcn)), vs, dl, b)

    @classmethod
    def none(cls, n: int) -> "Friction":
        """No friction at all on ``n`` joints."""
        return cls.create(n)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.coulomb.shape[0])

    @property
    def has_dry(self) -> bool:
        """True if any joint has a non-zero dry (set-valued) friction bound."""
        return bool((self.static > 0).any())

    @property
    def has_stribeck(self) -> bool:
        """True if the bound depends on velocity (F_s > F_c somewhere)."""
        return bool((self.static > np.minimum(self.coulomb, self.coulomb_negative)).any())

    def bounds(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Box ``[lo, hi]`` for the dry friction torque at joint velocity ``v``.

        ``hi`` bounds the torque opposing positive motion, ``-lo`` the torque
        opposing negative motion; both equal F_s at rest.
        """
        vs = self.stribeck_velocity
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(vs > 0, np.exp(-np.abs(v / np.where(vs > 0, vs, 1.0))
                                        ** self.stribeck_exponent), v == 0)
        hi = self.coulomb + (self.static - self.coulomb) * e
        lo = -(self.coulomb_negative + (self.static - self.coulomb_negative) * e)
        return lo, hi

    def kinetic(self, v: np.ndarray) -> np.ndarray:
        """The sliding friction torque ``sign(v) mu(v) + b v`` (0 at v = 0)."""
        lo, hi = self.bounds(v)
        return np.where(v > 0, hi, np.where(v < 0, lo, 0.0)) + self.viscous * v

    def replace(self, **changes: Any) -> "Friction":
        """A copy with some fields changed, validated again."""
        fields = {k: getattr(self, k) for k in ("coulomb", "coulomb_negative", "static", "viscous",
                                                "stribeck_velocity", "stribeck_exponent")}
        if "coulomb" in changes and "coulomb_negative" not in changes \
                and np.array_equal(self.coulomb, self.coulomb_negative):
            changes["coulomb_negative"] = changes["coulomb"]
        if ("coulomb" in changes or "coulomb_negative" in changes) and "static" not in changes \
                and np.array_equal(self.static, np.maximum(self.coulomb, self.coulomb_negative)):
            changes["static"] = None
        fields.update(changes)
        if not np.any(fields["stribeck_velocity"]):
            fields["stribeck_velocity"] = None
        return call_with_keywords("friction", Friction.create, self.n, fields)

    def to_dict(self) -> dict[str, list[float]]:
        """Per-joint parameters as lists (N*m or N; N*m*s/rad or N*s/m; m/s or rad/s)."""
        return {k: getattr(self, k).tolist() for k in (
            "coulomb", "coulomb_negative", "static", "stribeck_velocity", "stribeck_exponent",
            "viscous")}


def gaz_sigmoid_friction(v: np.ndarray, phi1: np.ndarray, phi2: np.ndarray,
                         phi3: np.ndarray) -> np.ndarray:
    """Gaz et al. (2019) Panda friction: phi1/(1+exp(-phi2 (v+phi3))) - phi1/(1+exp(-phi2 phi3)).

    Used only to fit the exact :class:`Friction` parameters of the Panda (see
    robots/panda.toml); returns N*m for v in rad/s.
    """
    return phi1 / (1 + np.exp(-phi2 * (v + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))


@dataclass
class LuGre:
    """LuGre dynamic friction (Canudas de Wit et al. 1995), one bristle state per joint.

    F = sigma0 z + sigma1 dz/dt + sigma2 v, dz/dt = v - sigma0 |v| z / g(v),
    g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2). The bristle state is advanced with
    the exact solution of its linear ODE at frozen v, so it is stable at any dt.
    """

    sigma0: np.ndarray
    sigma1: np.ndarray
    sigma2: np.ndarray
    coulomb: np.ndarray
    static: np.ndarray
    stribeck_velocity: np.ndarray
    z: np.ndarray

    @classmethod
    def create(cls, n: int, *, sigma0: Any, sigma1: Any, sigma2: Any = 0.0, coulomb: Any,
               static: Any = None, stribeck_velocity: Any = 0.01) -> "LuGre":
        """Validated per-joint parameters (scalars broadcast): sigma0 in N*m/rad (or N/m),
        sigma1 in N*m*s/rad, sigma2 viscous in N*m*s/rad, coulomb/static in N*m (or N),
        stribeck_velocity in rad/s (or m/s); bristles start relaxed (z = 0)."""
        fc = per_joint("lugre.coulomb", coulomb, n, min_value=0.0, strict=True)
        fs = fc if static is None else per_joint("lugre.static", static, n, min_value=0.0)
        if (fs < fc).any():
            raise ConfigError("lugre.static", static, "static friction must be >= Coulomb friction")
        return cls(per_joint("lugre.sigma0", sigma0, n, min_value=0.0, strict=True),
                   per_joint("lugre.sigma1", sigma1, n, min_value=0.0),
                   per_joint("lugre.sigma2", sigma2, n, min_value=0.0), fc, fs,
                   per_joint("lugre.stribeck_velocity", stribeck_velocity, n, min_value=0.0,
                             strict=True),
                   np.zeros(n))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.z.shape[0])

    def kinetic(self, v: np.ndarray) -> np.ndarray:
        """Friction of steady sliding at velocity v: sign(v) g(v) + sigma2 v, N*m or N (the
        counterpart of :meth:`Friction.kinetic`, e.g. for a friction feed-forward)."""
        v = np.asarray(v, dtype=float)
        return self.sigma0 * self.steady_state(v) + self.sigma2 * v

    def reset(self) -> None:
        """Relax every bristle (z = 0)."""
        self.z = np.zeros_like(self.z)

    def _coefficients(self, v: np.ndarray, dt: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Steady state z_ss, decay exp(-a dt) and "moving" (a > 0) of the bristle ODE at
        frozen v. They do not depend on z, so :meth:`simulate` computes them for every
        sample at once (v of shape (T, n), dt of shape (T, 1) or scalar)."""
        g = self.coulomb + (self.static - self.coulomb) * np.exp(-(v / self.stribeck_velocity) ** 2)
        a = self.sigma0 * np.abs(v) / g
        z_ss = np.where(a > 0, v / np.where(a > 0, a, 1.0), 0.0)
        return z_ss, np.exp(-a * dt), a > 0

    def step(self, v: np.ndarray, dt: float) -> np.ndarray:
        """Advance z over dt at velocity v; return the bristle torque sigma0 z + sigma1 dz/dt.

        The viscous part sigma2 v is returned separately by the caller (implicit).
        """
        z_ss, decay, moving = self._coefficients(v, dt)
        z_new = np.where(moving, z_ss + (self.z - z_ss) * decay, self.z + v * dt)
        zdot = (z_new - self.z) / dt
        self.z = z_new
        return self.sigma0 * z_new + self.sigma1 * zdot

    def steady_state(self, v: np.ndarray) -> np.ndarray:
        """Bristle state of steady sliding at velocity v, sign(v) g(v) / sigma0 (0 at rest)."""
        return self._coefficients(np.asarray(v, dtype=float), 0.0)[0]

    def simulate(self, v: Any, dt: Any) -> np.ndarray:
        """Total friction along a velocity history: :meth:`step` at each sample, from the
        current z (left at the last sample's state), plus sigma2 v.

        Args:
            v: velocities, shape (T, n) (rad/s or m/s); sample k is advanced over dt[k].
            dt: step before each sample, shape (T,) or scalar, s (> 0).

        Returns: friction, shape (T, n), N*m or N; row k equals ``step(v[k], dt[k]) +
        sigma2 v[k]`` bit for bit (the same expressions; the z-independent coefficients are
        evaluated for all samples at once and the recursion runs on Python floats).
        """
        v = np.asarray(v, dtype=float)
        dt = np.broadcast_to(np.asarray(dt, dtype=float), v.shape[:1])
        z_ss, decay, moving = self._coefficients(v, dt[:, None])
        free = v * dt[:, None]
        z = np.empty_like(v)
        for j in range(v.shape[1]):  # the recursion of step, one joint at a time
            zj = float(self.z[j])
            col = z[:, j]
            for k, (zs, d, m, f) in enumerate(zip(z_ss[:, j].tolist(), decay[:, j].tolist(),
                                                   moving[:, j].tolist(), free[:, j].tolist())):
                zj = zs + (zj - zs) * d if m else zj + f
                col[k] = zj
        z_prev = np.vstack([self.z[None, :], z[:-1]])
        self.z = z[-1].copy() if len(z) else self.z
        return self.sigma0 * z + self.sigma1 * ((z - z_prev) / dt[:, None]) + self.sigma2 * v

    def to_dict(self) -> dict[str, list[float]]:
        """Per-joint parameters as lists (sigma0 N*m/rad or N/m; sigma1, sigma2 N*m*s/rad or
        N*s/m; coulomb, static N*m or N; stribeck_velocity rad/s or m/s)."""
        return {k: getattr(self, k).tolist() for k in (
            "sigma0", "sigma1", "sigma2", "coulomb", "static", "stribeck_velocity")}
