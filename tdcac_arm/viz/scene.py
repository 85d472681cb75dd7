"""The meshcat scene of a run: what is drawn and where it is at every animation frame.

Owns the frame sampling of a result, the display magnification of prismatic joints, the
robot and its translucent reference "ghost" as meshcat nodes, the reference tool path,
the camera and floor grid, and the animation keyframes. :mod:`.animation` (static HTML)
and :mod:`.live` (live viewer) both build their view with :func:`build_scene`.

Prismatic joints are often moved by a few millimetres, invisible next to a 0.4 m rail:
``prismatic_scale`` magnifies the *displayed* displacement of every prismatic joint about
its home position, ``q_shown = home + s * (q - home)`` (revolute joints are never scaled).

A visual mesh file that is missing or cannot be read does not stop the view: the robot is
drawn without that part, and one warning names the file (:func:`visual_geometry`).
"""

from __future__ import annotations

import math
import os
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import ConfigError

__all__ = ["Scene", "build_scene", "auto_prismatic_scale", "display_configurations",
           "sample_frames", "check_joint_names", "visual_geometry", "ROBOT_NODE", "REFERENCE_NODE",
           "GHOST_RGB", "GHOST_OPACITY"]

ROBOT_NODE = "robot"
REFERENCE_NODE = "reference"
GHOST_RGB = (0.25, 0.55, 1.0)
GHOST_OPACITY = 0.35
TRACE_COLOR = 0x22AA22
_VIEW_DIRECTION = np.array([0.55, -1.0, 0.6])  # camera offset from the target, world frame
_FOV_Y = math.radians(75.0)  # meshcat's default perspective camera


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


def sample_frames(result: Any, n: int, fps: float, max_frames: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Animation frames of ``result``: every ``1/fps`` s, or ``max_frames`` evenly spaced.

    Non-finite samples are dropped and the rest sorted by time (duplicates dropped).

    Args:
        result: has ``t`` (N,) in s and ``q``, ``q_ref`` (N, n) in rad or m.
        n: number of joints.
        fps: frame rate, 1/s.
        max_frames: cap on the number of frames (the rate is lowered to fit).

    Returns:
        frame times from the first sample (s), q and q_ref linearly interpolated at them
        (rad or m, shape (F, n)), and the duration from the first to the last sample (s).
    """
    t = np.asarray(result.t, float).reshape(-1)
    q = np.asarray(result.q, float)
    q_ref = np.asarray(result.q_ref, float)
    if q.ndim != 2 or q.shape != (t.size, n) or q_ref.shape != q.shape:
        raise ConfigError("result", f"t {t.shape}, q {q.shape}, q_ref {q_ref.shape}",
                          f"expected t (N,) and q, q_ref (N, {n}) for this robot")
    good = np.isfinite(t) & np.isfinite(q).all(axis=1) & np.isfinite(q_ref).all(axis=1)
    t, q, q_ref = t[good], q[good], q_ref[good]
    if t.size == 0:
        raise ConfigError("result", "no finite sample", "at least one finite (t, q, q_ref) sample")
    if np.any(np.diff(t) <= 0):
        order = np.argsort(t, kind="stable")
        t, q, q_ref = t[order], q[order], q_ref[order]
        keep = np.concatenate([[True], np.diff(t) > 0])
        t, q, q_ref = t[keep], q[keep], q_ref[keep]
    duration = float(t[-1] - t[0])
    count = int(math.floor(duration * fps + 1e-9)) + 1
    if count > max_frames:
        times = np.linspace(0.0, duration, max_frames)
    else:
        times = np.arange(count) / fps
    tt = t[0] + times
    qi = np.column_stack([np.interp(tt, t, q[:, i]) for i in range(n)])
    qri = np.column_stack([np.interp(tt, t, q_ref[:, i]) for i in range(n)])
    return times, qi, qri, duration


def check_joint_names(robot: Any, result: Any) -> None:
    """Raise ConfigError if ``result.joint_names`` (when present) differ from the robot's."""
    names = list(getattr(result, "joint_names", []) or [])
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
                 ghost: str | None = None) -> None:
        """``ghost``: None (the robot, loaded by pinocchio's MeshcatVisualizer), "clone"
        (node transforms only; the page clones the robot's meshes into them) or "primitive"
        (translucent primitives sent from Python). Ghosts leave out the parts fixed to the
        base, which never differ from the robot's."""
        from pinocchio.visualize import MeshcatVisualizer

        self.model = robot.model
        self.geom = geom
        self.data = self.model.createData()
        self.gdata = pin.GeometryData(geom)
        objs = geom.geometryObjects
        if ghost is None:
            viz = MeshcatVisualizer(self.model, None, geom)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "no get_image" (meshcat 0.3)
                viz.initViewer(viewer=vis)
            viz.loadViewerModel(rootNodeName=root)
            self.index = list(range(len(objs)))
            self.nodes = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in objs]
            return
        # same node names as MeshcatVisualizer uses
        self.index = [i for i, g in enumerate(objs) if g.parentJoint != 0
                      and (ghost == "clone" or _is_primitive(g))]
        self.nodes = [f"{root}/visuals/{objs[i].name}" for i in self.index]
        if ghost == "primitive":
            import meshcat.geometry as mg

            loader = MeshcatVisualizer(self.model, None, geom)
            for i, node in zip(self.index, self.nodes):
                obj = loader.loadPrimitive(objs[i])
                if isinstance(obj, mg.Geometry):
                    vis[node].set_object(obj, _ghost_material())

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


def _ghost_material() -> Any:
    import meshcat.geometry as mg

    r, g, b = (int(round(255 * c)) for c in GHOST_RGB)
    return mg.MeshPhongMaterial(color=(r << 16) + (g << 8) + b, transparent=True,
                                opacity=GHOST_OPACITY, depthWrite=False, polygonOffset=True,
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


def _trace(vis: Any, robot: Any, qs: np.ndarray, node: str) -> str:
    """Draw the path of the model's last frame (the tool) over ``qs``; return its name."""
    import meshcat.geometry as mg

    model = robot.model
    data = model.createData()
    fid = model.nframes - 1
    pts = np.empty((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        pts[k] = data.oMf[fid].translation
    if len(pts) < 2:
        pts = np.vstack([pts, pts])
    vis[node].set_object(mg.Line(mg.PointsGeometry(pts.T.astype(np.float32)),
                                 mg.LineBasicMaterial(color=TRACE_COLOR, transparent=True,
                                                      depthTest=False)))
    return model.frames[fid].name


# --------------------------------------------------------------------------- the scene
@dataclass(frozen=True, eq=False)
class Scene:
    """What :func:`build_scene` loaded into a viewer, and the frames to play.

    Attributes:
        times: frame times from the first sample, s, shape (F,).
        duration: time from the first to the last sample, s.
        prismatic_scale: display magnification of prismatic displacements (1 = true scale).
        ghost: whether a translucent reference copy of the robot was added.
        trace_frame: name of the frame whose reference path is drawn (None: no path).
        target: orbit-camera target, m, in meshcat's Y-up camera frame.
        parts: each robot copy with its displayed joint positions per frame, rad or m,
            shape (F, n); the simulated robot first.
    """

    times: np.ndarray
    duration: float
    prismatic_scale: float
    ghost: bool
    trace_frame: str | None
    target: tuple[float, float, float]
    parts: tuple[tuple[_Part, np.ndarray], ...]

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


def build_scene(vis: Any, robot: Any, result: Any, *, fps: float, max_frames: int,
                show_reference: bool, prismatic_scale: float | None, live: bool) -> Scene:
    """Load the robot (and, with ``show_reference``, its ghost and reference tool path)
    into the meshcat Visualizer ``vis``, at the first frame, with camera and floor grid.

    Args:
        robot, result: as in :func:`~tdcac_arm.viz.animation.export_animation_html`.
        fps: frame rate, 1/s; max_frames: cap on the frame count (see :func:`sample_frames`).
        prismatic_scale: dimensionless display magnification, None = automatic.
        live: for a live viewer, which cannot restyle meshes: the ghost is drawn for
            primitive shapes only. Otherwise the exported page clones the robot's meshes
            into the ghost (no second copy of the mesh data) and makes them translucent.
    """
    times, q, q_ref, duration = sample_frames(result, robot.n, fps, max_frames)
    scale = (auto_prismatic_scale(robot, q, q_ref) if prismatic_scale is None
             else float(prismatic_scale))
    qd = display_configurations(robot, q, scale)
    qrd = display_configurations(robot, q_ref, scale)
    geom = visual_geometry(robot)
    parts = [(_Part(vis, robot, geom, ROBOT_NODE), qd)]
    ghost, trace = False, None
    if show_reference:
        copy = _Part(vis, robot, geom, REFERENCE_NODE, ghost="primitive" if live else "clone")
        if copy.index:
            parts.append((copy, qrd))
            ghost = True
        trace = _trace(vis, robot, qrd, f"{REFERENCE_NODE}_trace")
    for part, qs in parts:
        part.show(vis, qs[0])
    lo, hi = _bounds(parts)
    target = _setup_view(vis, lo, hi)
    return Scene(times=times, duration=duration, prismatic_scale=scale, ghost=ghost,
                 trace_frame=trace, target=target, parts=tuple(parts))
