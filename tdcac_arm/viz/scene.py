"""The meshcat scene of runs: what is drawn and where it is at every animation frame.

Owns the frame sampling of results, the display magnification of prismatic joints and of
the tracking error, the robot copies as meshcat nodes, the reference and error tool paths,
the camera and floor grid, and the animation keyframes. :mod:`.animation` (static HTML)
and :mod:`.live` (live viewer) both build their view with :func:`build_scene`.

One scene shows one or several runs of the same robot (one per controller, e.g. a
scenario's ``tdc``, ``tdcac``, ...), on one time line (from the earliest first sample to
the latest last one; a run that ended early, say diverged, holds its last sample). The
meshcat tree (paths under ``/meshcat``)::

    controllers/<key>/robot          the run's simulated q: the robot, solid
    controllers/<key>/error          the magnified error ghost (translucent magenta)
    controllers/<key>/error_trace    its tool path, coloured by |error|
    reference, reference_trace       the reference ghost (translucent blue) and its tool
                                     path (green), shared by every run (the usual case:
                                     one scenario) - or, when the runs' references differ,
                                     controllers/<key>/reference(_trace) for each run

``<key>`` is the controller's name with any character other than letters, digits, ``_``,
``.`` and ``-`` replaced by ``_`` (:func:`node_keys`). Only the first run's group is
visible at first; the exported page switches between them (:mod:`.animation`).

Display magnifications (both are of the *displayed* configuration only):

* ``prismatic_scale`` ``s``: prismatic joints are often moved by a few millimetres,
  invisible next to a 0.4 m rail; every prismatic joint's displacement about its home is
  shown ``s`` times, ``q_shown = home + s (q - home)`` (revolute joints are never scaled);
  every copy of the robot (robot, reference, error ghost) is shown so.
* ``error_magnification`` ``k``: tracking errors of a few mrad or a fraction of a mm are
  invisible at true scale. The error ghost is the robot at ``q_ref + k (q - q_ref)``
  (:func:`magnified_error_configurations`): its distance from the reference ghost is ``k``
  times the true error. One ``k`` serves every run, so that runs compare at one scale:
  :func:`auto_error_magnification` maps the largest error of the runs that did not
  diverge to about 0.2 rad (revolute) or 2 cm as shown (prismatic), rounded down to 1, 2
  or 5 times a power of ten. The error tool path is coloured by the frame's largest joint
  error ``max_i |q_i - q_ref,i|`` (:func:`error_colors`, yellow = 0 to dark red = the same
  largest error), in mrad (revolute joints) or mm (prismatic joints).

A visual mesh file that is missing or cannot be read does not stop the view: the robot is
drawn without that part, and one warning names the file (:func:`visual_geometry`).
"""

from __future__ import annotations

import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
import pinocchio as pin

from ..errors import ConfigError

__all__ = ["Scene", "ControllerView", "build_scene", "as_runs", "node_keys",
           "auto_prismatic_scale", "display_configurations", "magnified_error_configurations",
           "auto_error_magnification", "error_magnitude", "error_unit", "error_colors",
           "sample_frames", "sample_runs", "check_joint_names", "visual_geometry",
           "CONTROLLERS_NODE", "ROBOT_NODE", "REFERENCE_NODE", "ERROR_NODE", "GHOST_RGB",
           "GHOST_OPACITY", "ERROR_RGB", "ERROR_OPACITY", "ERROR_COLORMAP",
           "REVOLUTE_ERROR_TARGET", "PRISMATIC_ERROR_TARGET", "MAX_ERROR_MAGNIFICATION"]

CONTROLLERS_NODE = "controllers"
ROBOT_NODE = "robot"
REFERENCE_NODE = "reference"
ERROR_NODE = "error"
GHOST_RGB = (0.25, 0.55, 1.0)   # the reference ghost
GHOST_OPACITY = 0.35
ERROR_RGB = (0.85, 0.15, 0.8)   # the magnified error ghost
ERROR_OPACITY = 0.45
TRACE_COLOR = 0x22AA22          # the reference tool path
# the error tool path, from |error| = 0 to the largest error (ColorBrewer YlOrRd)
ERROR_COLORMAP = ((1.0, 1.0, 0.698), (0.996, 0.8, 0.361), (0.992, 0.553, 0.235),
                  (0.941, 0.231, 0.125), (0.741, 0.0, 0.149))
REVOLUTE_ERROR_TARGET = 0.2     # rad: the largest error, magnified, of a revolute joint
PRISMATIC_ERROR_TARGET = 0.02   # m as shown: the same for a prismatic joint
MAX_ERROR_MAGNIFICATION = 1e4   # beyond, the ghost would show encoder steps and noise
_VIEW_DIRECTION = np.array([0.55, -1.0, 0.6])  # camera offset from the target, world frame
_FOV_Y = math.radians(75.0)  # meshcat's default perspective camera


# --------------------------------------------------------------------------- runs
def as_runs(results: Any) -> dict[str, Any]:
    """``results`` as a dict name -> result, in order.

    Args:
        results: one :class:`~tdcac_arm.result.Result` (named after its metadata's
            controller, else ``"result"``), or a mapping name -> Result (one per
            controller, e.g. every controller a scenario ran).

    Raises:
        ConfigError: an empty mapping.
    """
    if isinstance(results, Mapping):
        if not results:
            raise ConfigError("results", "{}", "at least one result to show")
        return {str(k): v for k, v in results.items()}
    return {controller_name(results) or "result": results}


def controller_name(result: Any) -> str | None:
    """The controller name recorded in ``result.metadata`` (None if there is none)."""
    meta = getattr(result, "metadata", None)
    ctrl = meta.get("controller") if isinstance(meta, dict) else None
    name = ctrl.get("name") if isinstance(ctrl, dict) else None
    return str(name) if name else None


def node_keys(names: Iterable[str]) -> list[str]:
    """A meshcat node name for each of ``names``: letters, digits, ``_ . -`` kept, any
    other character replaced by ``_``; a repeated key gets ``_2``, ``_3``, ..."""
    keys: list[str] = []
    for name in names:
        base = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name)) or "_"
        key, k = base, 1
        while key in keys:
            k += 1
            key = f"{base}_{k}"
        keys.append(key)
    return keys


# --------------------------------------------------------------------------- configurations
def _prismatic(robot: Any) -> np.ndarray:
    return np.array([kind == "prismatic" for kind in robot.joint_kinds], bool)


def _nice(x: float) -> float:
    """Largest 1, 2 or 5 times a power of ten that is <= x (x > 0)."""
    k = math.floor(math.log10(x))
    return max(m * 10.0**k for m in (1.0, 2.0, 5.0) if m * 10.0**k <= x * (1 + 1e-12))


def auto_prismatic_scale(robot: Any, *trajectories: np.ndarray) -> float:
    """Display magnification of the prismatic joints (1 if none, or already visible).

    Args:
        robot: the :class:`~tdcac_arm.Robot` (its home pose and limits, m for prismatic).
        trajectories: joint positions, rad or m, each of shape (N, n) (or anything that
            reshapes to it).

    Returns:
        the dimensionless factor: the largest excursion ``|q - home|`` over
        ``trajectories`` is scaled to about half the distance from home to the nearer
        joint limit (0.1 m when the limits are infinite), rounded down to 1, 2 or 5 times
        a power of ten, never below 1.
    """
    mask = _prismatic(robot)
    if not mask.any():
        return 1.0
    home = np.asarray(robot.home, float)
    exc = 0.0
    for q in trajectories:
        q = np.asarray(q, float).reshape(-1, robot.n)
        d = np.abs(q[:, mask] - home[mask])
        d = d[np.isfinite(d)]
        if d.size:
            exc = max(exc, float(d.max()))
    if exc <= 0.0:
        return 1.0
    lo, hi = robot.lower[mask], robot.upper[mask]
    room = np.minimum(hi - home[mask], home[mask] - lo)
    room = np.where(np.isfinite(room) & (room > 0) & (room < 1e3), room, 0.1)  # unlimited
    raw = 0.5 * float(room.min()) / exc
    return 1.0 if raw <= 1.0 else _nice(raw)


def display_configurations(robot: Any, q: np.ndarray, prismatic_scale: float) -> np.ndarray:
    """Joint positions as displayed, rad or m: a copy of ``q`` (shape (..., n)) with every
    prismatic joint's displacement from home multiplied by the dimensionless
    ``prismatic_scale``."""
    q = np.array(q, float, copy=True)
    if prismatic_scale != 1.0:
        mask = _prismatic(robot)
        home = np.asarray(robot.home, float)
        q[..., mask] = home[mask] + prismatic_scale * (q[..., mask] - home[mask])
    return q


def magnified_error_configurations(q: np.ndarray, q_ref: np.ndarray,
                                   magnification: float) -> np.ndarray:
    """The error ghost's joint positions, rad or m: ``q_ref + k (q - q_ref)``.

    Args:
        q, q_ref: simulated and reference joint positions, rad or m, same shape (..., n).
        magnification: ``k``, dimensionless (1 = the simulated q itself).

    The result is then displayed like every copy, through :func:`display_configurations`.
    """
    q = np.asarray(q, float)
    q_ref = np.asarray(q_ref, float)
    return q_ref + float(magnification) * (q - q_ref)


def error_magnitude(q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """Largest joint error of each sample, ``max_i |q_i - q_ref,i|`` (rad or m), shape
    (...,) of q, q_ref (..., n)."""
    return np.abs(np.asarray(q, float) - np.asarray(q_ref, float)).max(axis=-1)


def auto_error_magnification(robot: Any, errors: Iterable[np.ndarray],
                             prismatic_scale: float = 1.0) -> float:
    """The error ghost's magnification ``k`` (see the module docstring).

    Args:
        robot: the :class:`~tdcac_arm.Robot` (which joints are prismatic).
        errors: tracking errors ``q - q_ref`` (rad or m), each of shape (..., n): one
            array per run (non-finite values are ignored).
        prismatic_scale: the display magnification of prismatic joints, dimensionless.

    Returns:
        the dimensionless ``k``: the largest ``|error|`` of each joint is shown as at most
        ``REVOLUTE_ERROR_TARGET`` rad (revolute) or ``PRISMATIC_ERROR_TARGET`` m after the
        prismatic display scale (prismatic), ``k`` rounded down to 1, 2 or 5 times a power
        of ten, between 1 (true scale: no error, or errors already visible) and
        ``MAX_ERROR_MAGNIFICATION``.
    """
    mask = _prismatic(robot)
    target = np.where(mask, PRISMATIC_ERROR_TARGET / float(prismatic_scale),
                      REVOLUTE_ERROR_TARGET)
    largest = np.zeros(robot.n)
    for e in errors:
        a = np.abs(np.asarray(e, float).reshape(-1, robot.n))
        a = np.where(np.isfinite(a), a, 0.0)
        if a.size:
            largest = np.maximum(largest, a.max(axis=0))
    moved = largest > 0
    if not moved.any():
        return 1.0
    raw = float(np.min(target[moved] / largest[moved]))
    return 1.0 if raw <= 1.0 else min(_nice(raw), MAX_ERROR_MAGNIFICATION)


def error_unit(robot: Any) -> tuple[str, float]:
    """Unit of the displayed error and the factor from SI to it: ``("mrad", 1e3)`` for a
    robot with revolute joints only, ``("mm", 1e3)`` with prismatic joints only,
    ``("mrad or mm", 1e3)`` for both kinds (each joint's error in its own unit)."""
    mask = _prismatic(robot)
    if mask.all():
        return "mm", 1e3
    return ("mrad or mm" if mask.any() else "mrad"), 1e3


def error_colors(values: np.ndarray, top: float) -> np.ndarray:
    """RGB in [0, 1] (float32, shape (..., 3)) of ``values`` (>= 0) on ``ERROR_COLORMAP``
    from 0 to ``top`` (same unit; above ``top``: the last colour; ``top`` <= 0: the first)."""
    v = np.asarray(values, float)
    x = np.clip(v / top, 0.0, 1.0) if top > 0 else np.zeros_like(v)
    x = np.where(np.isfinite(x), x, 1.0)
    stops = np.asarray(ERROR_COLORMAP, float)
    pos = np.linspace(0.0, 1.0, len(stops))
    rgb = np.stack([np.interp(x, pos, stops[:, c]) for c in range(3)], axis=-1)
    return rgb.astype(np.float32)


# --------------------------------------------------------------------------- frames
def _finite_samples(result: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(t, q, q_ref) of ``result``: finite samples only, sorted by time, duplicates dropped;
    None if no sample is finite. Raises ConfigError for arrays of the wrong shapes."""
    t = np.asarray(result.t, float).reshape(-1)
    q = np.asarray(result.q, float)
    q_ref = np.asarray(result.q_ref, float)
    if q.ndim != 2 or q.shape != (t.size, n) or q_ref.shape != q.shape:
        raise ConfigError("result", f"t {t.shape}, q {q.shape}, q_ref {q_ref.shape}",
                          f"expected t (N,) and q, q_ref (N, {n}) for this robot")
    good = np.isfinite(t) & np.isfinite(q).all(axis=1) & np.isfinite(q_ref).all(axis=1)
    t, q, q_ref = t[good], q[good], q_ref[good]
    if t.size == 0:
        return None
    if np.any(np.diff(t) <= 0):
        order = np.argsort(t, kind="stable")
        t, q, q_ref = t[order], q[order], q_ref[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, q, q_ref = t[keep], q[keep], q_ref[keep]
    return t, q, q_ref


def _frame_times(duration: float, fps: float, max_frames: int) -> np.ndarray:
    count = int(math.floor(duration * fps + 1e-9)) + 1
    if count > max_frames:
        return np.linspace(0.0, duration, max_frames)
    return np.arange(count) / fps


def _interp(tt: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """q (N, n) at the times tt, linearly interpolated, held at both ends."""
    return np.column_stack([np.interp(tt, t, q[:, i]) for i in range(q.shape[1])])


def sample_runs(results: Sequence[Any], n: int, fps: float, max_frames: int
                ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray] | None], float]:
    """Animation frames of several runs on one time line.

    The time line starts at the earliest first sample and ends at the latest last one;
    frames are every ``1/fps`` s, or ``max_frames`` evenly spaced if there would be more.
    A run is interpolated linearly at the frame times and holds its first (last) sample
    before (after) its own samples.

    Args:
        results: each has ``t`` (N,) in s and ``q``, ``q_ref`` (N, n) in rad or m;
            non-finite samples are dropped and the rest sorted by time.
        n: number of joints.
        fps: frame rate, 1/s.
        max_frames: cap on the number of frames (the rate is lowered to fit).

    Returns:
        frame times from the start (s, shape (F,)); per run, q and q_ref at those times
        (rad or m, shape (F, n)), or None for a run without a finite sample; the duration
        (s).

    Raises:
        ConfigError: arrays of the wrong shape, or no run with a finite sample.
    """
    clean = [_finite_samples(r, n) for r in results]
    kept = [c for c in clean if c is not None]
    if not kept:
        raise ConfigError("result", "no finite sample", "at least one finite (t, q, q_ref) sample")
    t0 = min(float(c[0][0]) for c in kept)
    duration = max(float(c[0][-1]) for c in kept) - t0
    times = _frame_times(duration, fps, max_frames)
    tt = t0 + times
    frames = [None if c is None else (_interp(tt, c[0], c[1]), _interp(tt, c[0], c[2]))
              for c in clean]
    return times, frames, duration


def sample_frames(result: Any, n: int, fps: float, max_frames: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Animation frames of one run: every ``1/fps`` s, or ``max_frames`` evenly spaced
    (:func:`sample_runs` of the one run).

    Returns:
        frame times from the first sample (s), q and q_ref linearly interpolated at them
        (rad or m, shape (F, n)), and the duration from the first to the last sample (s).
    """
    times, frames, duration = sample_runs([result], n, fps, max_frames)
    assert frames[0] is not None  # sample_runs raises when no run has a finite sample
    q, q_ref = frames[0]
    return times, q, q_ref, duration


def check_joint_names(robot: Any, result: Any) -> None:
    """Raise ConfigError if ``result.joint_names`` (when present) differ from the robot's;
    ``result`` may be one result or a mapping name -> result."""
    for r in (result.values() if isinstance(result, Mapping) else [result]):
        names = list(getattr(r, "joint_names", []) or [])
        if names and names != list(robot.joint_names):
            raise ConfigError("result.joint_names", names,
                              f"must match the robot's joints {robot.joint_names}")


# --------------------------------------------------------------------------- geometry
# pinocchio's two messages for a mesh it cannot use: the URDF's file name, or the resolved path
_MESH_NOT_FOUND = re.compile(r"Mesh (.+?) could not be found")
_MESH_UNREADABLE = re.compile(r"Could not load resource (.+)")


def visual_geometry(robot: Any) -> pin.GeometryModel:
    """The visual geometry of ``robot`` to draw, without the meshes that cannot be loaded.

    Pinocchio refuses the whole model for one missing or unreadable mesh file. Then the
    robot's URDF is read again without the visuals that use such a file, and one warning
    names the files left out; the other parts are drawn as usual. If the geometry still
    cannot be built (a robot with no URDF file, or another error), the warning says so and
    nothing of the robot is drawn (the reference path still is): a view is an extra output
    and must not fail a run whose results were written.
    """
    try:
        return robot.visual_model()
    except ConfigError:  # a Robot built without visuals: the caller's mistake, said as such
        raise
    except (ValueError, RuntimeError, OSError) as exc:  # pinocchio / coal: a mesh file
        error: Exception = exc
    source = getattr(robot, "source", None) or {}
    urdf = source.get("urdf")
    skipped: list[str] = []
    geom = (_without_bad_meshes(robot.model, str(urdf), source.get("package_dirs") or (),
                                error, skipped) if urdf else None)
    if geom is not None:
        files = ", ".join(map(repr, skipped))
        warnings.warn(f"robot {robot.name!r}: mesh file{'s' if len(skipped) > 1 else ''} "
                      f"{files} missing or unreadable; the view is drawn without "
                      f"{'them' if len(skipped) > 1 else 'it'}", stacklevel=2)
        return geom
    lines = str(error).strip().splitlines()
    reason = next((ln.removeprefix("message: ") for ln in lines if ln.startswith("message:")),
                  lines[0] if lines else type(error).__name__)
    warnings.warn(f"robot {robot.name!r}: the visual geometry could not be loaded ({reason}); "
                  "the view shows no robot", stacklevel=2)
    return pin.GeometryModel()


def _without_bad_meshes(model: pin.Model, urdf: str, package_dirs: Any, error: Exception,
                        skipped: list[str]) -> pin.GeometryModel | None:
    """The geometry of ``model`` from the URDF file ``urdf`` with every visual whose mesh
    pinocchio reports (in ``error``, then in each retry) removed; the file names removed are
    appended to ``skipped``. None if a reported mesh cannot be matched or the file read.

    ``package_dirs``: the mesh folders the robot was loaded with; as in
    :func:`~tdcac_arm.robot_loading.load_urdf`, none means the URDF's own folder.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError):
        return None
    dirs = [str(d) for d in package_dirs] or [str(Path(urdf).parent)]
    for _ in range(sum(1 for _ in root.iter("mesh")) + 1):
        bad = [(link, vis, name) for link, vis, name in _mesh_visuals(root)
               if _is_reported(name, error)]
        if not bad:
            return None
        for link, vis, name in bad:
            link.remove(vis)
            if name not in skipped:
                skipped.append(name)
        try:
            return pin.buildGeomFromUrdfString(model, ET.tostring(root, encoding="unicode"),
                                               pin.GeometryType.VISUAL, package_dirs=dirs)
        except ValueError as exc:  # the next bad mesh
            error = exc
    return None


def _mesh_visuals(root: ET.Element) -> list[tuple[ET.Element, ET.Element, str]]:
    """(link, visual, mesh file name as written) of every mesh visual of a URDF."""
    out = []
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is not None:
                out.append((link, vis, mesh.get("filename", "")))
    return out


def _is_reported(name: str, error: Exception) -> bool:
    """Whether pinocchio's ``error`` is about the mesh the URDF calls ``name``."""
    text = str(error)
    m = _MESH_NOT_FOUND.search(text)
    if m:
        return m.group(1).strip() == name
    m = _MESH_UNREADABLE.search(text)
    if not m:
        return False
    # the resolved path ends with the name written (less its package:// or file:// prefix)
    resolved = os.path.normpath(m.group(1).strip())
    tail = os.path.normpath(re.sub(r"^(package|file)://", "", name).lstrip("/")) if name else ""
    return bool(tail) and (resolved == tail or resolved.endswith(os.sep + tail))


# --------------------------------------------------------------------------- robot copies
class _Part:
    """One copy of the robot in the scene (pinocchio MeshcatVisualizer under a root node)."""

    def __init__(self, vis: Any, robot: Any, geom: pin.GeometryModel, root: str,
                 mode: str | None = None, rgb: Sequence[float] = GHOST_RGB,
                 opacity: float = GHOST_OPACITY) -> None:
        """``mode``: None (the robot, meshes loaded by pinocchio's MeshcatVisualizer);
        "copy" (another robot: node transforms only, the page clones the loaded robot's
        meshes into them); "clone" (a ghost: node transforms only, the page clones the
        meshes and makes them translucent ``rgb``/``opacity``) or "primitive" (a ghost of
        translucent primitives sent from Python, for a live viewer). Ghosts leave out the
        parts fixed to the base, which never differ from the robot's."""
        from pinocchio.visualize import MeshcatVisualizer

        self.model = robot.model
        self.geom = geom
        self.data = self.model.createData()
        self.gdata = pin.GeometryData(geom)
        self.root = root
        objs = geom.geometryObjects
        if mode is None:
            viz = MeshcatVisualizer(self.model, None, geom)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "no get_image" (meshcat 0.3)
                viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=root)
            self.index = list(range(len(objs)))
            self.nodes = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in objs]
            return
        # same node names as MeshcatVisualizer uses
        self.index = [i for i, g in enumerate(objs)
                      if mode == "copy" or (g.parentJoint != 0
                                            and (mode == "clone" or _is_primitive(g)))]
        self.nodes = [f"{root}/visuals/{objs[i].name}" for i in self.index]
        if mode == "primitive":
            import meshcat.geometry as mg

            loader = MeshcatVisualizer(self.model, None, geom)
            for i, node in zip(self.index, self.nodes):
                obj = loader.loadPrimitive(objs[i])
                if isinstance(obj, mg.Geometry):
                    vis[node].set_object(obj, _ghost_material(rgb, opacity))

    def placements(self, q: np.ndarray) -> list[np.ndarray]:
        """World 4x4 placement (m) of each drawn geometry at joint positions ``q``."""
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geom, self.gdata)
        return [self.gdata.oMg[i].homogeneous for i in self.index]

    def show(self, vis: Any, q: np.ndarray) -> None:
        """Static placement (meshcat applies meshScale through the node transform)."""
        scales = [np.asarray(self.geom.geometryObjects[i].meshScale, float).ravel()
                  for i in self.index]
        for node, s, T in zip(self.nodes, scales, self.placements(q)):
            vis[node].set_transform(T @ np.diag(np.concatenate([s, [1.0]])))

    def key(self, frame: Any, q: np.ndarray) -> None:
        """Animation keyframe: position + quaternion only, so meshScale is left untouched."""
        for node, T in zip(self.nodes, self.placements(q)):
            frame[node].set_transform(T)


def _ghost_material(rgb: Sequence[float] = GHOST_RGB, opacity: float = GHOST_OPACITY) -> Any:
    import meshcat.geometry as mg

    r, g, b = (int(round(255 * c)) for c in rgb)
    return mg.MeshPhongMaterial(color=(r << 16) + (g << 8) + b, transparent=True,
                                opacity=opacity, depthWrite=False, polygonOffset=True,
                                polygonOffsetFactor=2, polygonOffsetUnits=8)


def _is_primitive(g: pin.GeometryObject) -> bool:
    try:
        import coal

        return isinstance(g.geometry, coal.ShapeBase)
    except ImportError:  # pragma: no cover
        return not g.meshPath


# --------------------------------------------------------------------------- view
def _bounds(parts_qs: list[tuple[_Part, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned world box around every geometry's local AABB over (a subset of) frames."""
    corners = []
    actual = parts_qs[0][0]
    for i in actual.index:
        g = actual.geom.geometryObjects[i]
        try:
            g.geometry.computeLocalAABB()
            a, b = np.array(g.geometry.aabb_local.min_), np.array(g.geometry.aabb_local.max_)
        except Exception:
            a, b = -0.05 * np.ones(3), 0.05 * np.ones(3)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or np.any(b - a > 100):
            a, b = -0.05 * np.ones(3), 0.05 * np.ones(3)
        box = np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1])
                        for z in (a[2], b[2])])
        corners.append(box * np.asarray(g.meshScale, float).ravel())
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for part, qs in parts_qs:
        step = max(1, len(qs) // 40)
        sub = [corners[actual.index.index(i)] for i in part.index]
        for q in list(qs[::step]) + [qs[-1]]:
            for T, c in zip(part.placements(q), sub):
                p = c @ T[:3, :3].T + T[:3, 3]
                lo = np.minimum(lo, p.min(axis=0))
                hi = np.maximum(hi, p.max(axis=0))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        lo, hi = -0.5 * np.ones(3), 0.5 * np.ones(3)
    return lo, hi


def _three(p: np.ndarray) -> tuple[float, float, float]:
    """World (Z up) -> meshcat's camera frame (three.js, Y up): (x, y, z) -> (x, z, -y)."""
    return float(p[0]), float(p[2]), float(-p[1])


def _setup_view(vis: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float, float]:
    """Camera looking at the scene box, a floor grid under it; returns the target (Y up).

    meshcat 0.3's orbit controls always look at the origin of the camera's frame, so the
    camera is placed in absolute coordinates and the exported page moves the orbit target
    (templates/page_script.html); a live viewer keeps looking at the world origin.
    """
    import meshcat.geometry as mg

    center = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.05)
    dist = 0.95 * radius / math.sin(0.5 * _FOV_Y)
    eye = center + _VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION) * dist
    vis["/Cameras/default"].set_transform(np.eye(4))
    vis["/Cameras/default/rotated/<object>"].set_property("position", list(_three(eye)))
    vis["/Axes"].set_property("visible", False)
    # meshcat's 20 m grid is hidden: a grid sized to the scene, on the floor of the box
    vis["/Grid"].set_property("visible", False)
    half = 1.5 * max(float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.1)
    step = _nice(half / 4)
    n = int(math.ceil(half / step))
    cx, cy = (round(float(center[i]) / step) * step for i in (0, 1))
    z = float(lo[2])
    segs = []
    for k in range(-n, n + 1):
        segs += [[cx + k * step, cy - n * step, z], [cx + k * step, cy + n * step, z],
                 [cx - n * step, cy + k * step, z], [cx + n * step, cy + k * step, z]]
    vis["floor_grid"].set_object(mg.LineSegments(
        mg.PointsGeometry(np.array(segs, np.float32).T),
        mg.LineBasicMaterial(color=0x8a8a9a)))
    return _three(center)


def _trace(vis: Any, robot: Any, qs: np.ndarray, node: str,
           colors: np.ndarray | None = None) -> str:
    """Draw the path of the model's last frame (the tool) over ``qs``; return its name.

    ``colors``: RGB in [0, 1] per configuration, shape (len(qs), 3); None = the reference
    path's green."""
    import meshcat.geometry as mg

    model = robot.model
    data = model.createData()
    fid = model.nframes - 1
    pts = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        pts[k] = data.oMf[fid].translation
    rgb = None if colors is None else np.asarray(colors, np.float32).reshape(len(qs), 3)
    if len(pts) < 2:
        pts = np.vstack([pts, pts])
        rgb = None if rgb is None else np.vstack([rgb, rgb])
    if rgb is None:
        material = mg.LineBasicMaterial(color=TRACE_COLOR, transparent=True, depthTest=False)
        points = mg.PointsGeometry(pts.T.astype(np.float32))
    else:
        material = mg.LineBasicMaterial(vertexColors=True, transparent=True, depthTest=False)
        points = mg.PointsGeometry(pts.T.astype(np.float32), color=rgb.T.copy())
    vis[node].set_object(mg.Line(points, material))
    vis[f"{node}/<object>"].set_property("renderOrder", 10)  # over the translucent ghosts
    return model.frames[fid].name


# --------------------------------------------------------------------------- the scene
@dataclass(frozen=True, eq=False)
class ControllerView:
    """One run in a :class:`Scene`.

    Attributes:
        name: the controller's name as given (a dict key, or the result's metadata).
        key: its meshcat node name (:func:`node_keys`); its nodes are under ``path``.
        path: ``controllers/<key>``.
        max_error: largest ``|q - q_ref|`` of each joint over the run's finite samples,
            rad or m, shape (n,).
        end: time of the run's last sample from the scene's start, s.
        diverged: the divergence message of a run that diverged, else None.
        own_reference: its reference ghost and path are in its own group (the runs'
            references differ), not the shared ``reference`` nodes.
    """

    name: str
    key: str
    path: str
    max_error: np.ndarray
    end: float
    diverged: str | None
    own_reference: bool


@dataclass(frozen=True, eq=False)
class Scene:
    """What :func:`build_scene` loaded into a viewer, and the frames to play.

    Attributes:
        times: frame times from the start, s, shape (F,).
        duration: time from the first to the last sample, s.
        prismatic_scale: display magnification of prismatic displacements (1 = true scale).
        ghost: whether a translucent reference copy of the robot was added.
        trace_frame: name of the frame whose paths are drawn (None: no path).
        target: orbit-camera target, m, in meshcat's Y-up camera frame.
        parts: each robot copy with its displayed joint positions per frame, rad or m,
            shape (F, n); the first run's simulated robot first.
        controllers: the runs shown, in order (the first is visible at first).
        skipped: names of the runs left out (no finite sample).
        error_magnification: ``k`` of the error ghost (None: no error shown).
        error_ghost: whether a translucent error copy of the robot was added.
        error_unit, error_factor: unit of the error labels and the factor from SI to it.
        error_top: the error at the top of the colour scale, rad or m (the largest error of
            the runs that did not diverge, or of all runs if each diverged).
        source: node path of the robot whose meshes the page clones (None: nothing to clone).
        clones: (node path, "robot" | "reference" | "error") of each copy whose meshes the
            exported page clones from ``source``: opaque, or translucent in that colour.
        groups: node paths per category ("robot", "reference", "error") that the page
            shows or hides together.
    """

    times: np.ndarray
    duration: float
    prismatic_scale: float
    ghost: bool
    trace_frame: str | None
    target: tuple[float, float, float]
    parts: tuple[tuple[_Part, np.ndarray], ...]
    controllers: tuple[ControllerView, ...] = ()
    skipped: tuple[str, ...] = ()
    error_magnification: float | None = None
    error_ghost: bool = False
    error_unit: str = "mrad"
    error_factor: float = 1e3
    error_top: float = 0.0
    source: str | None = None
    clones: tuple[tuple[str, str], ...] = ()
    groups: dict[str, list[str]] = field(default_factory=dict)

    def show_frame(self, vis: Any, k: int) -> None:
        """Place every robot copy at frame ``k`` (a live update of the viewer)."""
        for part, qs in self.parts:
            part.show(vis, qs[k])

    def animation(self, vis: Any) -> Any:
        """A meshcat Animation with one keyframe per frame, playing at real speed."""
        import meshcat.animation as ma

        times = self.times
        fps = (len(times) - 1) / times[-1] if len(times) > 1 and times[-1] > 0 else 30.0
        anim = ma.Animation(default_framerate=fps)
        for k in range(len(times)):
            with anim.at_frame(vis, k) as frame:
                for part, qs in self.parts:
                    part.key(frame, qs[k])
        return anim


def build_scene(vis: Any, robot: Any, results: Any, *, fps: float, max_frames: int,
                show_reference: bool, prismatic_scale: float | None, live: bool,
                show_error: bool = True, error_magnification: float | None = None) -> Scene:
    """Load the runs into the meshcat Visualizer ``vis`` at the first frame, with camera
    and floor grid: per run the robot (and, with ``show_error``, the magnified error ghost
    and its tool path), and with ``show_reference`` the reference ghost and tool path.

    Args:
        robot: the :class:`~tdcac_arm.Robot` the runs were simulated with.
        results: one Result or a mapping name -> Result (:func:`as_runs`). A run without
            any finite sample is left out with a warning (an error if every run is so).
        fps: frame rate, 1/s; max_frames: cap on the frame count (see :func:`sample_runs`).
        prismatic_scale: dimensionless display magnification, None = automatic.
        live: for a live viewer, which cannot clone or restyle meshes: every run's robot
            loads its meshes and ghosts are drawn for primitive shapes only. Otherwise the
            first run's robot loads the meshes and the exported page clones them into
            every other copy (no second copy of the mesh data).
        show_error: add each run's error ghost and error tool path.
        error_magnification: ``k``, dimensionless; None = :func:`auto_error_magnification`.
    """
    runs = as_runs(results)
    names = list(runs)
    keys = node_keys(names)
    times, frames, duration = sample_runs(list(runs.values()), robot.n, fps, max_frames)
    skipped = tuple(name for name, f in zip(names, frames) if f is None)
    if skipped:
        warnings.warn(f"no finite sample in the run{'s' if len(skipped) > 1 else ''} of "
                      f"{', '.join(map(repr, skipped))}; the view leaves "
                      f"{'them' if len(skipped) > 1 else 'it'} out", stacklevel=3)
    shown = [(name, key, runs[name], f) for name, key, f in zip(names, keys, frames)
             if f is not None]
    all_q = [a for *_, f in shown for a in f]
    scale = (auto_prismatic_scale(robot, *all_q) if prismatic_scale is None
             else float(prismatic_scale))
    # every run's full-resolution errors (the frames may step over a peak) and last time
    full: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for name, _, r, _ in shown:
        c = _finite_samples(r, robot.n)
        assert c is not None  # a run with frames has finite samples
        full[name] = c
    max_err = {name: np.abs(c[1] - c[2]).max(axis=0) for name, c in full.items()}
    start = min(float(c[0][0]) for c in full.values())
    diverged = {name: (str(r.diverged) if getattr(r, "diverged", None) is not None else None)
                for name, _, r, _ in shown}
    calm = [name for name in max_err if diverged[name] is None] or list(max_err)
    k = None
    if show_error:
        k = (auto_error_magnification(robot, [max_err[n] for n in calm], scale)
             if error_magnification is None else float(error_magnification))
    top = max((float(max_err[n].max()) for n in calm), default=0.0)
    ref0 = shown[0][3][1]
    shared = show_reference and all(
        np.allclose(f[1], ref0, rtol=0.0, atol=1e-9) for *_, f in shown)

    geom = visual_geometry(robot)
    parts: list[tuple[_Part, np.ndarray]] = []
    framed: list[tuple[_Part, np.ndarray]] = []  # the copies the camera frames
    clones: list[tuple[str, str]] = []
    groups: dict[str, list[str]] = {"robot": [], "reference": [], "error": []}
    views: list[ControllerView] = []
    ghost = error_ghost = False
    trace: str | None = None
    ghost_mode = "primitive" if live else "clone"

    def add_ghost(root: str, qs: np.ndarray, rgb: Sequence[float], opacity: float,
                  style: str) -> bool:
        copy = _Part(vis, robot, geom, root, mode=ghost_mode, rgb=rgb, opacity=opacity)
        if not copy.index:
            return False
        parts.append((copy, qs))
        if style == "reference":
            framed.append((copy, qs))
        if not live:
            clones.append((f"{root}/visuals", style))
        return True

    for j, (name, key, _, (q, q_ref)) in enumerate(shown):
        path = f"{CONTROLLERS_NODE}/{key}"
        root = f"{path}/{ROBOT_NODE}"
        mode = None if (j == 0 or live) else "copy"
        part = _Part(vis, robot, geom, root, mode=mode)
        parts.append((part, display_configurations(robot, q, scale)))
        framed.append(parts[-1])
        groups["robot"].append(root)
        if mode == "copy" and part.index:
            clones.append((f"{root}/visuals", "robot"))
        own = show_reference and not shared
        if own:
            qrd = display_configurations(robot, q_ref, scale)
            ghost = add_ghost(f"{path}/{REFERENCE_NODE}", qrd, GHOST_RGB, GHOST_OPACITY,
                              "reference") or ghost
            trace = _trace(vis, robot, qrd, f"{path}/{REFERENCE_NODE}_trace")
            groups["reference"] += [f"{path}/{REFERENCE_NODE}", f"{path}/{REFERENCE_NODE}_trace"]
        if k is not None:
            qe = display_configurations(robot, magnified_error_configurations(q, q_ref, k), scale)
            error_ghost = add_ghost(f"{path}/{ERROR_NODE}", qe, ERROR_RGB, ERROR_OPACITY,
                                    "error") or error_ghost
            trace = _trace(vis, robot, qe, f"{path}/{ERROR_NODE}_trace",
                           colors=error_colors(error_magnitude(q, q_ref), top))
            groups["error"] += [f"{path}/{ERROR_NODE}", f"{path}/{ERROR_NODE}_trace"]
        views.append(ControllerView(name=name, key=key, path=path, max_error=max_err[name],
                                    end=float(full[name][0][-1]) - start,
                                    diverged=diverged[name], own_reference=own))
    if shared:
        qrd = display_configurations(robot, ref0, scale)
        ghost = add_ghost(REFERENCE_NODE, qrd, GHOST_RGB, GHOST_OPACITY, "reference")
        trace = _trace(vis, robot, qrd, f"{REFERENCE_NODE}_trace")
        groups["reference"] += [REFERENCE_NODE, f"{REFERENCE_NODE}_trace"]
    for view in views[1:]:
        vis[view.path].set_property("visible", False)
    for part, qs in parts:
        part.show(vis, qs[0])
    lo, hi = _bounds(framed)
    target = _setup_view(vis, lo, hi)
    unit, factor = error_unit(robot)
    source = f"{CONTROLLERS_NODE}/{shown[0][1]}/{ROBOT_NODE}/visuals"  # the meshes sent
    return Scene(times=times, duration=duration, prismatic_scale=scale, ghost=ghost,
                 trace_frame=trace, target=target, parts=tuple(parts),
                 controllers=tuple(views), skipped=skipped, error_magnification=k,
                 error_ghost=error_ghost, error_unit=unit, error_factor=factor, error_top=top,
                 source=source if clones else None, clones=tuple(clones), groups=groups)
