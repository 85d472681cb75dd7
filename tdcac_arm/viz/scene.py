"""The meshcat scene of runs: what is drawn and where it is at every animation frame.

Owns the meshcat tree of the runs' robot copies, the reference and error tool paths,
the camera and floor grid, and the animation keyframes. The frames come from
:mod:`.frames`, the magnifications and error colours from :mod:`.error_view`, the
robot's geometry and its copies from :mod:`.geometry`. :mod:`.animation` (static HTML)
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
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .error_view import (ERROR_OPACITY, ERROR_RGB, GHOST_OPACITY, GHOST_RGB, _nice,
                         auto_error_magnification, auto_prismatic_scale, display_configurations,
                         error_colors, error_magnitude, error_unit, magnified_error_configurations)
from .frames import _finite_samples, as_runs, node_keys, sample_runs
from .geometry import _bounds, _Part, visual_geometry

__all__ = ["Scene", "ControllerView", "build_scene", "CONTROLLERS_NODE", "ROBOT_NODE",
           "REFERENCE_NODE", "ERROR_NODE"]

CONTROLLERS_NODE = "controllers"
ROBOT_NODE = "robot"
REFERENCE_NODE = "reference"
ERROR_NODE = "error"
TRACE_COLOR = 0x22AA22          # the reference tool path
_VIEW_DIRECTION = np.array([0.55, -1.0, 0.6])  # camera offset from the target, world frame
_FOV_Y = math.radians(75.0)  # meshcat's default perspective camera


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
        pin.framesForwardKinematics(model, data, robot.configuration(q))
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
