"""Jupyter helpers: the animation inline in one call, and figures shown inline.

* :func:`show_animation` returns the static meshcat page of
  :func:`~tdcac_arm.viz.animation.export_animation_html` as an ``IPython.display.HTML``
  holding an ``<iframe srcdoc=...>``: the last expression of a cell, it plays in the
  output (offline, like the file; about 1 MB in the saved notebook, more with many
  frames or meshes). Jupyter shows HTML outputs of a re-opened notebook only when it is
  trusted: re-run the cell, or trust the notebook (``jupyter trust file.ipynb``).
* :func:`enable_inline_figures` makes a bare :class:`matplotlib.figure.Figure` (what every
  plot function of :mod:`tdcac_arm.viz.plots` returns) display as an image. IPython only
  shows a figure as an image once its matplotlib integration is configured, which happens
  when ``matplotlib.pyplot`` is first imported in the kernel or on ``%matplotlib inline``;
  the plot functions use neither, so without it a figure would show as
  ``<Figure size ... with 1 Axes>``. Importing this module in a running IPython kernel
  calls it; it changes no backend and imports no pyplot, and leaves formats the user
  already chose (``%config InlineBackend.figure_formats = ["svg"]``) alone.

``Result`` and ``Metrics`` display as tables by their own ``_repr_html_``. IPython is
needed only here, imported when a function runs (``pip install ipykernel`` for a kernel).
"""

from __future__ import annotations

import html
import sys
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["show_animation", "enable_inline_figures", "animation_iframe"]

_FORMATS = ("image/png", "image/svg+xml", "image/jpeg", "application/pdf")


def _ipython(what: str) -> Any:
    try:
        import IPython
    except ImportError:
        raise ImportError(f"tdcac_arm.notebook.{what} needs IPython (run it in Jupyter; "
                          "pip install ipykernel)") from None
    return IPython


def animation_iframe(page: str, *, width: str = "100%", height: int | str = 480) -> str:
    """``page`` (a whole HTML document) as an ``<iframe srcdoc="...">`` element: the page is
    HTML-escaped (``& < > " '``) into the attribute, so any content stays inside it.
    ``height`` in px (an int) or any CSS length; ``width`` a CSS length."""
    h = f"{int(height)}px" if isinstance(height, int) and not isinstance(height, bool) \
        else str(height)
    style = html.escape(f"width: {width}; height: {h}; border: 1px solid #ccc;", quote=True)
    return (f'<iframe srcdoc="{html.escape(page, quote=True)}" style="{style}" '
            'allowfullscreen loading="eager"></iframe>')


def show_animation(robot: Any, results: Any, *, width: str = "100%", height: int | str = 480,
                   **kwargs: Any) -> Any:
    """The offline meshcat animation of ``results`` on ``robot``, inline in a notebook.

    ``results`` and ``kwargs`` (``fps``, ``show_reference``, ``max_frames``,
    ``prismatic_scale``, ``loop``, ...) go to
    :func:`~tdcac_arm.viz.animation.export_animation_html` unchanged, so whatever it accepts
    (a Result; a ``{name: Result}`` mapping where it supports one) works here. The page is
    written to a temporary file, read back and wrapped by :func:`animation_iframe`;
    ``width`` and ``height`` size the frame. Returns an ``IPython.display.HTML``: make it
    the last expression of a cell, or pass it to ``display()``.
    """
    IPython = _ipython("show_animation")
    from .viz.animation import export_animation_html

    with tempfile.TemporaryDirectory(prefix="tdcac_anim_") as tmp:
        path = export_animation_html(robot, results, Path(tmp) / "animation.html", **kwargs)
        page = Path(path).read_text(encoding="utf-8")
    # in a <div>: IPython.display.HTML warns about markup that is a bare <iframe>
    return IPython.display.HTML('<div class="tdcac-animation">'
                                + animation_iframe(page, width=width, height=height) + "</div>")


def enable_inline_figures(shell: Any = None) -> bool:
    """Display bare matplotlib figures inline in ``shell`` (default: the running IPython).

    Registers IPython's own figure formatter for :class:`matplotlib.figure.Figure`, with the
    formats and options of ``InlineBackend`` (PNG, ``bbox_inches="tight"`` by default), unless
    some formatter for figures is already registered (then nothing changes). The backend is
    not touched and pyplot not imported. Returns True when figures display inline (already
    or now), False outside IPython and in terminal IPython (text only).
    """
    if shell is None:
        try:
            from IPython import get_ipython
        except ImportError:
            return False
        shell = get_ipython()
    if shell is None or not hasattr(shell, "display_formatter"):
        return False
    if type(shell).__name__ == "TerminalInteractiveShell":  # shows text only
        return False
    from matplotlib.figure import Figure

    formatters = shell.display_formatter.formatters
    for f in _FORMATS:
        try:
            formatters[f].lookup_by_type(Figure)
            return True
        except KeyError:
            pass
    from IPython.core.pylabtools import select_figure_formats

    formats: Any = {"png"}
    options: dict[str, Any] = {"bbox_inches": "tight"}
    # The user's %config InlineBackend choices, when matplotlib-inline is loaded already
    # (importing it would activate the kernel's backend, i.e. import pyplot).
    config = sys.modules.get("matplotlib_inline.config")
    if config is not None:
        try:
            cfg = config.InlineBackend.instance(parent=shell)
            formats, options = set(cfg.figure_formats), dict(cfg.print_figure_kwargs)
        except Exception:  # another version: the defaults
            pass
    select_figure_formats(shell, formats, **options)
    return True


if "IPython" in sys.modules:  # only a running IPython can have a shell (no import cost else)
    enable_inline_figures()
