"""Old home of the meshcat views, kept only because ``tdcac_arm.viz`` still imports it.

The code now lives in :mod:`.animation` (static HTML), :mod:`.live` (live viewer),
:mod:`.scene` (what is drawn) and :mod:`.server` (the meshcat subprocess). Delete this
module once ``viz/__init__.py`` imports those instead.
"""

from __future__ import annotations

from .animation import export_animation_html
from .live import serve_live

__all__ = ["export_animation_html", "serve_live"]
