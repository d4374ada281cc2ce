"""The interactive window (glfw + moderngl): orbit/pan/zoom, playback keys, a timeline bar and a HUD.

Keys: space play/pause, ←/→ step a frame, [ ] or -/+ speed, Home restart, L loop, A axes, N names,
G grid, F frame the figure, K skinning (DQS ⇄ LBS), B bones over the meshes, I IK targets (drag a hand or
foot target; the limb follows), S screenshot (PNG in the current folder), Esc or Q quit.
Mouse: left-drag orbit, right/middle-drag pan, wheel zoom, click/drag the timeline bar to scrub.
Playback follows the wall clock (the clip's own timing), whatever the render rate.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import RenderError
from .context import INSTALL_HINT, has_display
from .player import Player
from .scene import Scene

__all__ = ["Viewer", "play", "HELP"]

HELP = ("space play  <- -> step  [ ] speed  Home restart  L loop  A axes  N names  G grid  F frame  K skin  B bones  "
        "I IK  S shot  Esc quit")  # fmt: skip
_BAR_H = 26  # timeline bar height in pixels


def _unique_path(stem: str, folder: Path) -> Path:
    k = 1
    while True:
        p = folder / f"{stem}-{k:03d}.png"
        if not p.exists():
            return p
        k += 1


class Viewer:
    """A window showing a :class:`Scene`; :meth:`run` loops until closed.

    Parameters
    ----------
    scene : Scene
    size : (int, int)
        Window size in screen pixels.
    title : str
    samples : int, optional
        Multisampling of the figures (drawn multisampled, averaged over their screen box); default 4 on a
        GPU, 0 on a software renderer (see :func:`~quatrig.render.output.auto_samples`).
    screenshot_after : float, optional
        Save a screenshot (to ``screenshot_path``) this many seconds after the window opened.
    quit_after : float, optional
        Close the window after this many seconds.
    """

    def __init__(self, scene: Scene, size=(1280, 720), title: str = "quatrig", samples: int | None = None,
                 screenshot_after: float | None = None, screenshot_path=None, quit_after: float | None = None,
                 camera=None) -> None:  # fmt: skip
        if not has_display():
            raise RenderError("no display to open a window on (DISPLAY is not set); render to a file with --out")
        try:
            import glfw
        except ImportError:
            raise RenderError(f'the viewer needs glfw: pip install "quatrig[viewer]"; {INSTALL_HINT}') from None
        import moderngl

        self.glfw = glfw
        glfw.ERROR_REPORTING = "ignore"  # failures are reported below in one line, not as GLFWError warnings
        if not glfw.init():
            raise RenderError(
                f"cannot open a window: the display {os.environ.get('DISPLAY', '')!r} is not reachable; "
                "render to a file instead with --out FILE (.mp4, .gif or .png)"
            )
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.SAMPLES, 0)  # the renderer multisamples the figures itself
        self.window = glfw.create_window(int(size[0]), int(size[1]), title, None, None)
        if not self.window:
            glfw.terminate()
            raise RenderError(f"could not open an OpenGL 3.3 window; {INSTALL_HINT}")
        glfw.make_context_current(self.window)
        glfw.swap_interval(1)
        self.ctx = moderngl.create_context(require=330)
        from .output import auto_samples
        from .renderer import Renderer

        self.renderer = Renderer(self.ctx)
        self.samples = int(min(auto_samples(self.ctx, samples), self.ctx.max_samples))
        self.scene = scene
        self.title = title
        fps = scene.fps
        self.player = Player(scene.start, scene.end, fps=fps, loop=True)
        w, h = self.framebuffer_size
        #: A moving camera (``at(time)``, e.g. --camera follow): its target is applied every frame.
        self.follow = camera if camera is not None and hasattr(camera, "at") else None
        if self.follow is not None:
            camera = self.follow.at(self.player.time)
        self.camera = camera if camera is not None else scene.default_camera(w / max(h, 1))
        self._home = self.camera.copy()
        self.screenshot_after = screenshot_after
        self.screenshot_path = Path(screenshot_path) if screenshot_path else None
        self.quit_after = quit_after
        self.screenshots: list[Path] = []
        self._drag: str | None = None
        self._last_mouse = (0.0, 0.0)
        self._render_fps = 0.0
        self._want_shot = False
        self.ik = None  # draggable IK targets (I key): a render.ik_targets.TargetDrag once used
        glfw.set_key_callback(self.window, self._on_key)
        glfw.set_char_callback(self.window, self._on_char)
        glfw.set_mouse_button_callback(self.window, self._on_button)
        glfw.set_cursor_pos_callback(self.window, self._on_move)
        glfw.set_scroll_callback(self.window, self._on_scroll)

    # -- geometry ---------------------------------------------------------------------------------
    @property
    def framebuffer_size(self) -> tuple[int, int]:
        return tuple(self.glfw.get_framebuffer_size(self.window))

    def _pixel_scale(self) -> float:
        ww, _ = self.glfw.get_window_size(self.window)
        fw, _ = self.framebuffer_size
        return fw / max(ww, 1)

    def _in_bar(self, y: float) -> bool:
        _, h = self.glfw.get_window_size(self.window)
        return y >= h - _BAR_H / self._pixel_scale()

    def _seek_to(self, x: float) -> None:
        w, _ = self.glfw.get_window_size(self.window)
        m = 12 / self._pixel_scale()
        self.player.seek((x - m) / max(w - 2 * m, 1))

    # -- input ------------------------------------------------------------------------------------
    def _on_key(self, window, key, scancode, action, mods) -> None:
        glfw = self.glfw
        if action not in (glfw.PRESS, glfw.REPEAT):
            return
        p = self.player
        if key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(window, True)
        elif key == glfw.KEY_SPACE:
            p.toggle()
        elif key == glfw.KEY_RIGHT:
            p.step(1)
        elif key == glfw.KEY_LEFT:
            p.step(-1)
        elif key == glfw.KEY_HOME:
            p.restart()
        elif key == glfw.KEY_L:
            p.loop = not p.loop
        elif key == glfw.KEY_A:
            self.scene.show_axes = not self.scene.show_axes
        elif key == glfw.KEY_N:
            self.scene.show_names = not self.scene.show_names
        elif key == glfw.KEY_G:
            self.scene.show_grid = not self.scene.show_grid
        elif key == glfw.KEY_K:  # skinning method of the meshes: dual quaternions <-> linear blend
            self.scene.skin = "lbs" if self.scene.skin == "dqs" else "dqs"
        elif key == glfw.KEY_B:  # the skeleton over the meshes
            self.scene.show_bones = not self.scene.show_bones
        elif key == glfw.KEY_F:  # frame the pose shown, from the current direction
            w, h = self.framebuffer_size
            self.camera = self.scene.camera_for(w / max(h, 1), times=[p.time], yaw=self.camera.yaw,
                                                pitch=self.camera.pitch)  # fmt: skip
        elif key == glfw.KEY_S:
            self._want_shot = True
        elif key == glfw.KEY_I:
            from .ik_targets import TargetDrag

            self.ik = self.ik or TargetDrag(self.scene)
            self.ik.toggle(p.time)
        elif key in (glfw.KEY_KP_ADD, glfw.KEY_KP_SUBTRACT):
            p.faster() if key == glfw.KEY_KP_ADD else p.slower()

    def _on_char(self, window, codepoint) -> None:
        ch = chr(codepoint)
        if ch in "]+=":
            self.player.faster()
        elif ch in "[-_":
            self.player.slower()

    def _on_button(self, window, button, action, mods) -> None:
        glfw = self.glfw
        x, y = glfw.get_cursor_pos(window)
        if action == glfw.PRESS:
            if button == glfw.MOUSE_BUTTON_LEFT and self._in_bar(y):
                self._drag = "scrub"
                self._seek_to(x)
            elif (
                button == glfw.MOUSE_BUTTON_LEFT
                and self.ik
                and self.ik.enabled
                and self.ik.pick(self.camera, x, y, *glfw.get_window_size(window))
            ):
                self._drag = "ik"
            elif button == glfw.MOUSE_BUTTON_LEFT:
                self._drag = "orbit"
            else:
                self._drag = "pan"
            self._last_mouse = (x, y)
        elif action == glfw.RELEASE:
            if self._drag == "ik":
                self.ik.release()
            self._drag = None

    def _on_move(self, window, x, y) -> None:
        if self._drag is None:
            return
        dx, dy = x - self._last_mouse[0], y - self._last_mouse[1]
        self._last_mouse = (x, y)
        _, h = self.glfw.get_window_size(window)
        if self._drag == "scrub":
            self._seek_to(x)
        elif self._drag == "ik":
            self.ik.drag(self.camera, x, y, *self.glfw.get_window_size(window))
        elif self._drag == "orbit":
            self.camera.orbit(-dx * 0.008, dy * 0.008)
        else:
            self.camera.pan(dx / max(h, 1), dy / max(h, 1))

    def _on_scroll(self, window, dx, dy) -> None:
        self.camera.zoom(0.9 ** float(dy))

    # -- drawing ----------------------------------------------------------------------------------
    def _draw_overlay(self, w: int, h: int) -> None:
        r, p, s = self.renderer, self.player, max(self._pixel_scale(), 1.0)
        bar_h = _BAR_H * s
        m = 12 * s
        frac = (p.time - p.start) / p.duration if p.duration > 0 else 0.0
        track_w = w - 2 * m
        rects = [
            (0, h - bar_h, w, bar_h),  # bar background
            (m, h - bar_h / 2 - 2 * s, track_w, 4 * s),  # track
            (m, h - bar_h / 2 - 2 * s, track_w * frac, 4 * s),  # played part
            (m + track_w * frac - 4 * s, h - bar_h + 5 * s, 8 * s, bar_h - 10 * s),  # handle
        ]
        colors = [(0.05, 0.06, 0.07, 0.75), (0.35, 0.38, 0.42, 1.0), (0.30, 0.61, 0.91, 1.0), (0.92, 0.94, 0.97, 1.0),
                  ]  # fmt: skip
        state = "playing" if p.playing else "paused"
        line1 = (f"frame {min(p.frame, p.n_frames - 1):>5d}/{p.n_frames - 1}   {p.time - p.start:6.2f} s / "
                 f"{p.duration:.2f} s   clip {p.fps:.4g} fps   draw {self._render_fps:5.1f} fps   "
                 f"{p.speed:g}x   {state}{'   loop' if p.loop else ''}")  # fmt: skip
        sc = self.scene
        if sc.has_meshes and sc.show_meshes:  # K switches the figures that follow the scene's method
            if any(ch.meshes and ch.skin is None for ch in sc.characters):
                line1 += f"   skin {sc.skin.upper()}"
            line1 += "   bones" if sc.show_bones else ""
        white, grey = (0.95, 0.96, 0.98, 1.0), (0.70, 0.74, 0.80, 1.0)
        items = [((14 * s, 12 * s, 0), line1, white, int(15 * s), "left", (0, 0)),
                 ((14 * s, 33 * s, 0), HELP, grey, int(12 * s), "left", (0, 0))]  # fmt: skip
        panel_w = max(r.atlas(it[3])[0].text_width(it[1]) for it in items) + 14 * s
        rects.append((8 * s, 8 * s, panel_w, 48 * s))
        colors.append((0.05, 0.06, 0.07, 0.55))
        r.draw_rects(rects, colors, (w, h))
        r.draw_text(items, None, (w, h), screen_space=True)

    def draw(self) -> None:
        """Render the scene, the timeline bar and the HUD into the window's framebuffer."""
        w, h = self.framebuffer_size
        if w == 0 or h == 0:
            return
        if self.follow is not None:
            self.camera.target = self.follow.target_at(self.player.time)
        self.renderer.render(self.scene, self.player.time, self.camera, self.ctx.screen, (w, h), samples=self.samples)
        self._draw_overlay(w, h)

    def screenshot(self, path=None) -> Path:
        """Save what the window shows as a PNG (default: a new ``quatrig-NNN.png`` in the current folder)."""
        from PIL import Image

        w, h = self.framebuffer_size
        raw = self.ctx.screen.read(viewport=(0, 0, w, h), components=3, alignment=1)
        img = np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 3)[::-1]
        target = Path(path) if path else _unique_path("quatrig", Path.cwd())
        Image.fromarray(np.ascontiguousarray(img)).save(target)
        self.screenshots.append(target)
        print(f"screenshot: {target.resolve()}", file=sys.stderr)
        return target

    def run(self) -> None:
        """Loop until the window closes: advance the player by wall-clock time, draw, handle input."""
        glfw = self.glfw
        t_open = last = time.perf_counter()
        frames, t_fps = 0, last
        shot_done = False
        try:
            while not glfw.window_should_close(self.window):
                now = time.perf_counter()
                self.player.advance(now - last)
                last = now
                self.draw()
                if self._want_shot:
                    self._want_shot = False
                    self.screenshot()
                if self.screenshot_after is not None and not shot_done and now - t_open >= self.screenshot_after:
                    shot_done = True
                    self.screenshot(self.screenshot_path)
                glfw.swap_buffers(self.window)
                glfw.poll_events()
                frames += 1
                if now - t_fps >= 0.5:
                    self._render_fps = frames / (now - t_fps)
                    frames, t_fps = 0, now
                if self.quit_after is not None and now - t_open >= self.quit_after:
                    break
        finally:
            self.close()

    def close(self) -> None:
        if self.window:
            self.glfw.destroy_window(self.window)
            self.window = None
            self.glfw.terminate()


def play(content, **options) -> Viewer:
    """Open a window on a clip, clips or a scene and run until it closes; returns the viewer."""
    from .output import as_scene

    scene = as_scene(content)
    v = Viewer(scene, **options)
    v.run()
    return v
