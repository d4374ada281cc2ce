"""``quatrig.show(clip)`` / ``clip.show()`` in Jupyter: an anywidget running the same player bundle.

The motion goes to the browser as bytes (the glb in the ``glb`` Bytes trait; more files in ``more_glbs``);
``time``, ``playing``, ``speed`` and ``clip`` (animation index or name) sync both ways.  Where widgets
cannot be shown (no anywidget installed, a static notebook viewer, nbconvert), the output carries a
``text/html`` fallback: an iframe whose ``srcdoc`` is the standalone player page.
"""

from __future__ import annotations

import html

from .export import as_motions
from .page import player_config, standalone_html

__all__ = ["show", "HTMLPlayer", "widget_class"]

_CLASS = None


def _iframe(page: str, height: int) -> str:
    return (f'<iframe srcdoc="{html.escape(page, quote=True)}" style="width:100%;height:{int(height)}px;border:0" '
            'sandbox="allow-scripts" title="quatrig player"></iframe>')  # fmt: skip


class HTMLPlayer:
    """The standalone player page as notebook output (``_repr_html_``), for where widgets are unavailable."""

    def __init__(self, motions, config: dict, height: int = 420) -> None:
        self.motions = motions
        self.config = config
        self.height = height

    def _repr_html_(self) -> str:
        return _iframe(standalone_html(self.motions, self.config), self.height)


def widget_class():
    """The anywidget class (made on first use: anywidget reads ``_esm`` when the class is defined)."""
    global _CLASS
    if _CLASS is not None:
        return _CLASS
    import anywidget
    import traitlets

    from .bundle import bundle_text

    class QuatrigWidget(anywidget.AnyWidget):
        """The quatrig player in a notebook.  Set ``time``, ``playing``, ``speed`` or ``clip`` from Python."""

        _esm = bundle_text()
        glb = traitlets.Bytes(b"").tag(sync=True)
        more_glbs = traitlets.List(traitlets.Bytes()).tag(sync=True)
        _config = traitlets.Dict().tag(sync=True)
        time = traitlets.Float(0.0).tag(sync=True)
        playing = traitlets.Bool(True).tag(sync=True)
        speed = traitlets.Float(1.0).tag(sync=True)
        clip = traitlets.Union([traitlets.Int(), traitlets.Unicode()], default_value=0).tag(sync=True)
        height = traitlets.Int(420).tag(sync=True)

        def __init__(self, motions, config: dict, fallback: bool = True, **kwargs) -> None:
            self._motions = motions
            self._fallback = fallback
            super().__init__(glb=motions[0].glb, more_glbs=[m.glb for m in motions[1:]], _config=config, **kwargs)

        @property
        def animations(self) -> list[str]:
            """Animation names of the first file (what ``clip`` chooses from)."""
            return self._motions[0].animations

        @property
        def duration(self) -> float:
            return max(float(m.clips[0].duration) for m in self._motions)

        def _repr_mimebundle_(self, **kwargs):
            data = super()._repr_mimebundle_(**kwargs)
            bundle, meta = data if isinstance(data, tuple) else (data, {})
            if bundle is not None and self._fallback:
                cfg = dict(self._config, state={**self._config.get("state", {}), "time": self.time,
                                                "playing": self.playing, "speed": self.speed})  # fmt: skip
                bundle["text/html"] = _iframe(standalone_html(self._motions, cfg), self.height)
            return (bundle, meta) if isinstance(data, tuple) else bundle

    _CLASS = QuatrigWidget
    return _CLASS


def __getattr__(name: str):
    if name == "QuatrigWidget":
        return widget_class()
    raise AttributeError(name)


def show(source, *, height: int = 420, body=False, camera=None, time: float = 0.0, playing: bool = True,
         speed: float = 1.0, clip=0, loop: bool = True, skinning: str | None = None, fallback: bool = True,
         **load_options):  # fmt: skip
    """Show clips or files in a notebook: a player widget (anywidget), else an HTML page.

    Parameters
    ----------
    source : Clip, path, or list of them
        Several are shown side by side.
    height : int
        Pixels.
    body, camera
        As in :func:`~quatrig.web.export_html`.
    time, playing, speed, clip, loop, skinning
        Initial state; ``time``, ``playing``, ``speed`` and ``clip`` stay in sync with the player.
    fallback : bool
        Also put the standalone page (player and motion, ~1 MB) in the output as ``text/html``, for viewers
        without widgets (a saved notebook grows by that much); False keeps only the widget.

    Returns
    -------
    QuatrigWidget, or HTMLPlayer when anywidget is not installed (``pip install quatrig[notebook]``).
    """
    motions = as_motions(source, body=body, **load_options)
    config = player_config(motions, camera=camera, time=time, playing=playing, speed=speed, loop=loop,
                           skinning=skinning, clip=clip)  # fmt: skip
    try:
        cls = widget_class()
    except ImportError:
        return HTMLPlayer(motions, config, height)
    return cls(motions, config, fallback, time=float(time), playing=bool(playing), speed=float(speed), clip=clip,
               height=int(height))  # fmt: skip
