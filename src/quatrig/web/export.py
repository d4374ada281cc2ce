"""``export_html``: the player and the motion in one HTML file that opens from disk, offline."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import QuatrigError
from .motion import motion
from .page import player_config, standalone_html

__all__ = ["export_html", "as_motions"]


def as_motions(sources, *, body=False, **load_options) -> list:
    """Motions of a Clip, a path, a Motion, or a list of them (each its own figure, side by side).

    A list inside the list (clips on one skeleton) is one figure with several animations (a clip menu).
    """
    from ..anim import Clip
    from .motion import Motion

    if isinstance(sources, (str, os.PathLike, Clip, Motion)):
        sources = [sources]
    items = list(sources)
    if not items:
        raise QuatrigError("nothing to show: give at least one clip or file")
    return [s if isinstance(s, Motion) else motion(s, body=body, **load_options) for s in items]


def export_html(sources, path, *, overwrite: bool = False, body=False, camera=None, title: str | None = None,
                **state) -> Path:  # fmt: skip
    """Write one self-contained HTML player of ``sources`` (clips or files) to ``path``.

    Parameters
    ----------
    sources : Clip, path, Motion, or list of them
        Several become several figures side by side, each with its own animation list; a list of clips
        inside the list is one figure with those clips as its animations.
    path : str or os.PathLike
        The .html file; an existing one is replaced only with ``overwrite=True``.
    body : bool
        Add quatrig's capsule body to clips and files without a mesh of their own.
    camera : quatrig.render.Camera, optional
        The initial view (default: quatrig's default view, framing the motion).
    **state
        Initial player settings: ``time``, ``playing``, ``speed``, ``loop``, ``follow``, ``skinning``,
        ``clip``, ``skeleton``, ``mesh``.

    Returns
    -------
    pathlib.Path
    """
    out = Path(path)
    if out.is_dir():
        raise QuatrigError(f"{out} is a folder; give a file name")
    if out.suffix.lower() not in (".html", ".htm"):
        raise QuatrigError(f"{out}: expected an .html file name (the page a browser opens)")
    if out.exists() and not overwrite:
        raise QuatrigError(f"{out} exists; pass overwrite=True (--force) to replace it")
    if not out.parent.is_dir():
        raise QuatrigError(f"{out}: cannot write, folder {out.parent} does not exist")
    motions = as_motions(sources, body=body)
    name = title or ", ".join(m.name for m in motions)
    page = standalone_html(motions, player_config(motions, camera=camera, title=f"{name} · quatrig", **state))
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(page)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
