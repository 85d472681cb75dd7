"""The robot's visual geometry and its copies as meshcat nodes.

Owns loading the visual geometry to draw, with the handling of missing or unreadable
mesh files, the copies of the robot in a scene (:class:`_Part`: the robot, other runs'
robots and the translucent ghosts) with their placements at joint positions, and the
world box around them that the camera frames. :mod:`.scene` places the copies.

A visual mesh file that is missing or cannot be read does not stop the view: the robot is
drawn without that part, and one warning names the file (:func:`visual_geometry`).
"""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from .error_view import GHOST_OPACITY, GHOST_RGB

__all__ = ["visual_geometry"]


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

        self.robot = robot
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
        """World 4x4 placement (m) of each drawn geometry at joint positions ``q`` (n,)."""
        pin.forwardKinematics(self.model, self.data, self.robot.configuration(q))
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
