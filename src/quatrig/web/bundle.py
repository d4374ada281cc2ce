"""Where the player bundle is: ``quatrig/web/static/player.js``, built from ``web/`` (three.js pinned by npm).

The bundle is a build product, never committed: ``pip install`` / ``pip wheel`` build it when npm is present
(``setup.py``), and ``python -m quatrig.web.build`` builds it in a clone.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..errors import RenderError

__all__ = ["bundle_path", "bundle_text", "has_bundle", "BUILD_HELP"]

BUILD_HELP = (
    "the browser player is not built: with Node.js and npm installed, run `python -m quatrig.web.build` "
    "in a clone of quatrig (or reinstall with `pip install .`, which builds it), or install a quatrig wheel"
)


def bundle_path() -> Path:
    """Path of the player bundle (an ES module); it may not exist (see :func:`has_bundle`)."""
    return Path(__file__).resolve().parent / "static" / "player.js"


def has_bundle() -> bool:
    """True when the player bundle is built."""
    return bundle_path().is_file()


@lru_cache(maxsize=4)
def _read(path: str, mtime: float) -> str:
    return Path(path).read_text(encoding="utf-8")


def bundle_text() -> str:
    """The player bundle's source; :class:`~quatrig.RenderError` saying how to build it when absent."""
    p = bundle_path()
    try:
        return _read(str(p), p.stat().st_mtime)
    except FileNotFoundError:
        raise RenderError(BUILD_HELP) from None
