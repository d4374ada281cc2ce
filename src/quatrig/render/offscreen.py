"""Rendering with no window: a standalone context, a framebuffer, frames as numpy images."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .camera import Camera
from .context import create_offscreen_context
from .renderer import Renderer
from .scene import Frame, Scene

__all__ = ["OffscreenRenderer"]


class OffscreenRenderer:
    """Renders scenes to (H, W, 3) uint8 images without a display.

    Parameters
    ----------
    size : (int, int)
        Width and height in pixels.
    samples : int, optional
        Multisampling of the figures (0 = off); default 4 on a GPU, 0 on a software renderer such as
        llvmpipe (see :func:`~quatrig.render.output.auto_samples`); clamped to what the driver offers.
    ctx : moderngl.Context, optional
        Reuse a context (default: a new standalone EGL one).
    """

    def __init__(self, size: tuple[int, int] = (1280, 720), samples: int | None = None, ctx=None) -> None:
        self._owns_ctx = ctx is None
        self.ctx = ctx if ctx is not None else create_offscreen_context()
        self.size = (int(size[0]), int(size[1]))
        from .output import auto_samples

        self.samples = int(min(auto_samples(self.ctx, samples), self.ctx.max_samples))
        w, h = self.size
        with self.ctx:  # a shared context may not be the current one
            color = self.ctx.renderbuffer((w, h), components=4)
            depth = self.ctx.depth_renderbuffer((w, h))
            self.fbo = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            self.renderer = Renderer(self.ctx)
        self.renderer.flip = True  # drawn upside down: the rows read back come top first, no flip copy

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]

    def draw(self, scene: Scene, time: float, camera: Camera | None = None, frame: Frame | None = None) -> None:
        """Render into the internal framebuffer (no read-back); ``frame``: made beforehand by
        :meth:`Renderer.prepare <quatrig.render.renderer.Renderer.prepare>` for these arguments."""
        cam = camera if camera is not None else scene.default_camera(self.aspect)
        with self.ctx:  # several standalone contexts may live in one process: make ours current
            self.renderer.render(scene, time, cam, self.fbo, self.size, samples=self.samples, frame=frame)

    def read(self, out: np.ndarray | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image of the last :meth:`draw`, top row first (into ``out`` when given)."""
        w, h = self.size
        if out is None:
            out = np.empty((h, w, 3), dtype=np.uint8)
        with self.ctx:
            self.fbo.read_into(out, components=3, alignment=1)
        return out

    def render(self, scene: Scene, time: float = 0.0, camera: Camera | None = None) -> np.ndarray:
        """(H, W, 3) uint8 image of ``scene`` at ``time``."""
        self.draw(scene, time, camera)
        return self.read()

    def frames(self, scene: Scene, times, camera=None) -> Iterator[np.ndarray]:
        """Images at each of ``times`` (FK evaluated once for all of them).

        ``camera`` is a :class:`Camera`, or anything with ``at(time) -> Camera`` (a moving camera).
        Each image is a new array.  The scene's instances for the next image are made while the driver still
        draws this one (on a software renderer, its threads rasterize meanwhile): change the scene between
        images and the next one may show it half changed — make a new iterator instead.
        """
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        cam = camera if camera is not None else scene.default_camera(self.aspect)
        scene.precompute(times)

        def camera_at(t: float):
            return cam.at(t) if hasattr(cam, "at") else cam

        prepare = self.renderer.prepare
        if not len(times):
            return
        c = camera_at(float(times[0]))
        frame = prepare(scene, float(times[0]), c, self.size)
        for k, t in enumerate(times):
            self.draw(scene, float(t), c, frame=frame)
            # the next frame's CPU half while the driver finishes this one (llvmpipe rasterizes on its threads)
            if k + 1 < len(times):
                c = camera_at(float(times[k + 1]))
                frame = prepare(scene, float(times[k + 1]), c, self.size)
            yield self.read()

    def release(self) -> None:
        """Free the GL objects (the context too when this renderer made it)."""
        with self.ctx:
            self.renderer.release_targets()
            for a in (*self.fbo.color_attachments, self.fbo.depth_attachment):
                a.release()
            self.fbo.release()
        if self._owns_ctx:
            self.ctx.release()
