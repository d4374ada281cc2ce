"""The one renderer behind the window and the offscreen output (OpenGL 3.3 core through moderngl).

A frame is drawn in passes: the gradient background and the ground (a procedural grid fading at its
edge) — drawn once per camera and size into a cached framebuffer, then copied (a blit costs ~1 ms where
the grid shader costs ~15 ms on llvmpipe); soft contact shadows into a small top-down texture (MAX
blending), laid over the ground only around each figure's footprint; instanced lit meshes (octahedral
bones, joint spheres, axis and path tubes) — straight into the target, or, with multisampling, into a
multisampled texture averaged over the figures' screen box only (a full-screen MSAA resolve costs
~25 ms on llvmpipe); then text on top, names that would overlap skipped (major joints first).
"""

from __future__ import annotations

import numpy as np

from . import meshes, shaders
from .camera import Camera
from .context import gl_flush, software_renderer
from .scene import Frame, Scene, parse_color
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
        self.p_shadow_ground = prog(vertex_shader=shaders.SHADOW_GROUND_VS, fragment_shader=shaders.SHADOW_GROUND_FS)
        self.shadow_rects = _InstanceBuffer(ctx, 16 * 32)
        self.vao_shadow_ground = ctx.vertex_array(
            self.p_shadow_ground, [(self.vbo_quad, "2f", "in_corner"), (self.shadow_rects.buffer, "4f/i", "in_rect")]
        )
        self.p_composite = prog(vertex_shader=shaders.RECT_VS, fragment_shader=shaders.COMPOSITE_FS)
        self.composite_inst = _InstanceBuffer(ctx, 32 * 4)
        self.vao_composite = ctx.vertex_array(
            self.p_composite, [(self.vbo_unit, "2f", "in_corner"), (self.composite_inst.buffer, "4f 16x/i", "in_rect")]
        )  # fmt: skip
        self._bg: dict = {"key": None, "fbo": None, "size": None}
        self._msaa: dict = {"key": None, "fbo": None}
        #: Draw upside down (row 0 = top), so read-back needs no flip.
        self.flip = False

        self.meshes = {}
        self.instances = {}
        self.vaos = {}
        for key, verts in (
            ("bone", meshes.octahedral_bone()),
            ("joint", meshes.sphere(1)),
            ("joint_small", meshes.sphere(0)),
            ("tube", meshes.cylinder(8)),
        ):
            unique, index = meshes.indexed(verts)
            vbo = ctx.buffer(unique.tobytes())
            ibo = ctx.buffer(index.tobytes())
            inst = _InstanceBuffer(ctx, 80 * 64)
            self.meshes[key] = (vbo, len(index), ibo)
            self.instances[key] = inst
            self.vaos[key] = ctx.vertex_array(
                self.p_lit, [(vbo, "3f 3f", "in_pos", "in_normal"), (inst.buffer, "16f 4f/i", "in_model", "in_color")],
                index_buffer=ibo, index_element_size=4,
            )  # fmt: skip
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
        self._skinned = None
        #: a software renderer (llvmpipe): the frame's commands are flushed as soon as they are issued
        self.software = software_renderer(ctx)

    @property
    def skinned(self):
        """The :class:`~quatrig.render.skinned.SkinnedMeshDrawer` of this context (made on first use)."""
        if self._skinned is None:
            from .skinned import SkinnedMeshDrawer

            self._skinned = SkinnedMeshDrawer(self.ctx)
        return self._skinned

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

    def _draw_lit(self, key: str, models: np.ndarray, colors: np.ndarray, mask=None) -> None:
        if mask is not None and len(mask) == len(models):
            models, colors = models[mask], colors[mask]
        n = len(models)
        if n == 0:
            return
        data = np.concatenate([models.transpose(0, 2, 1).reshape(n, 16), colors.reshape(n, 4)], axis=1)
        self.instances[key].write(data)
        self.vaos[key].render(self._mgl.TRIANGLES, vertices=self.meshes[key][1], instances=n)

    # -- public drawing ---------------------------------------------------------------------------
    @property
    def y_sign(self) -> float:
        return -1.0 if self.flip else 1.0

    def _background(self, scene: Scene, camera: Camera, vp: np.ndarray, size: tuple[int, int]):
        """The framebuffer holding background + ground for this camera and size (redrawn only when they change)."""
        ctx, mgl = self.ctx, self._mgl
        ground_y, centre, half = scene.ground()
        draw_ground = scene.show_grid or scene.show_shadows
        key = (size, self.flip, camera.state(), scene.show_grid, draw_ground, ground_y, tuple(centre), half,
               scene.grid_spacing(), tuple(scene.background_top), tuple(scene.background_bottom))  # fmt: skip
        bg = self._bg
        if bg["key"] == key:
            return bg["fbo"]
        if bg["size"] != size:
            if bg["fbo"] is not None:
                for a in (*bg["fbo"].color_attachments, bg["fbo"].depth_attachment):
                    a.release()
                bg["fbo"].release()
            # a texture, not a renderbuffer: llvmpipe blits a texture into a window ~2x faster
            bg["fbo"] = ctx.framebuffer(color_attachments=[ctx.texture(size, 4)],
                                        depth_attachment=ctx.depth_renderbuffer(size))  # fmt: skip
            bg["size"] = size
        fbo = bg["fbo"]
        fbo.use()
        ctx.viewport = (0, 0, *size)
        fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        ctx.disable(mgl.DEPTH_TEST | mgl.BLEND | mgl.CULL_FACE)
        self.p_bg["top"].value = tuple(scene.background_top)
        self.p_bg["bottom"].value = tuple(scene.background_bottom)
        self.p_bg["y_sign"].value = self.y_sign
        self.vao_bg.render(mgl.TRIANGLES, vertices=3)
        if draw_ground:
            ctx.enable(mgl.BLEND | mgl.DEPTH_TEST)
            ctx.blend_func = mgl.SRC_ALPHA, mgl.ONE_MINUS_SRC_ALPHA
            g = self.p_ground
            g["view_proj"].write(_mat(vp))
            g["center"].value = tuple(centre)
            g["half_size"].value = half
            g["ground_y"].value = ground_y
            g["spacing"].value = scene.grid_spacing()
            g["show_grid"].value = 1.0 if scene.show_grid else 0.0
            g["floor_color"].value = tuple(scene.background_bottom * 0.35 + np.array([0.27, 0.29, 0.32]) * 0.65)
            g["line_color"].value = (0.62, 0.66, 0.72)
            self.vao_ground.render(mgl.TRIANGLE_STRIP, vertices=4)
        bg["key"] = key
        return fbo

    def _shadows(self, scene: Scene, frame, vp: np.ndarray, target) -> None:
        """Splat the contact shadows top-down, then darken the ground around each footprint (already bound target)."""
        ctx, mgl = self.ctx, self._mgl
        ground_y, centre, half = scene.ground()
        rects = _merge_rects(frame.shadow_boxes)
        viewport = ctx.viewport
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
        target.use()
        ctx.viewport = viewport
        ctx.blend_func = mgl.ZERO, mgl.ONE_MINUS_SRC_ALPHA
        g = self.p_shadow_ground
        g["view_proj"].write(_mat(vp))
        g["center"].value = tuple(centre)
        g["half_size"].value = half
        g["ground_y"].value = ground_y
        self.shadow_tex.use(0)
        g["shadow"].value = 0
        self.shadow_rects.write(rects)
        self.vao_shadow_ground.render(mgl.TRIANGLE_STRIP, vertices=4, instances=len(rects))
        ctx.disable(mgl.BLEND)

    def release_targets(self) -> None:
        """Free the cached background and multisample framebuffers (and the skinned meshes' GL objects)."""
        if self._skinned is not None:
            self._skinned.release()
            self._skinned = None
        for cache in (self._bg, self._msaa):
            fbo = cache.get("fbo")
            if fbo is not None:
                for a in (*fbo.color_attachments, fbo.depth_attachment):
                    a.release()
                fbo.release()
            cache.update(key=None, fbo=None, size=None)

    def _msaa_target(self, size: tuple[int, int], samples: int):
        m = self._msaa
        key = (size, samples)
        if m["key"] != key:
            if m["fbo"] is not None:
                for a in (*m["fbo"].color_attachments, m["fbo"].depth_attachment):
                    a.release()
                m["fbo"].release()
            color = self.ctx.texture(size, 4, samples=samples)
            depth = self.ctx.depth_renderbuffer(size, samples=samples)
            m["fbo"] = self.ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
            m["key"] = key
        return m["fbo"]

    @staticmethod
    def prepare(scene: Scene, time: float, camera: Camera, size: tuple[int, int]) -> Frame:
        """The CPU half of a frame — what :meth:`render` draws — made apart so that a sequence of frames can
        prepare the next while the driver still rasterizes this one.

        Parameters
        ----------
        scene : Scene
        time : float
            Seconds.
        camera : Camera
        size : (int, int)
            Width and height in pixels (the height sets the pixel size that local axes keep a minimum of).

        Returns
        -------
        Frame
            The scene's world-space instances at ``time``.
        """
        return scene.frame(time, pixel_size=camera.view_height() / max(int(size[1]), 1))

    def render(self, scene: Scene, time: float, camera: Camera, framebuffer, size: tuple[int, int],
               samples: int = 0, frame: Frame | None = None) -> None:  # fmt: skip
        """Draw ``scene`` at ``time`` seen through ``camera`` into ``framebuffer`` of ``size`` (w, h) pixels.

        ``framebuffer`` is single-sampled; ``samples`` > 1 antialiases the figures (drawn multisampled and
        averaged over their screen box).  ``frame``: the frame :meth:`prepare` made for these arguments
        (default: made here).  On a software renderer the commands are flushed at the end, so the
        rasterizer threads start on them at once.
        """
        ctx, mgl = self.ctx, self._mgl
        w, h = size
        size = (int(w), int(h))
        vp = camera.view_projection(w / h)
        if self.flip:
            vp = np.diag([1.0, -1.0, 1.0, 1.0]) @ vp
        pixel = camera.view_height() / max(h, 1)
        if frame is None:
            frame = self.prepare(scene, time, camera, size)

        # 1. background and ground: cached per camera, copied
        bg = self._background(scene, camera, vp, size)
        ctx.copy_framebuffer(framebuffer, bg)
        framebuffer.use()
        ctx.viewport = (0, 0, w, h)

        # 2. contact shadows over the ground
        if scene.show_shadows and len(frame.shadow_segments) > 0:
            self._shadows(scene, frame, vp, framebuffer)

        # 3. figures, axes, paths
        box = None
        if samples > 1:
            box = _screen_box(frame, camera, size, 0.08 * scene.size)
        if box is not None:
            msaa = self._msaa_target(size, samples)
            msaa.use()
            ctx.viewport = (0, 0, w, h)
            msaa.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self._draw_meshes(frame, camera, vp, pixel)
        if box is not None:
            framebuffer.use()
            ctx.viewport = (0, 0, w, h)
            ctx.disable(mgl.DEPTH_TEST)
            ctx.enable(mgl.BLEND)
            ctx.blend_func = mgl.ONE, mgl.ONE_MINUS_SRC_ALPHA
            c = self.p_composite
            c["viewport"].value = (float(w), float(h))
            c["y_sign"].value = self.y_sign
            c["samples"].value = int(samples)
            self._msaa["fbo"].color_attachments[0].use(0)
            c["figure"].value = 0
            self.composite_inst.write(np.array([[*box, 0.0, 0.0, 0.0, 0.0]]))
            self.vao_composite.render(mgl.TRIANGLE_STRIP, vertices=4, instances=1)
            ctx.disable(mgl.BLEND)

        # 4. names and labels on top
        items = _visible_names(frame.names, camera, size, self.atlas(13)[0])
        items += [(lb.position, lb.text, parse_color(lb.color), lb.size, "center", (0.0, 0.0)) for lb in frame.labels]
        if items:
            self.draw_text(items, vp, (w, h), screen_space=False)
        if self.software:  # hand the last commands to llvmpipe's threads now, not at the read-back
            flush = gl_flush()
            if flush is not None:
                flush()

    def _draw_meshes(self, frame, camera: Camera, vp: np.ndarray, pixel: float) -> None:
        ctx, mgl = self.ctx, self._mgl
        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.BLEND)
        ctx.front_face = "cw" if self.flip else "ccw"
        v = camera.view()
        light = v[2, :3] * 0.45 + np.array([0.0, 1.0, 0.0]) * 0.8 - v[0, :3] * 0.6
        light = light / np.linalg.norm(light)
        if frame.skins:  # GPU-skinned meshes first
            self.skinned.draw(frame.skins, vp, camera.eye, light)
            ctx.enable(mgl.DEPTH_TEST)
            ctx.disable(mgl.BLEND)
        p = self.p_lit
        p["view_proj"].write(_mat(vp))
        p["eye"].value = tuple(camera.eye)
        p["light_dir"].value = tuple(light)
        p["emissive"].value = 0.0
        # small spheres (a few pixels) as icosahedra: llvmpipe pays per triangle, and 80 faces show no better
        jm = frame.joint_models
        small = len(jm) and float(np.median(jm[:, 0, 0])) < 9.0 * pixel
        joint = "joint_small" if small else "joint"
        bf, jf = frame.bone_front, frame.joint_front
        p["in_front"].value = 0.0
        self._draw_lit("bone", frame.bone_models, frame.bone_colors, ~bf if len(bf) else None)
        self._draw_lit(joint, jm, frame.joint_colors, ~jf if len(jf) else None)
        p["emissive"].value = 0.25
        self._draw_lit("tube", frame.tube_models, frame.tube_colors)
        if bf.any() or jf.any():  # bones over the meshes: depth-tested among themselves, in front of the rest
            p["emissive"].value = 0.0
            p["in_front"].value = 1.0
            self._draw_lit("bone", frame.bone_models, frame.bone_colors, bf)
            self._draw_lit(joint, jm, frame.joint_colors, jf)
            p["in_front"].value = 0.0
        ctx.front_face = "ccw"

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
        t["y_sign"].value = self.y_sign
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
        self.p_rect["y_sign"].value = self.y_sign
        self.rect_inst.write(np.concatenate([rects, np.asarray(colors, dtype=np.float64).reshape(-1, 4)], axis=1))
        self.vao_rect.render(mgl.TRIANGLE_STRIP, vertices=4, instances=len(rects))
        ctx.disable(mgl.BLEND)


def _merge_rects(rects: np.ndarray) -> np.ndarray:
    """Merge overlapping (N, 4) x0, z0, x1, z1 rectangles until none overlap (so no ground spot is darkened twice)."""
    out = [np.asarray(r, dtype=np.float64) for r in np.asarray(rects).reshape(-1, 4)]
    merged = True
    while merged and len(out) > 1:
        merged = False
        for i in range(len(out)):
            for j in range(i + 1, len(out)):
                a, b = out[i], out[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    out[i] = np.concatenate([np.minimum(a[:2], b[:2]), np.maximum(a[2:], b[2:])])
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return np.array(out).reshape(-1, 4)


def _screen_box(frame, camera: Camera, size: tuple[int, int], pad: float):
    """(x, y, w, h) pixel box (y down) holding every mesh of ``frame``, or None when nothing is drawn."""
    pts = [m[:, :3, 3] for m in (frame.bone_models, frame.joint_models, frame.tube_models) if len(m)]
    if len(frame.mesh_points):
        pts.append(np.asarray(frame.mesh_points, dtype=np.float64))
    pts += [m[:, :3, 3] + m[:, :3, 1] for m in (frame.bone_models, frame.tube_models) if len(m)]
    if not pts:
        return None
    p = np.concatenate(pts).astype(np.float64)
    lo, hi = p.min(axis=0) - pad, p.max(axis=0) + pad
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w, h = size
    v = camera.view()
    if np.any((corners - camera.eye) @ -v[2, :3] <= camera.distance * 0.01):  # a corner behind the eye
        return (0.0, 0.0, float(w), float(h))
    px = camera.project(corners, w, h)
    x0, y0 = np.clip(np.floor(px.min(axis=0)) - 2, 0, [w, h])
    x1, y1 = np.clip(np.ceil(px.max(axis=0)) + 2, 0, [w, h])
    if x1 <= x0 or y1 <= y0:
        return None
    return (float(x0), float(y0), float(x1 - x0), float(y1 - y0))


def _visible_names(names, camera: Camera, size: tuple[int, int], atlas) -> list:
    """Text items for the joint names whose boxes do not overlap a higher-priority name's box."""
    if not names:
        return []
    w, h = size
    pos = np.array([n[0] for n in names], dtype=np.float64)
    px = camera.project(pos, w, h)
    order = np.argsort([-n[3] for n in names], kind="stable")
    taken: list[tuple[float, float, float, float]] = []
    items = []
    for k in order:
        anchor, text, col, _ = names[k]
        x0, y0 = px[k, 0] + 8.0, px[k, 1] - 8.0
        box = (x0 - 2, y0 - 1, x0 + atlas.text_width(text) + 2, y0 + atlas.line_height + 1)
        if not (np.isfinite(box[0]) and np.isfinite(box[1])):
            continue
        if any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3] for b in taken):
            continue
        taken.append(box)
        items.append((anchor, text, col, 13, "left", (8.0, -8.0)))
    return items
