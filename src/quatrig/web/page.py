"""The player's configuration (from quatrig's own scene layout) and the HTML pages that carry it.

:func:`player_config` places the motions as quatrig's window does (:meth:`~quatrig.render.Scene.arrange`), and
gives the player what quatrig's renderer knows: figure sizes, reference joints, end sites, the ground and its
grid spacing, the bounds of the motion for the default camera.  :func:`page_html` is the page
``quatrig serve`` sends; :func:`standalone_html` inlines the player and the glb files (``export-html``).
"""

from __future__ import annotations

import base64
import html
import json
import math

import numpy as np

from .motion import Motion

__all__ = ["player_config", "camera_config", "page_html", "standalone_html"]

_STATE_KEYS = ("time", "playing", "speed", "loop", "follow", "skinning", "clip", "skeleton", "mesh")


def camera_config(camera) -> dict | None:
    """A quatrig :class:`~quatrig.render.Camera` (or a dict with its fields) as the player's orbit camera."""
    if camera is None:
        return None
    if isinstance(camera, dict):
        return {k: (list(map(float, v)) if k == "target" else v) for k, v in camera.items()}
    return {
        "target": [float(x) for x in camera.target],
        "distance": float(camera.distance),
        "yaw": float(camera.yaw),
        "pitch": float(camera.pitch),
        "fov": float(camera.fov),
        "near": camera.near,
        "far": camera.far,
    }


def _finite(a) -> list:
    return [float(x) if math.isfinite(x) else 0.0 for x in np.asarray(a, dtype=np.float64).reshape(-1)]


def player_config(motions: list[Motion], *, camera=None, ui: bool = True, title: str = "quatrig", **state) -> dict:
    """The JSON the player boots from: one entry per motion (without its bytes) plus layout and state.

    ``state`` may set the initial ``time``, ``playing``, ``speed``, ``loop``, ``follow``, ``skinning``
    ('lbs' or 'dqs'), ``clip`` (index or name), ``skeleton`` and ``mesh`` (shown or not).
    """
    from ..render.scene import Character, Scene, match_sizes

    unknown = set(state) - set(_STATE_KEYS)
    if unknown:
        raise TypeError(f"unknown player settings {sorted(unknown)}; known: {', '.join(_STATE_KEYS)}")
    _check_state(motions, state)
    scene = Scene()
    chars = [Character(m.clips[0], name=m.name) for m in motions]
    match_sizes(chars)  # files in different units (a cm fox beside a metre humanoid) at the first one's size
    for ch in chars:
        scene.add(ch)
    scene.arrange()
    lo, hi = scene.bounds()
    ground_y, centre, half = scene.ground()
    items = []
    for m, ch in zip(motions, scene.characters, strict=True):
        sk = ch.clip.skeleton
        clo, chi = (np.min(p := ch.all_positions(240).reshape(-1, 3), axis=0), np.max(p, axis=0))
        items.append({
            "name": m.name,
            "color": str(ch.color),
            "offset": _finite(ch.offset),
            "scale": float(ch.scale),
            "joints": list(m.joint_nodes),
            "names": list(sk.names),
            "parents": [int(x) for x in sk.parents],
            "hidden": [bool(x) for x in ch.hidden],
            "endSites": [bool(x) for x in ch.end_sites],
            "size": float(ch.size),
            "fps": float(m.fps),
            "animations": m.animations,
            "durations": [float(c.duration) for c in m.clips],
            "bounds": [_finite(clo), _finite(chi)],
        })  # fmt: skip
    view = {"yaw": float(scene.view_angles[0]), "pitch": float(scene.view_angles[1]), "margin": float(scene.margin)}
    return {
        "version": 1,
        "title": title,
        "items": items,
        "bounds": [_finite(lo), _finite(hi)],
        "ground": dict(y=float(ground_y), centre=_finite(centre), half=float(half), spacing=scene.grid_spacing()),
        "camera": camera_config(camera) or view,
        "ui": bool(ui),
        "state": {k: v for k, v in state.items() if v is not None},
    }


def _check_state(motions: list[Motion], state: dict) -> None:
    """The initial settings the player would otherwise ignore or clamp, refused with what is allowed."""
    from ..errors import QuatrigError
    from ..mesh.skinned import SKINNING_METHODS

    longest = max((float(c.duration) for m in motions for c in m.clips), default=0.0)
    t = state.get("time")
    if t is not None and not (np.isfinite(t) and 0 <= t <= longest + 1e-9):
        raise QuatrigError(f"time: expected 0 to {longest:g} s (the longest animation), got {t:g}")
    v = state.get("speed")
    if v is not None and not (np.isfinite(v) and v > 0):
        raise QuatrigError(f"speed: expected a number > 0 (1 is real time), got {v:g}")
    k = state.get("skinning")
    if k is not None and k not in SKINNING_METHODS:
        raise QuatrigError(f"skinning: expected one of {SKINNING_METHODS}, got {k!r}")
    c = state.get("clip")
    if c is not None:
        names = [clip.name for m in motions for clip in m.clips]
        counts = [len(m.clips) for m in motions]
        ok = (0 <= c < max(counts)) if isinstance(c, int) else (c in names)
        if not ok:
            shown = ", ".join(repr(n) for n in dict.fromkeys(names)) or "none"
            last = max(counts) - 1
            raise QuatrigError(f"clip: no animation {c!r}; the files have {shown} (or an index from 0 to {last})")


def _json_script(obj) -> str:
    """JSON safe inside <script>: '<', '>' and '&' escaped."""
    s = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return s.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


#: The standalone page may not reach the network at all: its only script is inline, data comes from the page.
_OFFLINE_CSP = (
    '\n<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; '
    "script-src 'unsafe-inline'; connect-src blob: data:; img-src blob: data:; "
    "style-src 'unsafe-inline'; base-uri 'none'; form-action 'none'\">"
)

_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<link rel="icon" href="data:,">{csp}
<style>html,body{{margin:0;height:100%;background:#1a1c21}}#quatrig-player{{position:fixed;inset:0}}</style>
</head>
<body>
<div id="quatrig-player"></div>
<script type="application/json" id="quatrig-config">{config}</script>
{data}{player}
</body>
</html>
"""


def page_html(config: dict, player_url: str = "player.js") -> str:
    """The page ``quatrig serve`` sends: the config inline, the player and the glb files by URL."""
    title = html.escape(config.get("title", "quatrig"))
    script = f'<script type="module" src="{html.escape(player_url)}"></script>'
    return _PAGE.format(title=title, config=_json_script(config), data="", csp="", player=script)


def standalone_html(motions: list[Motion], config: dict | None = None, **options) -> str:
    """One self-contained HTML file: the player and every glb inlined (base64); opens from disk, offline."""
    from .bundle import bundle_text

    js = bundle_text()
    config = dict(config or player_config(motions, **options))
    config["items"] = [dict(it, dataElement=f"quatrig-glb-{i}") for i, it in enumerate(config["items"])]
    data = "".join(
        f'<script type="application/octet-stream" id="quatrig-glb-{i}">\n{base64.b64encode(m.glb).decode("ascii")}'
        "\n</script>\n"
        for i, m in enumerate(motions)
    )
    return _PAGE.format(title=html.escape(config.get("title", "quatrig")), config=_json_script(config), data=data,
                        csp=_OFFLINE_CSP, player=f'<script type="module">\n{js}\n</script>')  # fmt: skip
