"""The one renderer behind the window and the offscreen output (OpenGL 3.3 core through moderngl).

A frame is drawn in passes: soft contact shadows into a small top-down texture (MAX blending), the
gradient background, the ground (procedural grid darkened by the shadow texture, fading at its edge),
instanced lit meshes (octahedral bones, joint spheres, axis and path tubes), then text on top.
"""

from __future__ import annotations

import numpy as np

from . import meshes, shaders
from .camera import Camera
from .scene import Scene, parse_color
from .text import GlyphAtlas

__all__ = ["Renderer"]


def _mat(m: np.ndarray) -> bytes:
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).T).tobytes()


class _InstanceBuffer:
    """A growable dynamic buffer (orphaned to a bigger size when needed; VAOs stay valid)."""

    def __init__(self, ctx, nbytes: int) -> None:
        self.buffer = ctx.buffer(reserve=max(nbytes, 64), dynamic=True)

    def write(self, data: np.ndarray) -> None:
        raw = np.ascontiguousarray(data, dtype=np.float32).tobytes()
        if len(raw) > self.buffer.size:
            self.buffer.orphan(max(len(raw), 2 * self.buffer.size))
        if raw:
            self.buffer.write(raw)


class Renderer:
    """Draws a :class:`~quatrig.render.scene.Scene` into any moderngl framebuffer.

    Parameters
    ----------
    ctx : moderngl.Context
        An OpenGL 3.3+ context (a window's or a standalone one).
    shadow_resolution : int
        Side of the top-down contact-shadow texture.
    """

    def __init__(self, ctx, shadow_resolution: int = 256) -> None:
        import moderngl

        self.ctx = ctx
        self._mgl = moderngl
        prog = ctx.program
        self.p_bg = prog(vertex_shader=shaders.BACKGROUND_VS, fragment_shader=shaders.BACKGROUND_FS)
        self.p_lit = prog(vertex_shader=shaders.LIT_VS, fragment_shader=shaders.LIT_FS)
        self.p_shadow = prog(vertex_shader=shaders.SHADOW_VS, fragment_shader=shaders.SHADOW_FS)
        self.p_ground = prog(vertex_shader=shaders.GROUND_VS, fragment_shader=shaders.GROUND_FS)
        self.p_text = prog(vertex_shader=shaders.TEXT_VS, fragment_shader=shaders.TEXT_FS)
        self.p_rect = prog(vertex_shader=shaders.RECT_VS, fragment_shader=shaders.RECT_FS)

        self.vao_bg = ctx.vertex_array(self.p_bg, [])
        quad = np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]], dtype=np.float32)
        unit = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=np.float32)
        self.vbo_quad = ctx.buffer(quad.tobytes())
        self.vbo_unit = ctx.buffer(unit.tobytes())
        self.vao_ground = ctx.vertex_array(self.p_ground, [(self.vbo_quad, "2f", "in_corner")])

        self.meshes = {}
        self.instances = {}
        self.vaos = {}
        for key, verts in (
            ("bone", meshes.octahedral_bone()),
            ("joint", meshes.sphere(1)),
            ("tube", meshes.cylinder(8)),
        ):
            vbo = ctx.buffer(verts.tobytes())
            inst = _InstanceBuffer(ctx, 80 * 64)
            self.meshes[key] = (vbo, len(verts))
            self.instances[key] = inst
            self.vaos[key] = ctx.vertex_array(
                self.p_lit, [(vbo, "3f 3f", "in_pos", "in_normal"), (inst.buffer, "16f 4f/i", "in_model", "in_color")]
            )
        self.shadow_inst = _InstanceBuffer(ctx, 28 * 64)
        self.vao_shadow = ctx.vertex_array(
            self.p_shadow,
            [(self.vbo_quad, "2f", "in_corner"), (self.shadow_inst.buffer, "3f 3f 1f/i", "in_a", "in_b", "in_radius")],
        )
        self.shadow_tex = ctx.texture((shadow_resolution, shadow_resolution), 1, dtype="f1")
        self.shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_tex.repeat_x = self.shadow_tex.repeat_y = False
        self.shadow_fbo = ctx.framebuffer(color_attachments=[self.shadow_tex])

        self.text_inst = _InstanceBuffer(ctx, 64 * 256)
        self.vao_text = ctx.vertex_array(
            self.p_text,
            [(self.vbo_unit, "2f", "in_corner"),
             (self.text_inst.buffer, "3f 4f 4f 4f/i", "in_anchor", "in_rect", "in_uv", "in_color")],
        )  # fmt: skip
        self.rect_inst = _InstanceBuffer(ctx, 32 * 64)
        self.vao_rect = ctx.vertex_array(
            self.p_rect, [(self.vbo_unit, "2f", "in_corner"), (self.rect_inst.buffer, "4f 4f/i", "in_rect", "in_color")]
        )
        self._atlases: dict[int, tuple[GlyphAtlas, object]] = {}

    # -- helpers ----------------------------------------------------------------------------------
    def atlas(self, size: int) -> tuple[GlyphAtlas, object]:
        """The glyph atlas and its texture for a font size (made once)."""
        if size not in self._atlases:
            a = GlyphAtlas(size)
            h, w, _ = a.image.shape
            tex = self.ctx.texture((w, h), 2, np.ascontiguousarray(a.image).tobytes())
            tex.filter = (self._mgl.LINEAR, self._mgl.LINEAR)
            self._atlases[size] = (a, tex)
        return self._atlases[size]

    def _draw_lit(self, key: str, models: np.ndarray, colors: np.ndarray) -> None:
        n = len(models)
        if n == 0:
            return
        data = np.concatenate([models.transpose(0, 2, 1).reshape(n, 16), colors.reshape(n, 4)], axis=1)
        self.instances[key].write(data)
        self.vaos[key].render(self._mgl.TRIANGLES, vertices=self.meshes[key][1], instances=n)

    # -- public drawing ---------------------------------------------------------------------------
    def render(self, scene: Scene, time: float, camera: Camera, framebuffer, size: tuple[int, int]) -> None:
        """Draw ``scene`` at ``time`` seen through ``camera`` into ``framebuffer`` of ``size`` (w, h) pixels."""
        ctx, mgl = self.ctx, self._mgl
        w, h = size
        frame = scene.frame(time)
        vp = camera.view_projection(w / h)
        ground_y, centre, half = scene.ground()

        # 1. contact shadows, top-down
        draw_shadows = scene.show_shadows and len(frame.shadow_segments) > 0
        if draw_shadows:
            self.shadow_fbo.use()
            self.shadow_fbo.clear(0.0, 0.0, 0.0, 0.0)
            ctx.disable(mgl.DEPTH_TEST | mgl.CULL_FACE)
            ctx.enable(mgl.BLEND)
            ctx.blend_func = mgl.ONE, mgl.ONE
            ctx.blend_equation = mgl.MAX
            self.shadow_inst.write(frame.shadow_segments)
            self.p_shadow["center"].value = tuple(centre)
            self.p_shadow["half_size"].value = half
            self.p_shadow["ground_y"].value = ground_y
            self.p_shadow["height_scale"].value = 0.35 * scene.size
            self.vao_shadow.render(mgl.TRIANGLE_STRIP, vertices=4, instances=len(frame.shadow_segments))
            ctx.blend_equation = mgl.FUNC_ADD

        framebuffer.use()
        ctx.viewport = (0, 0, w, h)
        framebuffer.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)

        # 2. background
        ctx.disable(mgl.DEPTH_TEST | mgl.BLEND | mgl.CULL_FACE)
        self.p_bg["top"].value = tuple(scene.background_top)
        self.p_bg["bottom"].value = tuple(scene.background_bottom)
        self.vao_bg.render(mgl.TRIANGLES, vertices=3)

        # 3. ground
        if scene.show_grid or draw_shadows:
            ctx.enable(mgl.BLEND | mgl.DEPTH_TEST)
            ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
            g = self.p_ground
            g["view_proj"].write(_mat(vp))
            g["center"].value = tuple(centre)
            g["half_size"].value = half
            g["ground_y"].value = ground_y
            g["spacing"].value = scene.grid_spacing()
            g["show_grid"].value = 1.0 if scene.show_grid else 0.0
            g["show_shadow"].value = 1.0 if draw_shadows else 0.0
            g["floor_color"].value = tuple(scene.background_bottom * 0.35 + np.array([0.27, 0.29, 0.32]) * 0.65)
            g["line_color"].value = (0.62, 0.66, 0.72)
            if draw_shadows:
                self.shadow_tex.use(0)
            else:
                self.shadow_fbo.clear(0.0)
                self.shadow_tex.use(0)
            g["shadow"].value = 0
            self.vao_ground.render(mgl.TRIANGLE_STRIP, vertices=4)

        # 4. figures, axes, paths
        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.BLEND)
        p = self.p_lit
        p["view_proj"].write(_mat(vp))
        eye = camera.eye
        p["eye"].value = tuple(eye)
        v = camera.view()
        light = v[2, :3] * 0.45 + np.array([0.0, 1.0, 0.0]) * 0.8 - v[0, :3] * 0.6
        p["light_dir"].value = tuple(light / np.linalg.norm(light))
        p["emissive"].value = 0.0
        self._draw_lit("bone", frame.bone_models, frame.bone_colors)
        self._draw_lit("joint", frame.joint_models, frame.joint_colors)
        p["emissive"].value = 0.25
        self._draw_lit("tube", frame.tube_models, frame.tube_colors)

        # 5. names and labels on top
        items = [(pos, text, col, 13, "left", (8.0, -8.0)) for pos, text, col in frame.names]
        items += [(lb.position, lb.text, parse_color(lb.color), lb.size, "center", (0.0, 0.0)) for lb in frame.labels]
        if items:
            self.draw_text(items, vp, (w, h), screen_space=False)

    def draw_text(self, items, view_proj, viewport: tuple[int, int], screen_space: bool) -> None:
        """Draw strings: ``items`` of (anchor (3,), text, colour (4,), size px, align, pixel offset (2,))."""
        ctx, mgl = self.ctx, self._mgl
        by_size: dict[int, list] = {}
        for it in items:
            by_size.setdefault(int(it[3]), []).append(it)
        ctx.disable(mgl.DEPTH_TEST)
        ctx.enable(mgl.BLEND)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        t = self.p_text
        t["view_proj"].write(_mat(view_proj if view_proj is not None else np.eye(4)))
        t["viewport"].value = tuple(float(x) for x in viewport)
        t["screen_space"].value = 1.0 if screen_space else 0.0
        for size, group in by_size.items():
            atlas, tex = self.atlas(size)
            rows = []
            for anchor, text, col, _, align, off in group:
                lines = str(text).split("\n")
                qs = []
                for k, line in enumerate(lines):
                    q = atlas.layout(line, align)
                    q[:, 0] += off[0]
                    q[:, 1] += off[1] + (k - (len(lines) - 1) / 2 * (align == "center")) * atlas.line_height
                    qs.append(q)
                q = np.concatenate(qs)
                if len(q) == 0:
                    continue
                n = len(q)
                a = np.broadcast_to(np.asarray(anchor, dtype=np.float64).reshape(1, -1)[:, :3], (n, 3))
                c = np.broadcast_to(np.asarray(col, dtype=np.float64).reshape(1, 4), (n, 4))
                rows.append(np.concatenate([a, q, c], axis=1))
            if not rows:
                continue
            data = np.concatenate(rows)
            self.text_inst.write(data)
            tex.use(0)
            t["atlas"].value = 0
            self.vao_text.render(mgl.TRIANGLE_STRIP, vertices=4, instances=len(data))
        ctx.disable(mgl.BLEND)

    def draw_rects(self, rects, colors, viewport: tuple[int, int]) -> None:
        """Filled pixel rectangles (N, 4) x, y, w, h (y down) with colours (N, 4), alpha blended."""
        rects = np.asarray(rects, dtype=np.float64).reshape(-1, 4)
        if len(rects) == 0:
            return
        ctx, mgl = self.ctx, self._mgl
        ctx.disable(mgl.DEPTH_TEST)
        ctx.enable(mgl.BLEND)
        ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
        self.p_rect["viewport"].value = tuple(float(x) for x in viewport)
        self.rect_inst.write(np.concatenate([rects, np.asarray(colors, dtype=np.float64).reshape(-1, 4)], axis=1))
        self.vao_rect.render(mgl.TRIANGLE_STRIP, vertices=4, instances=len(rects))
        ctx.disable(mgl.BLEND)
