"""Making an OpenGL 3.3 context: headless through EGL, with one clear error when none can be made."""

from __future__ import annotations

import os
from collections.abc import Callable

from ..errors import RenderError

__all__ = ["create_offscreen_context", "has_display", "software_renderer", "gl_flush", "INSTALL_HINT"]

INSTALL_HINT = (
    "install Mesa's EGL/OpenGL drivers (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) "
    'and the Python bindings (pip install "quatrig[viewer]")'
)


def _import_moderngl():
    try:
        import moderngl
    except ImportError as exc:
        raise RenderError(f'rendering needs moderngl ({exc}); pip install "quatrig[viewer]"') from None
    return moderngl


def create_offscreen_context():
    """A standalone moderngl context with no display: EGL first (Mesa llvmpipe works), then the default.

    Raises
    ------
    RenderError
        No OpenGL 3.3 context could be made; the message says what to install.
    """
    moderngl = _import_moderngl()
    errors = []
    # the default backend (GLX) needs an X server: only tried when DISPLAY names one (it may otherwise reach
    # some server on :0 that the user never asked for)
    backends = [{"backend": "egl"}] + ([{}] if has_display() else [])
    for kwargs in backends:
        try:
            ctx = moderngl.create_context(standalone=True, require=330, **kwargs)
        except Exception as exc:  # moderngl raises plain Exception subclasses per backend
            errors.append(f"{kwargs.get('backend', 'default')}: {str(exc).splitlines()[0] if str(exc) else exc}")
            continue
        return ctx
    raise RenderError(f"no OpenGL 3.3 context could be created ({'; '.join(errors)}); {INSTALL_HINT}")


def has_display() -> bool:
    """True when a window can plausibly be opened (X11 or Wayland display set, or macOS/Windows)."""
    import sys

    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def software_renderer(ctx) -> bool:
    """Whether ``ctx`` renders in software (Mesa's llvmpipe, softpipe or swrast: the CPU does the GPU's work).

    Parameters
    ----------
    ctx : moderngl.Context

    Returns
    -------
    bool
        True when the context's ``GL_RENDERER`` names a software rasterizer.
    """
    renderer = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(k in renderer for k in ("llvmpipe", "softpipe", "swrast", "software"))


def gl_flush() -> Callable[[], None] | None:
    """``glFlush`` of the current context, which moderngl does not expose.

    Returns
    -------
    callable or None
        The C function (no arguments; it flushes whatever context is current on the calling thread), found in
        libGL (glvnd or Mesa's, shared by EGL and GLX contexts) or libOpenGL; None when neither loads.
    """
    global _GL_FLUSH
    if _GL_FLUSH is False:
        import ctypes
        import ctypes.util

        _GL_FLUSH = None
        names = ("libGL.so.1", ctypes.util.find_library("GL"), "libOpenGL.so.0", ctypes.util.find_library("OpenGL"))
        for name in names:
            if not name:
                continue
            try:
                fn = ctypes.CDLL(name).glFlush
            except (OSError, AttributeError):
                continue
            fn.restype = None
            fn.argtypes = []
            _GL_FLUSH = fn
            break
    return _GL_FLUSH


_GL_FLUSH: object = False  # not looked up yet
