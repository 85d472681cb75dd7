"""The offline animation: one self-contained meshcat HTML file of a run.

:func:`export_animation_html` writes a static page (meshcat's viewer JavaScript, the
meshes and the animation are all inlined, so it opens offline in any WebGL browser):

* the robot, driven by the simulated joint positions ``result.q``;
* with ``show_reference``, a translucent blue "ghost" copy driven by the reference
  ``result.q_ref`` and a green line tracing the reference path of the model's last frame
  (the tool frame, e.g. ``tool0`` for the UR5) computed with Pinocchio forward kinematics.

The animation loops at real speed (its time line is the result's ``t``, decimated to
``fps``); meshcat's control panel (top right) can pause, scrub and change its speed.
Options read from the URL fragment when the file is opened:

* ``file.html#t=0.5``: pause at 0.5 s after the start of the animation;
* ``file.html#hide=reference`` (comma separated ``robot``, ``reference``): hide the robot
  or the reference (ghost and path); both combine: ``#t=1&hide=robot``.

Prismatic motion is magnified for display (see :mod:`.scene`); the factor used is printed
in the page caption. This module owns the page itself: meshcat's HTML is post-processed
with the templates in ``templates/`` (``string.Template`` placeholders, ``${name}``).
"""

from __future__ import annotations

import functools
import html as _html
import json
import re
import warnings
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any, Sequence

from .._params import positive_float, positive_int
from ..io import atomic_write_text
from .scene import (GHOST_OPACITY, GHOST_RGB, REFERENCE_NODE, ROBOT_NODE, Scene, build_scene,
                    check_joint_names)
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


def export_animation_html(robot: Any, result: Any, path: str | Path, *, fps: float = 30,
                          show_reference: bool = True, max_frames: int = 600,
                          prismatic_scale: float | None = None, loop: bool = True) -> Path:
    """Write a self-contained, offline meshcat HTML animation of ``result`` on ``robot``.

    Args:
        robot: the :class:`~tdcac_arm.Robot` the result was simulated with.
        result: a :class:`~tdcac_arm.result.Result` (``t`` in s, ``q``, ``q_ref`` in rad
            or m).
        path: output file (written atomically; parent folders are created).
        fps: animation frame rate, 1/s; samples are linearly interpolated at these times.
        show_reference: add the translucent reference ghost and the reference tool path.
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
    check_joint_names(robot, result)
    with meshcat_server() as vis:
        scene = build_scene(vis, robot, result, fps=fps, max_frames=max_frames,
                            show_reference=show_reference, prismatic_scale=prismatic_scale,
                            live=False)
        vis.set_animation(scene.animation(vis), play=True,
                          repetitions=1_000_000 if loop else 1)
        page = vis.static_html()
    caption, title = _caption(robot, result, scene)
    page = _postprocess(page, ghost=scene.ghost, caption=caption, title=title,
                        target=scene.target)
    return atomic_write_text(path, page)


def _postprocess(page: str, *, ghost: bool, caption: str, title: str,
                 target: Sequence[float]) -> str:
    """Run the scene commands synchronously, in order, then style the ghost / read options.

    meshcat's static page replays every command with ``fetch(data:...)``; those resolve
    asynchronously and in no guaranteed order. Decoding them in sequence instead makes
    loading deterministic and lets the ghost styling run after every mesh exists.
    """
    sync = False
    if _FETCH.search(page) and _VIEWER in page:
        page = _FETCH.sub(lambda m: f'__tdcac_cmd("{m.group(1)}");', page)
        page = page.replace(_VIEWER, "\n" + _template("loader.js").template + _VIEWER, 1)
        sync = 'fetch("data:' not in page
    else:  # pragma: no cover - another meshcat version
        warnings.warn("meshcat's static HTML has an unexpected layout; the scene is kept as "
                      "meshcat wrote it (ghost styling runs after a delay)", stacklevel=3)
    script = _template("page_script.html").substitute(
        ref=REFERENCE_NODE, robot=ROBOT_NODE, r=f"{GHOST_RGB[0]:f}", g=f"{GHOST_RGB[1]:f}",
        b=f"{GHOST_RGB[2]:f}", a=f"{GHOST_OPACITY:f}", ghost="true" if ghost else "false",
        sync="true" if sync else "false",
        target=json.dumps([round(float(x), 6) for x in target]))
    extra = "\n" + _template("caption.html").substitute(caption=caption) + "\n" + script
    idx = page.rfind("</body>")
    page = page[:idx] + extra + page[idx:] if idx >= 0 else page + extra
    page = page.replace("<title>MeshCat</title>", f"<title>{_html.escape(title)}</title>", 1)
    return page


def _caption(robot: Any, result: Any, scene: Scene) -> tuple[str, str]:
    """The page caption (HTML) and title: robot, controller, duration, what is shown."""
    meta = getattr(result, "metadata", {}) or {}
    ctrl = (meta.get("controller") or {}).get("name") if isinstance(meta, dict) else None
    rname = ((meta.get("robot") or {}).get("name") if isinstance(meta, dict) else None) \
        or robot.name
    title = f"{rname}" + (f" - {ctrl}" if ctrl else "")
    parts = [f"<b>{_html.escape(title)}</b>, {scene.duration:.2f} s"]
    if scene.ghost:
        parts.append("solid: simulated q; translucent blue: reference q_ref "
                     "(seen where they differ)")
    if scene.trace_frame:
        parts.append(f"green line: reference path of frame {_html.escape(scene.trace_frame)}")
    if scene.prismatic_scale != 1.0:
        parts.append(f"prismatic motion shown x{scene.prismatic_scale:g}")
    if getattr(result, "diverged", None) is not None:
        parts.append(f"DIVERGED: {_html.escape(str(result.diverged))}")
    return "<br>".join(parts), title
