"""The offline animation: one self-contained meshcat HTML file of one or several runs.

:func:`export_animation_html` writes a static page (meshcat's viewer JavaScript, the
meshes and the animation are all inlined, so it opens offline in any WebGL browser) of one
:class:`~tdcac_arm.result.Result` or of a dict name -> Result, one per controller (e.g.
every controller a scenario ran).

Design: **one controller at a time, selectable in the page.** Every run is in the scene,
all playing on one time line (a run that ended early, say diverged, holds its last sample),
each in its own group of nodes (see :mod:`.scene`); a selector in the caption (top left)
shows one group and hides the others, so six controllers never crowd one view and the
camera, time and speed stay where they are when switching. Per controller:

* the robot, solid, driven by the simulated joint positions ``q``;
* a translucent magenta **error ghost**, the robot at ``q_ref + k (q - q_ref)``: errors of a
  few mrad are invisible at true scale, so the ghost's distance from the reference is the
  error magnified ``k`` times. ``k`` is one for all controllers (they compare at one
  scale), chosen so that the largest error of the runs that did not diverge shows as about
  0.2 rad (revolute) or 2 cm (prismatic), rounded to 1, 2 or 5 times a power of ten
  (``error_magnification`` sets it); the caption states it ("error magnified 20×");
* the error ghost's tool path, coloured by the frame's largest joint ``|error|`` from
  yellow (0) to dark red (the largest error of those runs), with a colour bar in the
  caption labelled in mrad (revolute joints) or mm (prismatic joints); each controller's
  own largest error is in the selector and the caption.

Shared by all (with ``show_reference``): a translucent blue reference ghost driven by
``q_ref`` and a green line tracing the reference path of the model's last frame (the tool
frame, e.g. ``tool0`` for the UR5), computed with Pinocchio forward kinematics.

The animation loops at real speed (its time line is the results' ``t``, decimated to
``fps``, at most ``max_frames`` frames, so the page grows with the number of controllers
times ``max_frames``, not with the run's length); meshcat's control panel (top right) can
pause, scrub and change its speed. The caption's check boxes show or hide the robot, the
reference and the error. Options read from the URL fragment when the file is opened:

* ``file.html#t=0.5``: pause at 0.5 s after the start of the animation;
* ``file.html#controller=tdcac``: show that controller first;
* ``file.html#hide=reference`` (comma separated ``robot``, ``reference``, ``error``): hide
  the robots, the reference (ghost and path) or the error (ghost and path); they combine:
  ``#controller=pid&t=1&hide=robot``.

Prismatic motion is magnified for display (see :mod:`.scene`); the factor used is printed
in the page caption. The export is deterministic (the same runs give the same scene) and a
robot whose mesh files are missing is drawn without them. This module owns the page
itself: meshcat's HTML is post-processed with the templates in ``templates/``
(``string.Template`` placeholders, ``${name}``).
"""

from __future__ import annotations

import contextlib
import functools
import html as _html
import itertools
import json
import re
import threading
import uuid
import warnings
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any, Iterator

import numpy as np

from .._params import positive_float, positive_int
from ..io import atomic_write_text
from .error_view import ERROR_COLORMAP, ERROR_OPACITY, ERROR_RGB, GHOST_OPACITY, GHOST_RGB
from .frames import as_runs, check_joint_names, controller_name
from .scene import Scene, build_scene
from .server import meshcat_server

__all__ = ["export_animation_html"]

# meshcat 0.3's static page replays each scene command with one fetch of a data: URL
_FETCH = re.compile(
    r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)\s*'
    r"\.then\(res => res\.arrayBuffer\(\)\)\s*"
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);")
_VIEWER = "var viewer = new MeshCat.Viewer"


@functools.lru_cache(maxsize=None)
def _template(name: str) -> Template:
    """A page fragment shipped in the package's ``templates/`` folder."""
    return Template((resources.files(__package__) / "templates" / name)
                    .read_text(encoding="utf-8"))


def export_animation_html(robot: Any, results: Any, path: str | Path, *, fps: float = 30,
                          show_reference: bool = True, show_error: bool = True,
                          error_magnification: float | None = None, max_frames: int = 600,
                          prismatic_scale: float | None = None, loop: bool = True) -> Path:
    """Write a self-contained, offline meshcat HTML animation of runs on ``robot``.

    Args:
        robot: the :class:`~tdcac_arm.Robot` the results were simulated with.
        results: one :class:`~tdcac_arm.result.Result` (``t`` in s, ``q``, ``q_ref`` in
            rad or m), or a dict controller name -> Result (shown one at a time, chosen in
            the page; the first at first). A run without any finite sample is left out
            with a warning (an error when no run has one).
        path: output file (written atomically; parent folders are created).
        fps: animation frame rate, 1/s; samples are linearly interpolated at these times.
        show_reference: add the translucent reference ghost and the reference tool path.
        show_error: add each run's magnified error ghost and error-coloured tool path.
        error_magnification: the error ghost's magnification ``k``, dimensionless;
            ``None`` = automatic (see the module docstring), ``1`` = true scale.
        max_frames: cap on the number of frames, at least 2 (the frame rate is lowered to
            fit; the animation still plays at real speed).
        prismatic_scale: display magnification of prismatic joint motion, dimensionless
            (see :mod:`.scene`); ``None`` = automatic, ``1`` = true scale.
        loop: repeat the animation (otherwise it plays once).

    Returns:
        the path written.
    """
    fps = positive_float("fps", fps)
    max_frames = positive_int("max_frames", max_frames, min_value=2)
    if prismatic_scale is not None:
        positive_float("prismatic_scale", prismatic_scale)
    if error_magnification is not None:
        error_magnification = positive_float("error_magnification", error_magnification)
    runs = as_runs(results)
    check_joint_names(robot, runs)
    named = isinstance(results, Mapping) or controller_name(results) is not None
    with meshcat_server() as vis, _sequential_uuids():
        scene = build_scene(vis, robot, runs, fps=fps, max_frames=max_frames,
                            show_reference=show_reference, prismatic_scale=prismatic_scale,
                            live=False, show_error=show_error,
                            error_magnification=error_magnification)
        vis.set_animation(scene.animation(vis), play=True,
                          repetitions=1_000_000 if loop else 1)
        page = vis.static_html()
    caption, title = _caption(robot, runs, scene, named)
    page = _postprocess(page, scene, caption=caption, title=title)
    return atomic_write_text(path, page)


class _UuidModule:
    """Stands in for the ``uuid`` module inside ``meshcat.geometry``, whose objects are
    named by ``uuid1()`` (time and host): during :func:`_sequential_uuids` in this thread,
    ``uuid1()`` counts from 1 instead, so that the same runs give the same page, byte for
    byte; elsewhere it is ``uuid.uuid1``."""

    _local = threading.local()

    def uuid1(self, *args: Any, **kwargs: Any) -> uuid.UUID:
        counter = getattr(self._local, "counter", None)
        if counter is None:
            return uuid.uuid1(*args, **kwargs)
        return uuid.UUID(int=next(counter))

    def __getattr__(self, name: str) -> Any:
        return getattr(uuid, name)


_UUIDS = _UuidModule()


@contextlib.contextmanager
def _sequential_uuids() -> Iterator[None]:
    """meshcat objects created in this block (this thread) get the UUIDs 1, 2, 3, ..."""
    import meshcat.geometry as mg

    mg.uuid = _UUIDS  # idempotent; the same as the uuid module elsewhere
    outer = getattr(_UuidModule._local, "counter", None)
    _UuidModule._local.counter = itertools.count(1)
    try:
        yield
    finally:
        _UuidModule._local.counter = outer


def _postprocess(page: str, scene: Scene, *, caption: str, title: str) -> str:
    """Run the scene commands synchronously, in order, then copy and style the meshes of
    the other robot copies, and add the caption and the page's options.

    meshcat's static page replays every command with ``fetch(data:...)``; those resolve
    asynchronously and in no guaranteed order. Decoding them in sequence instead makes
    loading deterministic and lets the copies be made after every mesh exists.
    """
    sync = False
    if _FETCH.search(page) and _VIEWER in page:
        page = _FETCH.sub(lambda m: f'__tdcac_cmd("{m.group(1)}");', page)
        page = page.replace(_VIEWER, "\n" + _template("loader.js").template + _VIEWER, 1)
        sync = 'fetch("data:' not in page
    else:  # pragma: no cover - another meshcat version
        warnings.warn("meshcat's static HTML has an unexpected layout; the scene is kept as "
                      "meshcat wrote it (the copies are styled after a delay)", stacklevel=3)
    config = {
        "controllers": [{"key": v.key, "name": v.name, "path": v.path.split("/")}
                        for v in scene.controllers],
        "source": scene.source.split("/") if scene.source else None,
        "clones": [{"path": p.split("/"), "style": s} for p, s in scene.clones],
        "styles": {"reference": [*GHOST_RGB, GHOST_OPACITY], "error": [*ERROR_RGB, ERROR_OPACITY]},
        "groups": {g: [p.split("/") for p in paths] for g, paths in scene.groups.items()},
        "sync": sync,
        "target": [round(float(x), 6) for x in scene.target],
    }
    script = _template("page_script.html").substitute(config=_script_json(config))
    extra = "\n" + _template("caption.html").substitute(caption=caption) + "\n" + script
    idx = page.rfind("</body>")
    page = page[:idx] + extra + page[idx:] if idx >= 0 else page + extra
    page = page.replace("<title>MeshCat</title>", f"<title>{_html.escape(title)}</title>", 1)
    return page


def _script_json(value: Any) -> str:
    """JSON that is safe inside a <script> element (no ``</script>`` or ``<!--``)."""
    text = json.dumps(value, ensure_ascii=True, allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _fmt(x: float) -> str:
    """An error value for the caption: 3 significant digits."""
    return f"{x:.3g}"


def _hex(rgb: Any) -> str:
    return "#" + "".join(f"{int(round(255 * float(c))):02x}" for c in rgb)


def _tool_caption(first: Any, scene: Scene) -> str:
    """For an end-effector reference: which lines are its desired and actual tool path."""
    meta = getattr(first, "metadata", {}) or {}
    traj = meta.get("trajectory") if isinstance(meta, dict) else None
    if not isinstance(traj, dict):
        return ""
    frame = traj.get("frame")
    if not isinstance(frame, str) or not frame:
        return ""
    if frame != scene.trace_frame:
        return (f"end-effector reference of frame {frame} (the lines trace frame "
                f"{scene.trace_frame})")
    k = scene.error_magnification
    actual = (f"coloured line: actual path, error magnified {k:g}×" if k is not None
              else "the error is not drawn")
    return f"end-effector reference ({traj.get('type')}): green line: desired tool path; {actual}"


def _caption(robot: Any, runs: dict[str, Any], scene: Scene, named: bool) -> tuple[str, str]:
    """The page caption (HTML) and title: robot, controllers, duration, what is shown and
    at which scale."""
    esc = _html.escape
    first = next(iter(runs.values()))
    meta = getattr(first, "metadata", {}) or {}
    rname = ((meta.get("robot") or {}).get("name") if isinstance(meta, dict) else None) \
        or robot.name
    views = scene.controllers
    title = f"{rname}" + (f" - {', '.join(v.name for v in views)}" if named else "")
    unit, factor = scene.error_unit, scene.error_factor
    joints = list(robot.joint_names)

    def info(v: Any) -> str:  # the selected controller's line (several: its largest error
        j = int(np.argmax(v.max_error))  # is in the selector already)
        text = "" if len(views) > 1 else f"max |error| {_fmt(float(v.max_error[j]) * factor)} {unit}"
        if len(joints) > 1:
            text += f"{' on' if text else 'largest on'} joint {joints[j]}"
        if v.diverged:
            text += f"; DIVERGED: {v.diverged} (shown up to t = {v.end:.3f} s)"
        return f'<span data-tdcac-info="{esc(v.key)}">{esc(text)}</span>'

    parts = [f"<b>{esc(title)}</b>, {scene.duration:.2f} s"]
    if len(views) > 1:
        options = "".join(
            f'<option value="{esc(v.key)}">{esc(v.name)} (max |error| '
            f'{_fmt(float(v.max_error.max()) * factor)} {esc(unit)}'
            f'{", diverged" if v.diverged else ""})</option>' for v in views)
        parts.append('controller <select id="tdcac-controller" style="pointer-events:auto">'
                     f'{options}</select> ' + "".join(info(v) for v in views))
    elif views:
        parts.append(info(views[0]))
    k = scene.error_magnification
    legend = ["solid: simulated q"]
    if scene.ghost:
        legend.append("translucent blue: reference q_ref")
    if k is not None and scene.error_ghost:
        shown = ""
        if scene.prismatic_scale != 1.0 and "mm" in unit:
            shown = f", prismatic joints {k * scene.prismatic_scale:g}× as shown"
        what = f"q_ref + {k:g} (q - q_ref){shown}" if k != 1 else "true scale: the simulated q"
        legend.append(f"translucent magenta: error magnified {k:g}× ({what})")
    parts.append("; ".join(legend))
    frame = esc(scene.trace_frame) if scene.trace_frame else None
    if frame and scene.ghost:
        parts.append(f"green line: reference path of frame {frame}")
    tool = _tool_caption(first, scene)
    if tool:
        parts.append(esc(tool))
    if k is not None:
        stops = ",".join(_hex(c) for c in ERROR_COLORMAP)
        bar = ('<span id="tdcac-colorbar" style="display:inline-block;width:110px;height:9px;'
               f'vertical-align:middle;margin:0 4px;background:linear-gradient(to right,{stops})">'
               "</span>")
        top = _fmt(scene.error_top * factor)
        where = f"path of frame {frame} on the error ghost" if frame else "error"
        parts.append(f"{'' if scene.error_ghost else f'error magnified {k:g}×: '}"
                     f"coloured line: {where}, colour = largest joint |error| "
                     f"0 {bar} {top} {esc(unit)}")
    if scene.prismatic_scale != 1.0:
        parts.append(f"prismatic motion shown x{scene.prismatic_scale:g}")
    if scene.skipped:
        parts.append("not shown (no finite sample): " + esc(", ".join(scene.skipped)))
    boxes = [("robot", "robot")]
    if scene.ghost:
        boxes.append(("reference", "reference"))
    if k is not None:
        boxes.append(("error", f"error ×{k:g}"))
    parts.append("show " + " ".join(
        f'<label style="pointer-events:auto"><input type="checkbox" data-tdcac-show="{g}" '
        f'checked>{esc(label)}</label>' for g, label in boxes))
    return "<br>".join(parts), title
