"""GPU skinning, the OpenGL half: skinned meshes uploaded once, a joint palette texture per frame, and a
transform-feedback read-back of the very vertex shader that draws (for tests and tools).

A :class:`SkinnedMeshDrawer` belongs to one :class:`~quatrig.render.renderer.Renderer` (one context).  Mesh
buffers and textures are made the first time a mesh is drawn and kept (keyed by the mesh object) — per frame
only the palettes of all drawn meshes go up, in one texture upload.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as _core
from ..errors import RenderError
from .context import gl_flush, software_renderer
from .culling import clip_rows, front_triangles
from .skinning import (
    INSTANCE_VEC4,
    MAX_INSTANCES,
    PALETTE_WIDTH,
    SKINNED_DRAW_VS,
    TEXELS_PER_JOINT,
    influence_sets,
    instance_rows,
    skinned_fragment_shader,
    skinned_vertex_shader,
)

__all__ = ["SkinnedMeshDrawer", "GpuMesh", "mesh_normals", "cache_friendly"]

_SRGB8_ALPHA8 = 0x8C43  # GL_SRGB8_ALPHA8: the sampler decodes sRGB to linear
_ALPHA_MODES = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}

#: On a software renderer, the triangles of a flushed chunk: a mesh's characters are drawn a chunk of whole
#: characters at a time — the fewest whose triangles reach this many — with a ``glFlush`` after each.  llvmpipe
#: rasterizes nothing until a flush hands it the binned scene, so one frame's front end (the draw calls, on the
#: calling thread) and its rasterization (on llvmpipe's threads) ran one after the other; chunked, the threads
#: rasterize the characters already drawn while the next ones are being drawn.
FLUSH_TRIANGLES = 30_000


def _model_rows(inst: list, colours: list) -> np.ndarray:
    """(N, 20) float32 instance rows of the drawing shader: the placement (column-major) and the colour."""
    data = np.empty((len(inst), 20), dtype=np.float32)
    data[:, :16] = np.asarray([e[0] for e in inst], dtype=np.float64).transpose(0, 2, 1).reshape(-1, 16)
    data[:, 16:] = colours
    return data


def mesh_normals(positions: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(V, 3) smooth unit normals: area-weighted face normals summed at each vertex (for meshes without any)."""
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    face = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    acc = np.zeros_like(p)
    for k in range(3):
        np.add.at(acc, t[:, k], face)
    n = np.linalg.norm(acc, axis=1, keepdims=True)
    return acc / np.where(n > 0, n, 1.0)


#: Mesa's llvmpipe shades the vertices of an indexed draw per run of this many indices (each distinct index
#: once per run): triangles whose vertices are near in the index buffer share shaded vertices.
_INDEX_RUN = 1024


def _shaded_vertices(idx: np.ndarray) -> int:
    """Vertex shader runs an indexed draw of ``idx`` costs on llvmpipe (distinct indices per run)."""
    return sum(len(np.unique(idx[k : k + _INDEX_RUN])) for k in range(0, len(idx), _INDEX_RUN))


def _morton(points: np.ndarray) -> np.ndarray:
    """(N,) 30-bit Morton (Z-order) codes of (N, 3) points in their bounding box."""
    span = max(float(np.ptp(points, axis=0).max()), 1e-30)
    q = ((points - points.min(axis=0)) / span * 1023).astype(np.int64)
    code = np.zeros(len(points), np.int64)
    for b in range(10):
        for a in range(3):
            code |= ((q[:, a] >> b) & 1) << (3 * b + a)
    return code


def cache_friendly(indices: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(T, 3) triangles reordered so that fewer vertices are shaded twice: the best of the stored order, by
    lowest vertex index, and by the Z-order of the triangle centres (CesiumMan: 9,401 → 3,801 vertex shader
    runs a draw for 3,273 vertices).  The same triangles, so the same picture (blended meshes keep their order).

    Examples
    --------
    >>> t = np.array([[0, 1, 2], [3, 4, 5], [0, 2, 3]])
    >>> sorted(map(tuple, cache_friendly(t, np.random.default_rng(0).random((6, 3))))) == sorted(map(tuple, t))
    True
    """
    t = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if len(t) * 3 <= _INDEX_RUN:
        return t
    candidates = [t, t[np.argsort(t.min(axis=1), kind="stable")],
                  t[np.argsort(_morton(np.asarray(positions, np.float64)[t].mean(axis=1)), kind="stable")]]  # fmt: skip
    return min(candidates, key=lambda c: _shaded_vertices(c.reshape(-1)))


def _material(mesh):
    from ..mesh import Material

    m = getattr(mesh, "material", None)
    return Material() if m is None else m


class GpuMesh:
    """One skinned mesh's vertex buffers, index buffer and base colour texture in one context."""

    def __init__(self, ctx, mesh, software: bool = False) -> None:
        import moderngl

        pos = np.asarray(mesh.positions, dtype=np.float64)
        idx = np.asarray(mesh.indices, dtype=np.int64).reshape(-1)
        if len(idx) == 0:
            idx = np.arange(len(pos) - len(pos) % 3)
        nrm = getattr(mesh, "normals", None)
        nrm = mesh_normals(pos, idx) if nrm is None else np.asarray(nrm, dtype=np.float64)
        missing = ~(np.linalg.norm(nrm, axis=1) > 0.5)  # zero (absent) or NaN normals: smooth ones instead
        if missing.any():
            nrm = np.where(missing[:, None], mesh_normals(pos, idx), nrm)
        uvs = getattr(mesh, "uvs", None)
        joints, weights = influence_sets(mesh.joints, mesh.weights)
        self.n_sets = joints.shape[1] // 4
        self.n_vertices = len(pos)
        self.n_indices = len(idx)
        self.n_joints = int(np.asarray(mesh.inverse_bind).shape[0]) if hasattr(mesh, "inverse_bind") else None
        mat = _material(mesh)
        self.material = mat
        self.base_color = tuple(float(c) for c in np.asarray(mat.base_color, dtype=np.float64).reshape(4))
        self.alpha_mode = _ALPHA_MODES.get(str(mat.alpha_mode).upper(), 0)
        self.alpha_cutoff = float(mat.alpha_cutoff if mat.alpha_cutoff is not None else 0.5)
        self.double_sided = bool(mat.double_sided)
        self.has_uvs = uvs is not None
        uv = np.zeros((len(pos), 2)) if uvs is None else np.asarray(uvs, dtype=np.float64)
        f32 = np.float32
        self.buffers = {
            "pos": ctx.buffer(np.ascontiguousarray(pos, f32).tobytes()),
            "normal": ctx.buffer(np.ascontiguousarray(nrm, f32).tobytes()),
            "uv": ctx.buffer(np.ascontiguousarray(uv, f32).tobytes()),
            "joints": ctx.buffer(joints.tobytes()),
            "weights": ctx.buffer(weights.tobytes()),
        }
        # two-phase DQS: the bind vertices after the non-rigid residual of the inverse binds (the CPU's own)
        dqs_input = getattr(mesh, "_dqs_input", None)
        dp, dn = pos, nrm  # what DQS starts from: these (repaired normals) unless the binds are not rigid
        if dqs_input is not None:
            two_phase = dqs_input()
            if two_phase[0] is not mesh.positions:
                dp, dn = two_phase
                self.buffers["dqs_pos"] = ctx.buffer(np.ascontiguousarray(dp, f32).tobytes())
                self.buffers["dqs_normal"] = ctx.buffer(np.ascontiguousarray(dn, f32).tobytes())
        if str(getattr(mat, "alpha_mode", "OPAQUE")).upper() != "BLEND":  # blended triangles keep their order
            idx = cache_friendly(idx, pos).reshape(-1)
        self.index = ctx.buffer(np.ascontiguousarray(idx, np.uint32).tobytes())
        # what the CPU skinning kernels need: the shader's very inputs (float32; pivot = slot 0, the heaviest)
        self.cpu_inputs = {
            "lbs": (np.ascontiguousarray(pos, f32), np.ascontiguousarray(nrm, f32)),
            "dqs": (np.ascontiguousarray(dp, f32), np.ascontiguousarray(dn, f32)),
            "joints": np.ascontiguousarray(joints, np.int64),
            "weights": np.ascontiguousarray(weights, f32),
            "pivots": np.zeros(len(pos), np.int64),
            "triangles": np.ascontiguousarray(idx.reshape(-1, 3), np.uint32),
        }
        self.texture = None
        self.decode_in_shader = False
        tex = getattr(mat, "texture", None)
        if tex is not None and self.has_uvs:
            img = np.ascontiguousarray(np.asarray(tex, dtype=np.uint8))
            if img.ndim != 3 or img.shape[2] != 4:
                raise RenderError(f"expected a base colour texture of shape (H, W, 4) uint8, got {img.shape}")
            h, w = img.shape[:2]
            # glTF's first image row is v = 0, and so is OpenGL's first uploaded row: no flip
            # an sRGB texture decodes every texel before filtering: exact, free on a GPU, but it costs ~1.7x the
            # whole frame on llvmpipe — there the texture is plain RGBA8 and the shader decodes after filtering
            self.decode_in_shader = software
            fmt = {} if software else {"internal_format": _SRGB8_ALPHA8}
            t = ctx.texture((w, h), 4, img.tobytes(), **fmt)
            t.build_mipmaps()
            t.repeat_x = t.repeat_y = True
            if software:  # llvmpipe: anisotropic filtering doubled the frame time, trilinear cost 10 % more
                t.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
            else:
                t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
                t.anisotropy = 8.0
            self.texture = t
        self._vaos: dict = {}
        self._slots: list[dict] = []
        self._crowd: dict = {}
        #: arrays the CPU path reuses from frame to frame (palettes, skinned vertices, culled triangles)
        self.scratch: dict = {}
        self._uv = np.ascontiguousarray(uv, np.float32)

    def attributes(self, program, dqs: bool) -> list:
        """The (buffer, format, names...) list binding this mesh's vertices to ``program``."""
        s = self.n_sets
        b = self.buffers
        two_phase = dqs and "dqs_pos" in b
        content = [(b["dqs_pos" if two_phase else "pos"], "3f", "in_pos"),
                   (b["dqs_normal" if two_phase else "normal"], "3f", "in_normal")]  # fmt: skip
        if "in_uv" in set(program):
            content.append((b["uv"], "2f", "in_uv"))
        content.append((b["joints"], " ".join(["4i"] * s), *[f"in_joints{k}" for k in range(s)]))
        content.append((b["weights"], " ".join(["4f"] * s), *[f"in_weights{k}" for k in range(s)]))
        return content

    def tf_vao(self, ctx, program, dqs: bool):
        """The vertex array feeding the skinning shader ``program`` (transform feedback, no index buffer)."""
        key = (id(program), dqs and "dqs_pos" in self.buffers)
        if key not in self._vaos:
            self._vaos[key] = ctx.vertex_array(program, self.attributes(program, dqs))
        return self._vaos[key]

    def skin_vao(self, ctx, program, dqs: bool):
        """The indexed vertex array drawing this mesh with the skinning shader ``program`` (instanced)."""
        key = ("draw", id(program), dqs and "dqs_pos" in self.buffers)
        if key not in self._vaos:
            self._vaos[key] = ctx.vertex_array(program, self.attributes(program, dqs), index_buffer=self.index,
                                               index_element_size=4)  # fmt: skip
        return self._vaos[key]

    def slot(self, ctx, k: int, draw_program) -> dict:
        """Output buffer ``k`` of this mesh's skinned vertices (one per distinct pose in a frame), with its
        instance buffer and the vertex array drawing it."""
        while len(self._slots) <= k:
            out = ctx.buffer(reserve=self.n_vertices * 24)
            inst = ctx.buffer(reserve=80 * 4, dynamic=True)
            content = [(out, "3f 3f", "in_pos", "in_normal"), (inst, "16f 4f/i", "in_model", "in_color")]
            if "in_uv" in set(draw_program):
                content.append((self.buffers["uv"], "2f", "in_uv"))
            vao = ctx.vertex_array(draw_program, content, index_buffer=self.index, index_element_size=4)
            self._slots.append({"out": out, "inst": inst, "vao": vao})
        return self._slots[k]

    def crowd(self, ctx, n: int, draw_program) -> dict:
        """Buffers of ``n`` CPU-skinned characters (at most ``n`` poses) of this mesh and the vertex array
        drawing them with ``draw_program``: pose k's skinned vertices at vertex k·V (``pos``, ``normal``; ``uv``
        repeated), one instance row (model, colour) per character (``inst``), one indirect draw command per
        character (``cmd``: count, 1, first index, base vertex, base instance) and the index buffer (``index``:
        row 0 every triangle, row 1 + c character c's front triangles)."""
        c = self._crowd
        if c.get("capacity", 0) < n:
            self._release_crowd()
            cap = max(n, 2 * c.get("capacity", 0), 4)
            nv = self.n_vertices
            tri = self.cpu_inputs["triangles"]
            index = ctx.buffer(reserve=(cap + 1) * tri.nbytes, dynamic=True)
            index.write(tri)
            c.update(capacity=cap, vaos={}, index=index,
                     pos=ctx.buffer(reserve=cap * nv * 12), normal=ctx.buffer(reserve=cap * nv * 12),
                     inst=ctx.buffer(reserve=cap * 80, dynamic=True), cmd=ctx.buffer(reserve=cap * 20, dynamic=True),
                     uv=ctx.buffer(np.tile(self._uv, (cap, 1)).tobytes()))  # fmt: skip
        key = id(draw_program)
        if key not in c["vaos"]:
            content = [(c["pos"], "3f", "in_pos"), (c["normal"], "3f", "in_normal"),
                       (c["inst"], "16f 4f/i", "in_model", "in_color")]  # fmt: skip
            if "in_uv" in set(draw_program):
                content.append((c["uv"], "2f", "in_uv"))
            c["vaos"][key] = ctx.vertex_array(draw_program, content, index_buffer=c["index"], index_element_size=4)
        return c

    def cull_buffers(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 3T) uint32, (n,) int64 and (n, V, 3) float64 arrays kept for
        :func:`~quatrig.render.culling.front_triangles` (``out``, ``counts``, ``work``)."""
        c = self.scratch
        if c.get("cull_out") is None or len(c["cull_out"]) < n:
            size = max(n, 2 * (0 if c.get("cull_out") is None else len(c["cull_out"])), 4)
            c["cull_out"] = np.empty((size, self.n_indices), np.uint32)
            c["cull_counts"] = np.empty(size, np.int64)
            c["cull_work"] = np.empty((size, self.n_vertices, 3))
        return c["cull_out"][:n], c["cull_counts"][:n], c["cull_work"][:n]

    def _release_crowd(self) -> None:
        c = self._crowd
        for v in c.pop("vaos", {}).values():
            v.release()
        for name in ("pos", "normal", "inst", "cmd", "uv", "index"):
            if name in c:
                c.pop(name).release()

    def release(self) -> None:
        for v in self._vaos.values():
            v.release()
        self._release_crowd()
        self._crowd.clear()
        self.scratch.clear()
        for slot in self._slots:
            for obj in slot.values():
                obj.release()
        for b in self.buffers.values():
            b.release()
        self.index.release()
        if self.texture is not None:
            self.texture.release()


class SkinnedMeshDrawer:
    """Draws skinned meshes in one context: the skinning programs (one per influence-set count, run by transform
    feedback), the drawing programs, the uploaded meshes and the palette texture."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self._programs: dict = {}
        self._capture: dict[int, object] = {}
        self._meshes: dict[int, tuple[object, GpuMesh]] = {}  # by id; the mesh is kept alive with its buffers
        self.palette = None
        self._palette_rows = 0
        self._white = ctx.texture((1, 1), 4, bytes([255, 255, 255, 255]))
        #: a software renderer (llvmpipe): sRGB textures are decoded in the shader, after filtering
        self.software = software_renderer(ctx)
        #: a pose drawn by at least this many characters is skinned once by transform feedback, then drawn
        #: instanced; poses drawn fewer times are skinned in the drawing shader (one instanced call per mesh);
        #: neither with :attr:`cpu_skinning`
        self.share_min = 2
        #: triangles of a flushed chunk of characters (:data:`FLUSH_TRIANGLES` on a software renderer, else
        #: None: one instanced call per mesh, flushed with the frame)
        self.flush_triangles = FLUSH_TRIANGLES if self.software else None
        #: skin every pose on the CPU (the numba kernels of :meth:`SkinnedMesh.deform`, on every core) and
        #: draw the skinned vertices, instead of skinning in the vertex shader (poses drawn once) or by
        #: transform feedback (shared poses).  On a software renderer (llvmpipe) by default: it runs vertex
        #: shaders on one thread, and the CPU's vertices let :attr:`cull_back_faces` drop half the triangles
        #: before llvmpipe sets them up; a GPU skins in its shaders.
        self.cpu_skinning = self.software and ctx.version_code >= 430  # glMultiDrawElementsIndirect
        #: with :attr:`cpu_skinning`: the CPU path from this many items (a character's skinned meshes) in a
        #: frame.  It pays for crowds (20 CesiumMan in their own poses: 31.7 / 34.1 fps against 29.4 / 28.2 in
        #: the shader); for a few characters the shader is as fast, and a process then never loads the numba
        #: kernels (~1 s; a first compile ~10 s)
        self.cpu_skinning_min = 8
        #: with :attr:`cpu_skinning`: submit only the triangles that face the camera
        #: (:mod:`~quatrig.render.culling`, OpenGL's own test; the same picture, half the triangle set-up)
        self.cull_back_faces = True

    def uses_cpu(self, items: int) -> bool:
        """Whether a frame of ``items`` skinned meshes is skinned by the CPU kernels (:attr:`cpu_skinning`,
        :attr:`cpu_skinning_min`, and numba there: ``QUATRIG_NUMBA`` is read each time)."""
        return self.cpu_skinning and items >= self.cpu_skinning_min and _core.numba_enabled()

    def draw_program(self, mask: bool = False):
        """The program drawing skinned vertices (instanced: a model matrix and a colour per character);
        ``mask``: the variant with the alpha-cutoff discard."""
        key = ("draw", bool(mask))
        if key not in self._programs:
            self._programs[key] = self.ctx.program(vertex_shader=SKINNED_DRAW_VS,
                                                   fragment_shader=skinned_fragment_shader(mask))  # fmt: skip
        return self._programs[key]

    def capture_program(self, n_sets: int):
        """The skinning vertex shader for ``n_sets`` influence sets, capturing ``v_world`` and ``v_normal`` by
        transform feedback — what every frame draws, and what :meth:`capture` reads back."""
        if n_sets not in self._capture:
            self._capture[n_sets] = self.ctx.program(vertex_shader=skinned_vertex_shader(n_sets),
                                                     varyings=["v_world", "v_normal"])  # fmt: skip
        return self._capture[n_sets]

    def gpu(self, mesh) -> GpuMesh:
        """The uploaded buffers of ``mesh`` (made on first use)."""
        entry = self._meshes.get(id(mesh))
        if entry is None:
            entry = self._meshes[id(mesh)] = (mesh, GpuMesh(self.ctx, mesh, self.software))
        return entry[1]

    def upload_palettes(self, palettes) -> list[int]:
        """Write (J, 5, 4) palettes into the palette texture; returns each one's first texel."""
        bases, total = [], 0
        for p in palettes:
            bases.append(total)
            total += p.shape[0] * TEXELS_PER_JOINT
        rows = max((total + PALETTE_WIDTH - 1) // PALETTE_WIDTH, 1)
        if self.palette is None or rows > self._palette_rows:
            if self.palette is not None:
                self.palette.release()
            self._palette_rows = max(rows, 2 * self._palette_rows)
            self.palette = self.ctx.texture((PALETTE_WIDTH, self._palette_rows), 4, dtype="f4")
            import moderngl

            self.palette.filter = (moderngl.NEAREST, moderngl.NEAREST)
        data = np.zeros((rows * PALETTE_WIDTH, 4), dtype=np.float32)
        if palettes:
            data[:total] = np.concatenate([p.reshape(-1, 4) for p in palettes])
        self.palette.write(data.tobytes(), viewport=(0, 0, PALETTE_WIDTH, rows))
        return bases

    def skin_program(self, n_sets: int, mask: bool = False):
        """The program skinning and drawing ``n_sets``-set meshes in one instanced call (each instance in its
        own pose); ``mask``: the variant with the alpha-cutoff discard."""
        key = ("skin", n_sets, bool(mask))
        if key not in self._programs:
            self._programs[key] = self.ctx.program(vertex_shader=skinned_vertex_shader(n_sets),
                                                   fragment_shader=skinned_fragment_shader(mask))  # fmt: skip
        return self._programs[key]

    def _set_skinning(self, prog, dqs: bool, rows: np.ndarray) -> None:
        """Bind the palette and write the per-instance ``rows`` (n ≤ MAX_INSTANCES, INSTANCE_VEC4, 4)."""
        self.palette.use(1)
        prog["palette"].value = 1
        prog["skin_dqs"].value = 1 if dqs else 0
        full = np.zeros((MAX_INSTANCES * INSTANCE_VEC4, 4), np.float32)
        full[: len(rows) * INSTANCE_VEC4] = rows.reshape(-1, 4)
        prog["instances"].write(full.tobytes())

    def draw(self, items, view_proj: np.ndarray, eye, light_dir, opacity: float = 1.0) -> None:
        """Draw ``items``: (mesh, palette (J, 5, 4), model (4, 4) affine, colour (4,) linear or None, dqs bool).

        All palettes go up in one texture upload.  A pose drawn once (each character in its own pose) is
        skinned in the drawing vertex shader: all such characters of one mesh are one instanced draw call,
        ``gl_InstanceID`` picking each one's palette and placement.  A pose shared by several characters is
        skinned once by transform feedback and its skinned vertices are drawn instanced (the vertex shader
        does the blending once, not once per character).  With :attr:`cpu_skinning` (a software renderer),
        from :attr:`cpu_skinning_min` items, every pose is skinned by the CPU kernels instead (a call per mesh
        and skinning method), and its characters are drawn by multi-draw commands (base vertex: the pose, base
        instance: the placement), each with only its front triangles (:attr:`cull_back_faces`).  Opaque and
        masked meshes first, near to far, then blended ones (no depth writes).  Single-sided materials cull
        back faces; the colour replaces the material's base colour factor when given (the generated body).
        """
        import moderngl

        ctx = self.ctx
        if not items:
            return
        poses: dict = {}  # (mesh, palette, method) -> the characters drawn in that pose
        for mesh, palette, model, colour, dqs in items:
            key = (id(mesh), id(palette), bool(dqs))
            if key not in poses:
                poses[key] = (mesh, palette, bool(dqs), [])
            poses[key][3].append((model, colour))
        bases = self.upload_palettes([j[1] for j in poses.values()])
        eye_pos = np.asarray(eye, dtype=np.float64)
        light = np.asarray(light_dir, dtype=np.float64)
        light = light / max(float(np.linalg.norm(light)), 1e-12)  # the shader takes it as unit length
        # draw calls: ("skin", gpu mesh, dqs, [(model, colour, palette base)]) — skinned while drawn — and
        # ("pass", gpu mesh, slot, [(model, colour)]) — skinned beforehand by transform feedback into ``slot``
        calls: list = []
        direct: dict = {}
        used: dict[int, int] = {}
        on_cpu: dict = {}  # gpu mesh -> (gpu mesh, {dqs: (palettes, their characters)}): skinned by the CPU
        on_the_cpu = self.uses_cpu(len(items))
        for (mesh, palette, dqs, inst), base in zip(poses.values(), bases, strict=True):
            g = self.gpu(mesh)
            if on_the_cpu:
                entry = on_cpu.setdefault(id(g), (g, {}))[1].setdefault(dqs, ([], []))
                entry[0].append(palette)
                entry[1].append(inst)
                continue
            if len(inst) < self.share_min:
                key = (id(g), dqs)
                if key not in direct:
                    direct[key] = ("skin", g, dqs, [])
                    calls.append(direct[key])
                direct[key][3].extend((m, c, base) for m, c in inst)
                continue
            k = used.get(id(g), 0)
            used[id(g)] = k + 1
            slot = g.slot(ctx, k, self.draw_program(g.alpha_mode == 1))
            prog = self.capture_program(g.n_sets)
            self._set_skinning(prog, dqs, instance_rows(np.eye(4)[None], [g.base_color], [base]))
            g.tf_vao(ctx, prog, dqs).transform(slot["out"], mode=moderngl.POINTS, vertices=g.n_vertices)
            calls.append(("pass", g, slot, inst))
        vp64 = np.asarray(view_proj, dtype=np.float64)
        ccw = ctx.front_face == "ccw"
        for g, methods in on_cpu.values():
            # every pose of the mesh in one crowd buffer (pose k at vertex k·V), every character's front triangles
            # in its own row of the crowd's index buffer, a draw call per skinning method
            characters = sum(len(inst) for _, insts in methods.values() for inst in insts)  # ≥ poses
            crowd = g.crowd(ctx, characters, self.draw_program(g.alpha_mode == 1))
            cull = self.cull_back_faces and not (g.double_sided or opacity < 1.0)
            k0 = c0 = 0
            for dqs, (palettes, insts) in methods.items():
                positions, normals = self.cpu_skin(g, palettes, dqs)
                crowd["pos"].write(positions, offset=k0 * positions[0].nbytes)
                crowd["normal"].write(normals, offset=k0 * normals[0].nbytes)
                chars = [(m, c, k) for k, inst in enumerate(insts) for m, c in inst]
                if cull:  # row 1 + c of the index buffer: character c's front triangles
                    pose = np.array([k for *_, k in chars], np.int64)
                    rows = clip_rows(vp64, np.stack([m for m, *_ in chars]))
                    out, counts = front_triangles(positions, pose, g.cpu_inputs["triangles"], rows, ccw,
                                                  *g.cull_buffers(len(chars)))  # fmt: skip
                    crowd["index"].write(out[: len(chars)], offset=(1 + c0) * out[0].nbytes)
                    first = (1 + c0 + np.arange(len(chars))) * out.shape[1]
                    chars = [
                        (m, c, k0 + k, int(f), 3 * int(n)) for (m, c, k), f, n in zip(chars, first, counts, strict=True)
                    ]
                else:  # row 0: all the triangles
                    chars = [(m, c, k0 + k, 0, g.n_indices) for m, c, k in chars]
                calls.append(("crowd", g, crowd, chars))
                k0 += len(palettes)
                c0 += len(chars)

        def near_to_far(inst: list) -> tuple[float, list]:
            d = np.sum((np.asarray([e[0] for e in inst], dtype=np.float64)[:, :3, 3] - eye_pos) ** 2, axis=1)
            order = np.argsort(d, kind="stable")
            return float(d[order[0]]), [inst[i] for i in order]

        # near to far, the calls and the instances in each: hidden fragments fail the early depth test
        ordered = [(near_to_far(inst), kind, g, x) for kind, g, x, inst in calls]
        ordered.sort(key=lambda c: c[0][0])
        calls = [(kind, g, x, inst) for (_, inst), kind, g, x in ordered]
        vp = np.ascontiguousarray(np.asarray(view_proj, np.float32).T).tobytes()
        ready: set = set()
        ctx.enable(moderngl.DEPTH_TEST)
        fbo = ctx.fbo
        see_through = opacity < 1.0
        flush = gl_flush() if self.flush_triangles else None
        pending = 0  # triangles drawn since the last flush

        def flushed(triangles: int) -> None:
            # before drawing ``triangles`` more: flush once a chunk's worth is waiting (never after the last)
            nonlocal pending
            if pending >= self.flush_triangles:
                flush()
                pending = 0
            pending += triangles

        for blend_pass in (False, True):
            for kind, g, x, inst in calls:
                blended = g.alpha_mode == 2 or see_through
                if blended != blend_pass:
                    continue
                mask = g.alpha_mode == 1
                prog = self.skin_program(g.n_sets, mask) if kind == "skin" else self.draw_program(mask)
                if id(prog) not in ready:
                    ready.add(id(prog))
                    prog["view_proj"].write(vp)
                    prog["eye"].value = tuple(float(v) for v in eye)
                    prog["light_dir"].value = tuple(float(v) for v in light)
                    prog["opacity"].value = float(opacity)
                    if prog.get("base_texture", None) is not None:
                        prog["base_texture"].value = 2
                if mask:
                    prog["alpha_cutoff"].value = g.alpha_cutoff
                prog["alpha_mode"].value = g.alpha_mode
                (g.texture if g.texture is not None else self._white).use(2)
                if prog.get("has_texture", None) is not None:
                    prog["has_texture"].value = (2 if g.decode_in_shader else 1) if g.texture is not None else 0
                if g.double_sided or see_through:
                    ctx.disable(moderngl.CULL_FACE)
                else:
                    ctx.enable(moderngl.CULL_FACE)
                    ctx.cull_face = "back"
                if blended:
                    ctx.enable(moderngl.BLEND)
                    ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
                    fbo.depth_mask = False
                colours = [c if c is not None else g.base_color for _, c, *_ in inst]
                per = len(inst)  # characters per draw call, each call flushed (a software renderer)
                chunked = flush is not None and not blended
                triangles = g.n_indices // 3
                if chunked:
                    per = max(1, -(-self.flush_triangles // max(triangles, 1)))
                if kind == "skin":
                    rows = instance_rows([m for m, *_ in inst], colours, [b for *_, b in inst])
                    vao = g.skin_vao(ctx, prog, x)
                    step = min(per, MAX_INSTANCES)
                    for k in range(0, len(rows), step):
                        chunk = rows[k : k + step]
                        self._set_skinning(prog, x, chunk)
                        if chunked:
                            flushed(len(chunk) * triangles)
                        vao.render(moderngl.TRIANGLES, vertices=g.n_indices, instances=len(chunk))
                elif kind == "crowd":  # pose k's vertices at k·V: a draw command per character
                    nv = g.n_vertices
                    x["inst"].write(_model_rows(inst, colours).tobytes())
                    cmd = np.zeros((len(inst), 5), np.uint32)
                    cmd[:, 0] = [e[4] for e in inst]  # indices: the character's front triangles, or all
                    cmd[:, 1] = 1
                    cmd[:, 2] = [e[3] for e in inst]  # its row of the index buffer
                    cmd[:, 3] = [e[2] * nv for e in inst]  # its pose's vertices
                    cmd[:, 4] = np.arange(len(inst))  # its instance row (placement, colour)
                    x["cmd"].write(cmd.tobytes())
                    vao = x["vaos"][id(prog)]
                    start = drawn = 0  # chunks: the fewest characters whose (front) triangles reach the flush size
                    for k, e in enumerate(inst):
                        drawn += e[4] // 3
                        if k + 1 == len(inst) or (chunked and drawn >= self.flush_triangles):
                            if chunked:
                                flushed(drawn)
                            vao.render_indirect(x["cmd"], moderngl.TRIANGLES, count=k + 1 - start, first=start)
                            start, drawn = k + 1, 0
                else:
                    data = _model_rows(inst, colours)
                    for k in range(0, len(data), per):
                        # the vertices of a draw call are fetched by the call: its instance rows can be replaced
                        chunk = data[k : k + per]
                        raw = chunk.tobytes()
                        if len(raw) > x["inst"].size:
                            x["inst"].orphan(max(len(raw), 2 * x["inst"].size))
                        x["inst"].write(raw)
                        if chunked:
                            flushed(len(chunk) * triangles)
                        x["vao"].render(moderngl.TRIANGLES, vertices=g.n_indices, instances=len(chunk))
                if blended:
                    fbo.depth_mask = True
                    ctx.disable(moderngl.BLEND)
        ctx.disable(moderngl.CULL_FACE)

    def cpu_skin(self, g: GpuMesh, palettes, dqs: bool) -> tuple[np.ndarray, np.ndarray]:
        """(N, V, 3) float32 skinned positions and unit normals of ``g``'s mesh in N poses, ``palettes``
        (J, 5, 4) each — what the skinning vertex shader computes, by the CPU kernels (into arrays kept for
        the next frame: valid until the next call)."""
        from ..mesh import _kernels

        n = len(palettes)
        c = g.scratch
        pal = c.get("palettes")
        if pal is None or pal.shape[0] < n or pal.shape[1:] != palettes[0].shape:
            size = max(n, 2 * (0 if pal is None else pal.shape[0]))
            pal = c["palettes"] = np.empty((size, *palettes[0].shape), np.float32)
            c["out"] = np.empty((2, size, g.n_vertices, 3), np.float32)
            c["x"] = np.empty((size, pal.shape[1], 3, 4), np.float32)
            c["q"] = np.empty((size, pal.shape[1], 8), np.float32)
        np.stack(palettes, out=pal[:n])
        out_p, out_n = c["out"][0, :n], c["out"][1, :n]
        i = g.cpu_inputs
        pos, nrm = i["dqs" if dqs else "lbs"]
        if dqs:
            q = c["q"][:n]
            q.reshape(n, -1, 2, 4)[...] = pal[:n, :, 3:]
            _kernels.dqs_nb(q, pos, nrm, i["joints"], i["weights"], i["pivots"], out_p, out_n)
        else:
            x = c["x"][:n]
            x[...] = pal[:n, :, :3]
            _kernels.lbs_nb(x, pos, nrm, i["joints"], i["weights"], out_p, out_n)
        return out_p, out_n

    def capture(self, mesh, palette: np.ndarray, dqs: bool, model=None) -> tuple[np.ndarray, np.ndarray]:
        """GPU-skinned world positions (V, 3) and unit normals (V, 3), read back by transform feedback.

        Runs the skinning vertex shader of :meth:`draw` with ``palette`` (J, 5, 4) and placement ``model``.
        """
        p, n = self.capture_instances(mesh, np.asarray(palette)[None], dqs, None if model is None else [model])
        return p[0], n[0]

    def capture_instances(self, mesh, palettes, dqs: bool, models=None) -> tuple[np.ndarray, np.ndarray]:
        """(N, V, 3) GPU-skinned positions and unit normals of N instances, each in its own pose: ``palettes``
        (N, J, 5, 4), placements ``models`` (N, 4, 4) (default identity).  One instanced transform-feedback
        call per :data:`MAX_INSTANCES` — the very shader, uniforms and instance rows :meth:`draw` uses.
        """
        import moderngl

        g = self.gpu(mesh)
        prog = self.capture_program(g.n_sets)
        pals = [np.asarray(p, np.float32) for p in palettes]
        n = len(pals)
        bases = self.upload_palettes(pals)
        models = np.broadcast_to(np.eye(4), (n, 4, 4)) if models is None else np.asarray(models, np.float64)
        rows = instance_rows(models, np.ones((n, 4)), bases)
        vao = g.tf_vao(self.ctx, prog, dqs)
        # a standalone context has no default framebuffer, and drawing (even rasteriser-discarded) needs one
        previous = self.ctx.fbo
        fbo = self.ctx.simple_framebuffer((1, 1))
        chunks = []
        try:
            fbo.use()
            out = self.ctx.buffer(reserve=max(min(n, MAX_INSTANCES), 1) * g.n_vertices * 6 * 4)
            try:
                for k in range(0, n, MAX_INSTANCES):
                    chunk = rows[k : k + MAX_INSTANCES]
                    self._set_skinning(prog, dqs, chunk)
                    vao.transform(out, mode=moderngl.POINTS, vertices=g.n_vertices, instances=len(chunk))
                    raw = out.read(size=len(chunk) * g.n_vertices * 24)
                    chunks.append(np.frombuffer(raw, dtype=np.float32).reshape(len(chunk), g.n_vertices, 6))
            finally:
                out.release()
        finally:
            fbo.release()
            if previous is not None and type(previous.mglo).__name__ != "InvalidObject":
                previous.use()
        data = np.concatenate(chunks).astype(np.float64) if chunks else np.zeros((0, g.n_vertices, 6))
        nrm = data[..., 3:]
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=-1, keepdims=True), 1e-30)
        return data[..., :3], nrm

    def release(self) -> None:
        for _, g in self._meshes.values():
            g.release()
        self._meshes.clear()
        for p in (*self._programs.values(), *self._capture.values()):
            p.release()
        self._programs.clear()
        self._capture.clear()
        if self.palette is not None:
            self.palette.release()
            self.palette = None
        self._white.release()
