"""Input checks shared by Robot, Plant, BatchPlant and simulate, so each says the same thing.

* :func:`check_physical`: a Pinocchio model is an arm the framework can run (every joint
  revolute, continuous or prismatic) and physically possible (limits, home, link masses and
  inertias, a positive definite mass matrix). :func:`coordinate_limits`: its limits with one
  entry per joint coordinate. :class:`tdcac_arm.robot.Robot`
  calls it whenever one is built, so a negative mass, an impossible inertia, crossed limits
  or a joint that moves no inertia is a ConfigError naming the link or joint before anything
  runs, instead of an indefinite mass matrix (a "stable" run with M < 0) or a singular one
  (NaN, blamed on a later parameter).
* :func:`joint_array`: a per-joint (or per-run and joint) array, before compiled code sees it.
* :func:`whole_periods`, :func:`check_reference_block`, :func:`check_inside_limits`,
  :func:`left_limits`, :func:`limits_reason`: a run's length, its reference and its
  positions against the joint limits.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ._params import all_real, positive_float
from .errors import ConfigError, DivergenceError, ShapeError

if TYPE_CHECKING:  # robot.py imports this module
    from .robot import Robot

__all__ = ["MAX_MODEL_JOINTS", "MAX_CONTINUOUS_ANGLE", "check_physical", "check_joints",
           "coordinate_limits", "joint_array", "whole_periods", "check_reference_block",
           "check_inside_limits", "left_limits", "limits_reason"]

# Inertia checks allow this much relative slack: URDF values are printed with 4-6 digits, and
# a rod or a lamina sits exactly on the triangle inequality's bound.
_INERTIA_RTOL = 1e-4
_PIVOT_RTOL = 1e-10  # mass-matrix pivot below this fraction of its diagonal: singular
# Joint coordinates a loaded file may have: Pinocchio's Data holds second-order derivative
# tensors of nv^3 entries (200: ~0.3 GB per Data; 1000: ~40 GB, killed by the OOM killer).
MAX_MODEL_JOINTS = 200
# A continuous joint's angle beyond this (rad, ~160,000 turns) has lost its meaning in float64
# (its spacing there is 1e-10 rad; at 1e300 a plant step would not move it at all).
MAX_CONTINUOUS_ANGLE = 1e6


# Pinocchio joint types (shortname less "JointModel") the framework runs: one coordinate each;
# RUB* (URDF "continuous") keep (cos, sin) in Pinocchio's configuration (nq = 2, nv = 1).
_SUPPORTED = {"RX", "RY", "RZ", "RevoluteUnaligned", "PX", "PY", "PZ", "PrismaticUnaligned",
              "RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned"}
_CONTINUOUS = {"RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned"}


def check_joints(model: pin.Model) -> None:
    """ConfigError naming the first joint that is not revolute, continuous or prismatic
    (fixed joints are no joints in Pinocchio: they merge their link into the parent's)."""
    from .robot import joint_kind  # robot.py imports this module

    for j in range(1, model.njoints):
        if model.joints[j].shortname().removeprefix("JointModel") not in _SUPPORTED:
            kind = joint_kind(model, j)
            if kind == "composite":
                raise ConfigError(f"joint {model.names[j]}", kind, "one joint per body: this "
                                  "body has several (MJCF), which Pinocchio merges into one "
                                  "composite joint the plant cannot run; give each joint its "
                                  "own body")
            where = ("a floating root (a free joint on the world)" if model.parents[j] == 0
                     and kind == "free" else f"a {kind} joint inside the chain")
            raise ConfigError(f"joint {model.names[j]}", kind,
                              f"only revolute, continuous, prismatic and fixed joints are "
                              f"supported; this is {where}, which a fixed-base arm with one "
                              "coordinate per joint cannot represent (lock it with "
                              "locked_joints, or fix it in the file)")


def coordinate_limits(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) position limits per joint coordinate (model.nv entries, rad or m):
    Pinocchio's limits, and -inf/+inf for a continuous joint (whose configuration limits
    bound its cos and sin). Copies of the model's arrays."""
    lower, upper = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    if model.nq == model.nv:
        return lower, upper
    lo, hi = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
    for j in range(1, model.njoints):
        if model.joints[j].shortname().removeprefix("JointModel") in _CONTINUOUS:
            continue
        iq, iv, k = model.idx_qs[j], model.idx_vs[j], model.nvs[j]
        if model.nqs[j] == k:
            lo[iv:iv + k], hi[iv:iv + k] = lower[iq:iq + k], upper[iq:iq + k]
    return lo, hi


def check_physical(model: pin.Model, home: np.ndarray) -> None:
    """ConfigError (naming the joint or link) unless ``model`` and ``home`` are an arm the
    framework runs and physically possible: every joint revolute, continuous or prismatic
    (:func:`check_joints`); limits ``lower <= upper`` (NaN refused, +-inf allowed), ``home``
    (joint coordinates, one per joint: rad or m) finite and within them; every link's mass
    (kg) finite and >= 0 and its rotational inertia about its centre of mass (kg*m^2)
    positive semi-definite with principal moments each <= the sum of the other two; and the
    joint-space inertia M(q) (armature included) positive definite at ``home`` and at one
    generic configuration.

    A massless link is fine (a tool frame, a merged fixed joint) as long as every joint still
    moves some inertia: a joint whose moving subtree has none makes M singular and is named.
    """
    check_joints(model)
    names = list(model.names)
    home = np.asarray(home, float)
    if home.shape != (model.nv,):
        raise ShapeError("home", home.tolist(), f"expected {model.nv} values (one per joint), "
                         "rad or m")
    lower, upper = coordinate_limits(model)
    for j in range(1, model.njoints):
        i = model.idx_vs[j]
        lo, hi = float(lower[i]), float(upper[i])
        if np.isnan([lo, hi]).any() or lo > hi:
            raise ConfigError(f"joint {names[j]} limits", [lo, hi],
                              "lower <= upper, rad or m (NaN is not a limit)")
        if not np.isfinite(home[i]) or not lo <= home[i] <= hi:
            raise ConfigError(f"home on joint {names[j]}", float(home[i]),
                              f"a finite value inside the joint limits [{lo:.6g}, {hi:.6g}]")
        if not abs(home[i]) <= MAX_CONTINUOUS_ANGLE:  # only a continuous joint gets here
            raise ConfigError(f"home on joint {names[j]}", float(home[i]),
                              f"a continuous joint's angle within +-{MAX_CONTINUOUS_ANGLE:g} rad")
    armature = np.asarray(model.armature, float)
    if not (np.isfinite(armature).all() and (armature >= 0).all()):
        i = int(np.argmax(~(np.isfinite(armature) & (armature >= 0))))
        raise ConfigError("armature", armature.tolist(), f"finite and >= 0 on every joint "
                          f"(entry {i} is {armature[i]}), kg*m^2 or kg")
    for link, joint, params, slack in _link_inertias(model):
        _check_inertia(f"link {link} (joint {joint})", params, slack)
    _check_mass_matrix(model, _configuration(model, home), "home")
    frac = (0.5 + 0.6180339887 * np.arange(1, model.nv + 1)) % 1.0  # no special angles
    lo, hi = np.maximum(lower, -np.pi), np.minimum(upper, np.pi)
    _check_mass_matrix(model, _configuration(model, lo + frac * (hi - lo)),
                       "a generic configuration")


def _configuration(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Pinocchio configuration of joint coordinates ``q`` (:meth:`Robot.configuration`)."""
    return q if model.nq == model.nv else pin.integrate(model, pin.neutral(model), q)


def _link_inertias(model: pin.Model) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(link, joint, dynamic parameters, slack) for every link, the base included.

    Pinocchio keeps a link merged through a fixed joint (or a locked joint) as a frame
    carrying its own inertia, and adds it into its joint's inertia; the joint's own link is
    that total minus the merged ones (``slack``: magnitudes of the terms of that difference,
    which set its round-off; zero when nothing was merged).
    Dynamic parameters: [m, m c (3), I about the frame origin (xx, xy, yy, xz, yz, zz)].
    """
    frames = list(model.frames)
    # one pass over the frames (a file with 3000 fixed links took seconds when searched
    # once per joint and frame): each joint's frames, and each frame's first body child
    first_body: dict[int, str] = {}
    by_joint: dict[int, list[int]] = {}
    for i, b in enumerate(frames):
        by_joint.setdefault(b.parentJoint, []).append(i)
        if b.type == pin.FrameType.BODY and b.parentFrame != i:
            first_body.setdefault(b.parentFrame, b.name)
    out = []
    for j in range(model.njoints):
        joint = model.names[j]
        own, merged, slack = None, np.zeros(10), np.zeros(10)
        for k in by_joint.get(j, []):
            f = frames[k]
            if f.type == pin.FrameType.JOINT:
                own = first_body.get(k, joint)
            if f.inertia.mass != 0 or f.inertia.inertia.any():
                link = f.name if f.type == pin.FrameType.BODY else first_body.get(k, f.name)
                out.append((link, joint, f.inertia.toDynamicParameters(), np.zeros(10)))
                part = f.placement.act(f.inertia).toDynamicParameters()
                merged += part
                slack += np.abs(part)
        total = model.inertias[j].toDynamicParameters()
        if j:  # the base (universe) is only the sum of its frames
            slack = slack + np.abs(total) if slack.any() else slack
            out.append((own or joint, joint, total - merged, slack))
    return out


def _check_inertia(field_: str, params: np.ndarray, slack: np.ndarray) -> None:
    """ConfigError unless mass >= 0 and the inertia about the centre of mass is valid."""
    if not np.isfinite(params).all():
        raise ConfigError(f"{field_} inertial", params.tolist(), "finite mass and inertia")
    m, h = float(params[0]), params[1:4]
    xx, xy, yy, xz, yz, zz = params[4:]
    inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    # round-off of the parallel-axis shift and of a difference of larger inertias
    floor = 1e-12 * float(slack[4:].max() + np.abs(inertia).max())
    if m < -1e-12 * slack[0]:
        raise ConfigError(f"{field_} mass", m, "must be >= 0 kg")
    if m > 1e-12 * slack[0]:  # inertia about the centre of mass (parallel-axis theorem)
        c = h / m
        inertia = inertia - m * (c @ c * np.eye(3) - np.outer(c, c))
    moments = np.linalg.eigvalsh(inertia)
    tol = _INERTIA_RTOL * float(np.abs(moments).max()) + floor
    shown = [float(f"{x:.6g}") for x in moments]
    if moments[0] < -tol:
        raise ConfigError(f"{field_} inertia", shown, "principal moments (kg*m^2) must be >= 0: "
                          "the inertia must be positive semi-definite")
    if moments[2] > moments[0] + moments[1] + tol:
        raise ConfigError(f"{field_} inertia", shown, "principal moments (kg*m^2) break the "
                          "triangle inequality: each must be <= the sum of the other two")


def _check_mass_matrix(model: pin.Model, q: np.ndarray, where: str) -> None:
    """ConfigError naming the joint if M(q) (armature included) is not positive definite.

    Pinocchio's M = U D U^T, eliminated from the leaves towards the base: D[i] is the
    inertia joint i moves once its descendants are accounted for, so the first D[i] <= 0
    (from the leaves) names the joint whose subtree gives no inertia.
    """
    data = model.createData()
    M = pin.crba(model, data, q)
    pin.cholesky.decompose(model, data)
    for i in range(model.nv - 1, -1, -1):
        if not data.D[i] > _PIVOT_RTOL * M[i, i]:
            j = max(j for j in range(1, model.njoints) if model.idx_vs[j] <= i)
            links = [f.name for f in model.frames
                     if f.parentJoint == j and f.type == pin.FrameType.BODY]
            raise ConfigError(f"joint {model.names[j]} moved inertia", float(data.D[i]),
                              f"must be > 0 (kg*m^2 or kg) at {where}: the links it moves "
                              f"({', '.join(links) or 'none'}, and their descendants) have no "
                              "mass or inertia about its axis, so the mass matrix is singular or "
                              "indefinite; give them mass or the joint an armature")


def joint_array(name: str, value: Any, shape: tuple[int, ...], unit: str) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``shape``, checked before compiled code
    sees it: ShapeError for another shape (a scalar too: ``[5.0]``, not ``5.0``), ConfigError
    for a non-number (booleans and text are not numbers) or a non-finite value."""
    if not (isinstance(value, np.ndarray) and value.dtype == np.float64):
        if not all_real(value):
            raise ConfigError(name, value, f"expected an array of shape {shape} of numbers, {unit}")
        try:
            value = np.asarray(value, float)
        except (TypeError, ValueError, OverflowError):
            raise ConfigError(name, value, f"expected an array of shape {shape} of numbers, "
                              f"{unit}") from None
    if value.shape != shape:
        raise ShapeError(f"{name} shape", value.shape,
                         f"expected {shape}: one value per joint{' per run' if len(shape) > 1 else ''}"
                         f", {unit}")
    finite = np.isfinite(value)
    if not finite.all():  # name the first bad entry: a batch's array can be large
        index = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise ConfigError(f"{name}[{', '.join(map(str, index))}]", float(value[index]),
                          f"finite values, {unit}")
    return np.ascontiguousarray(value)


def whole_periods(duration: Any, L: float) -> int:
    """Samples in ``duration`` s at period ``L`` s; ConfigError unless a whole number >= 1
    (the message gives the nearest valid durations) and at most 1e10."""
    if isinstance(duration, (bool, np.bool_)):  # float(True) would be 1 s
        raise ConfigError("duration", duration, "a number of seconds, not a boolean")
    duration = positive_float("duration", duration)
    exact = duration / L
    if not exact <= 1e10:  # also inf, e.g. L = 5e-324
        raise ConfigError("duration", duration, f"gives {exact:.3g} samples at L = {L:g} s; at "
                          "most 1e10 samples per run")
    k = round(exact)
    if k < 1 or abs(exact - k) > 1e-9 * k:  # 1e-9: the rounding of e.g. 8.0 / 0.001
        near = sorted({m for m in (math.floor(exact), math.ceil(exact)) if m >= 1})
        raise ConfigError("duration", duration, f"must be a whole number of controller periods "
                          f"(L = {L:g} s; this is {exact:.6g} periods); nearest valid "
                          "durations: " + ", ".join(f"{m * L:.12g}" for m in near) + " s")
    return int(k)


def check_reference_block(block: Any, count: int, robot: Robot, k0: int, L: float) -> None:
    """ConfigError unless ``trajectory.sample`` gave three finite (count, n) arrays for the
    sample times (k0 + i) L, i < count."""
    shape = (count, robot.n)
    if not (isinstance(block, tuple) and len(block) == 3):
        raise ConfigError("trajectory.sample", type(block).__name__,
                          "must return (q_d, qdot_d, qddot_d)")
    for what, arr in zip(("q_d", "qdot_d", "qddot_d"), block):
        if np.shape(arr) != shape:
            raise ShapeError(f"trajectory {what} shape", np.shape(arr),
                             f"expected {shape} for {count} sample times of shape ({count}, 1)")
        finite = np.isfinite(arr).all(axis=1)
        if not finite.all():
            i = int(np.argmin(finite))
            raise ConfigError(f"trajectory {what} at t = {(k0 + i) * L:g} s",
                              np.asarray(arr)[i].tolist(), "finite values")


def check_inside_limits(what: str, q: np.ndarray, robot: Robot) -> None:
    """ConfigError naming the joint if ``q`` (rad or m) is outside the joint limits."""
    lower, upper = robot.lower, robot.upper
    for i, name in enumerate(robot.joint_names):
        if not lower[i] <= q[i] <= upper[i]:
            raise ConfigError(f"{what} on joint {name}", float(q[i]),
                              f"must lie inside the joint limits [{lower[i]:.6g}, {upper[i]:.6g}]"
                              " (a state beyond a hard stop is not physical)")


def left_limits(t: np.ndarray, q: np.ndarray, robot: Robot, q_start: np.ndarray
                ) -> tuple[int, DivergenceError] | None:
    """(row, DivergenceError) for the first logged sample whose q (rad or m) is outside the
    joint limits, or None. Checked on the log after the loop (nothing per sample), so with
    ``log_every`` > 1 only the logged samples are seen."""
    outside = (q < robot.lower) | (q > robot.upper)
    rows = outside.any(axis=1)
    if not rows.any():
        return None
    r = int(np.argmax(rows))
    i, reason = limits_reason(q[r], robot)
    return r, DivergenceError(float(t[r]), robot.joint_names[i], reason,
                              (q[r - 1] if r else q_start).copy())


def limits_reason(q: np.ndarray, robot: Robot) -> tuple[int, str]:
    """(joint index, reason) for a position q (n,; rad or m) outside the joint limits: the
    divergence reason of a run that left them (serial here, or a batch's run)."""
    lower, upper = robot.lower, robot.upper
    i = int(np.argmax((q < lower) | (q > upper)))
    return i, (f"left the joint limits [{lower[i]:.6g}, {upper[i]:.6g}] (q = {q[i]:.6g}; "
               "joint_limits off: no hard stops)")
