"""quatrig in the browser and the notebook: a three.js player, ``quatrig serve``, ``export-html``, ``show()``.

- :func:`export_html` — one self-contained HTML file (player and motion inlined) that opens offline;
- :func:`serve` — a local server (127.0.0.1) for the player and the given files only;
- :func:`show` — a Jupyter widget (anywidget, the ``[notebook]`` extra) with Python ⇄ player sync of
  ``time``, ``playing``, ``speed`` and ``clip``; an iframe of the standalone page where widgets are missing.

The player is an ES module built from ``web/`` (three.js pinned by npm): see :mod:`quatrig.web.build`.
Nothing here is imported by ``import quatrig``.
"""

from __future__ import annotations

import importlib

__all__ = ["export_html", "serve", "show", "motion", "Motion", "player_config", "standalone_html", "bundle_path"]

_LAZY = {
    "export_html": "quatrig.web.export:export_html",
    "serve": "quatrig.web.server:serve",
    "show": "quatrig.web.widget:show",
    "motion": "quatrig.web.motion:motion",
    "Motion": "quatrig.web.motion:Motion",
    "player_config": "quatrig.web.page:player_config",
    "standalone_html": "quatrig.web.page:standalone_html",
    "bundle_path": "quatrig.web.bundle:bundle_path",
}


def __getattr__(name: str):
    if name in _LAZY:
        mod, _, attr = _LAZY[name].partition(":")
        return getattr(importlib.import_module(mod), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
