"""GPU skinning, the numpy half: influence sets, joint palettes and the vertex shader that blends them.

The renderer skins on the GPU.  Per frame the CPU computes each mesh's joint palette — the skin matrices
Sⱼ = Mⱼ·Bⱼ (world matrix of joint j times its inverse bind matrix) and their dual quaternions — and
uploads it into one RGBA32F texture, :data:`TEXELS_PER_JOINT` texels a joint (three rows of Sⱼ, then the
real and the dual part of its dual quaternion, both (w, x, y, z)).  The vertex shader
(:func:`skinned_vertex_shader`) reads the palette with ``texelFetch`` (a texture has no uniform-block size
limit, so any number of joints works) and blends:

- **LBS** (glTF): v' = (Σᵢ wᵢ Sᵢ) v; normals by the blended 3×3, renormalised (as ``mesh.deform`` and three.js).
- **DQS** (Kavan et al. 2008): b = Σᵢ sᵢ wᵢ q̂ᵢ with sᵢ = sign(q₀·qᵢ) against the largest-weight influence
  (the pivot of the CPU ``mesh.deform``), b/‖b₀‖, then v' = rotate(b₀, v̂) + translation(b).  Where inverse
  bind matrices are not rigid, v̂ is the bind vertex after their residual (two-phase DQS, as the CPU does:
  ``SkinnedMesh`` splits each Bⱼ by polar decomposition); otherwise v̂ = v.

Influences: any number K per vertex.  :func:`influence_sets` sorts each vertex's influences by weight
(largest first, ties in stored order, so influence 0 is the CPU's pivot), drops the columns that are zero
on every vertex, renormalises the weights to sum 1 and gives a vertex whose weights are all zero weight 1
on its first joint (three.js does the same), then pads to whole sets of 4 — one ``ivec4`` + ``vec4``
attribute pair per set (a body of ≤ 4 influences uses 1 set, 8 influences 2).

The shader is instanced: ``gl_InstanceID`` picks the instance's rows of the uniform array ``instances``
(:func:`instance_rows`: placement, colour, first palette texel of its pose), so N characters of one mesh, each
in its own pose, are one draw call.  A pose several characters share is skinned once by transform feedback of
the same shader and its vertices are drawn instanced by :data:`SKINNED_DRAW_VS` (a model matrix and a colour
per character).  numpy only here; the GL objects live in :mod:`quatrig.render.skinned`.
"""

from __future__ import annotations

import numpy as np

from ..errors import RenderError

__all__ = [
    "TEXELS_PER_JOINT", "PALETTE_WIDTH", "MAX_SETS", "INSTANCE_VEC4", "MAX_INSTANCES", "instance_rows",
    "influence_sets", "mesh_skin_matrices",
    "mesh_skin_dualquats", "matrices_to_dualquats", "palette_texels", "lbs_points", "body_of",
    "skinned_vertex_shader", "SKINNED_DRAW_VS", "SKINNED_FS", "skinned_fragment_shader",
]  # fmt: skip

#: Texels of the palette texture per joint: 3 rows of the skin matrix, the dual quaternion's real and dual part.
TEXELS_PER_JOINT = 5
#: Width of the palette texture in texels (texel i is at (i mod width, i div width)).
PALETTE_WIDTH = 1024
#: vec4s of per-instance data the skinning shader reads at ``instances[gl_InstanceID * INSTANCE_VEC4]``: rows 0–2
#: of the placement (model) matrix, the linear base colour, then (first palette texel of the pose, 0, 0, 0).
INSTANCE_VEC4 = 5
#: Instances one draw call skins (a uniform array of MAX_INSTANCES × INSTANCE_VEC4 vec4s: 240 of the 256 a
#: GL 3.3 vertex shader is guaranteed); more characters of one mesh are drawn in several calls of this many.
MAX_INSTANCES = 48
#: Most influence sets (of 4) one vertex may use: 3 attributes (position, normal, UV) + 2 per set ≤ 16.
MAX_SETS = 6
_SHIFT = PALETTE_WIDTH.bit_length() - 1  # i >> _SHIFT == i // PALETTE_WIDTH


def influence_sets(joints, weights, max_sets: int = MAX_SETS) -> tuple[np.ndarray, np.ndarray]:
    """Influences ready for the vertex shader: (V, 4n) int32 joints and (V, 4n) float32 weights.

    Parameters
    ----------
    joints : (V, K) array_like of int
        Skeleton joint of each influence.
    weights : (V, K) array_like of float
        Their weights (≥ 0; normalised here: Σ = 1, all-zero rows → weight 1 on the first joint).
    max_sets : int
        At most this many sets of 4; a vertex with more non-zero influences keeps its largest ones
        (renormalised) and a RenderError is *not* raised — the CPU result then differs where that happens.

    Returns
    -------
    joints : (V, 4n) int32, weights : (V, 4n) float32
        Sorted by weight, largest first (stable: equal weights keep their stored order), zero-padded.

    Examples
    --------
    >>> j, w = influence_sets([[3, 5, 0, 0, 7, 0, 0, 0]], [[0.25, 0.5, 0, 0, 0.25, 0, 0, 0]])
    >>> j.tolist(), w.tolist()
    ([[5, 3, 7, 0]], [[0.5, 0.25, 0.25, 0.0]])
    >>> influence_sets([[2, 4, 0, 0]], [[0, 0, 0, 0]])[1].tolist()        # all zero: the first joint
    [[1.0, 0.0, 0.0, 0.0]]
    """
    j = np.asarray(joints, dtype=np.int64)
    w = np.asarray(weights, dtype=np.float64)
    if j.ndim != 2 or j.shape != w.shape:
        raise RenderError(f"expected joints and weights of the same shape (V, K), got {j.shape} and {w.shape}")
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    total = w.sum(axis=1, keepdims=True)
    zero = total[:, 0] <= 0
    if np.any(zero):
        w[zero, 0] = 1.0
        total[zero] = 1.0
    order = np.argsort(-w, axis=1, kind="stable")
    j = np.take_along_axis(j, order, 1)
    w = np.take_along_axis(w, order, 1) / total
    used = int(np.max(np.count_nonzero(w, axis=1))) if len(w) else 1
    k = min(max(used, 1), 4 * max_sets)
    j, w = j[:, :k], w[:, :k]
    if used > k:
        w = w / w.sum(axis=1, keepdims=True)
    pad = (-k) % 4
    j = np.where(w > 0, j, 0)
    if pad:
        j = np.concatenate([j, np.zeros((len(j), pad), np.int64)], axis=1)
        w = np.concatenate([w, np.zeros((len(w), pad))], axis=1)
    return np.ascontiguousarray(j, dtype=np.int32), np.ascontiguousarray(w, dtype=np.float32)


def _world_matrices(rotations: np.ndarray, positions: np.ndarray) -> np.ndarray:
    from ..quat import to_matrix

    m = np.zeros(rotations.shape[:-1] + (4, 4))
    m[..., :3, :3] = to_matrix(rotations)
    m[..., :3, 3] = positions
    m[..., 3, 3] = 1.0
    return m


def mesh_skin_matrices(mesh, world_pose) -> np.ndarray:
    """(..., J, 4, 4) skin matrices Sⱼ = Mⱼ·Bⱼ of ``mesh`` in ``world_pose`` (rotations, positions).

    Uses ``mesh.skin_matrices`` when the mesh has it (the CPU deform's own), else ``mesh.inverse_bind``.
    """
    if hasattr(mesh, "skin_matrices"):
        return np.asarray(mesh.skin_matrices(world_pose), dtype=np.float64)
    return _world_matrices(np.asarray(world_pose.rotations), np.asarray(world_pose.positions)) @ mesh.inverse_bind


def matrices_to_dualquats(matrices) -> np.ndarray:
    """(..., 8) unit dual quaternions (real w, x, y, z, then dual) of the rigid part of (..., 4, 4) matrices.

    The rotation is the nearest one to the 3×3 block (scale dropped), the translation the last column:
    q̂ = r + ε ½ (0, t) r.

    Examples
    --------
    >>> m = np.eye(4); m[:3, 3] = [2, 0, 0]
    >>> matrices_to_dualquats(m).round(6).tolist()
    [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
    """
    from ..quat import from_matrix, mul

    m = np.asarray(matrices, dtype=np.float64)
    r = from_matrix(m[..., :3, :3], orthogonalize=True)
    t = np.concatenate([np.zeros(m.shape[:-2] + (1,)), m[..., :3, 3]], axis=-1)
    return np.concatenate([r, 0.5 * mul(t, r)], axis=-1)


def mesh_skin_dualquats(mesh, world_pose, matrices=None) -> np.ndarray:
    """(..., J, 8) skin dual quaternions of ``mesh`` (``mesh.skin_dualquats`` when it has it)."""
    if hasattr(mesh, "skin_dualquats"):
        return np.asarray(mesh.skin_dualquats(world_pose), dtype=np.float64)
    return matrices_to_dualquats(mesh_skin_matrices(mesh, world_pose) if matrices is None else matrices)


def palette_texels(matrices, dualquats) -> np.ndarray:
    """(..., J, 5, 4) float32 palette rows: rows 0–2 of each skin matrix (..., J, 4, 4), then the dual
    quaternion (..., J, 8) — real part, dual part.

    Examples
    --------
    >>> palette_texels(np.eye(4)[None], np.array([[1.0, 0, 0, 0, 0, 0, 0, 0]])).shape
    (1, 5, 4)
    """
    m = np.asarray(matrices, dtype=np.float64)
    d = np.asarray(dualquats, dtype=np.float64)
    out = np.empty(m.shape[:-2] + (TEXELS_PER_JOINT, 4), dtype=np.float32)
    out[..., :3, :] = m[..., :3, :]
    out[..., 3, :] = d[..., :4]
    out[..., 4, :] = d[..., 4:]
    return out


def instance_rows(models, colours, bases) -> np.ndarray:
    """(N, INSTANCE_VEC4, 4) float32 per-instance data of the skinning shader: rows 0–2 of each placement
    (N, 4, 4) (an affine matrix: its last row is not read), the linear RGBA colour (N, 4), and the first
    palette texel of the instance's pose (N,).

    Examples
    --------
    >>> instance_rows(np.eye(4)[None], [[1.0, 0.5, 0.25, 1.0]], [40])[0].tolist()[3:]
    [[1.0, 0.5, 0.25, 1.0], [40.0, 0.0, 0.0, 0.0]]
    """
    m = np.asarray(models, dtype=np.float64).reshape(-1, 4, 4)
    out = np.zeros((len(m), INSTANCE_VEC4, 4), dtype=np.float32)
    out[:, :3] = m[:, :3]
    out[:, 3] = np.asarray(colours, dtype=np.float64).reshape(len(m), 4)
    out[:, 4, 0] = np.asarray(bases, dtype=np.float64).reshape(len(m))
    return out


def lbs_points(matrices: np.ndarray, positions: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(..., P, 3) linear-blend-skinned ``positions`` (P, 3) with influences (P, K) under (..., J, 4, 4) matrices.

    numpy, for the few points the camera frames a skinned figure by (not the drawn vertices).
    """
    m = matrices[..., joints, :3, :]  # (..., P, K, 3, 4)
    blended = np.einsum("pk,...pkij->...pij", weights, m)
    return np.einsum("...pij,pj->...pi", blended[..., :3], positions) + blended[..., 3]


def body_of(skeleton, clip=None):
    """The generated body of ``skeleton`` (:func:`quatrig.mesh.body_for`), bound in the rest pose — or, when
    the rest pose is no biped's stance and ``clip``'s first frame is, in that frame (Bandai-Namco's rigs)."""
    from ..mesh import body_for

    return body_for(skeleton, clip=clip)


def skinned_vertex_shader(n_sets: int) -> str:
    """GLSL 3.30 vertex shader skinning with ``n_sets`` influence sets of 4 (LBS or DQS by ``skin_dqs``),
    instanced: instance ``gl_InstanceID`` reads its pose's palette and its placement from ``instances``
    (:func:`instance_rows`), so one draw call skins and draws up to :data:`MAX_INSTANCES` characters of a mesh,
    each in its own pose.

    Outputs ``v_world`` and ``v_normal`` (world space, after the placement) — the varyings a
    transform-feedback capture of the same shader reads back — ``v_uv`` and the flat colour ``v_color``.
    """
    if not 1 <= n_sets <= MAX_SETS:
        raise RenderError(f"expected 1 to {MAX_SETS} influence sets, got {n_sets}")
    ins = "".join(f"in ivec4 in_joints{s};\nin vec4 in_weights{s};\n" for s in range(n_sets))
    js = ", ".join(f"in_joints{s}" for s in range(n_sets))
    ws = ", ".join(f"in_weights{s}" for s in range(n_sets))
    return f"""#version 330 core
#define N_SETS {n_sets}
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
{ins}
uniform sampler2D palette;   // RGBA32F, {TEXELS_PER_JOINT} texels per joint: S rows 0-2, dq real, dq dual (w,x,y,z)
uniform int skin_dqs;        // 0: linear blend skinning, 1: dual-quaternion skinning
// per instance (gl_InstanceID), {INSTANCE_VEC4} vec4: the placement's rows 0-2 (affine: offset, uniform scale),
// the linear base colour, then (first palette texel of the instance's pose, 0, 0, 0)
uniform vec4 instances[{MAX_INSTANCES * INSTANCE_VEC4}];
uniform mat4 view_proj;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
flat out vec4 v_color;

vec4 texel(int i) {{ return texelFetch(palette, ivec2(i & {PALETTE_WIDTH - 1}, i >> {_SHIFT}), 0); }}

// rotate v by the unit quaternion q = (w, x, y, z) stored as (q.x, q.yzw)
vec3 qrot(vec4 q, vec3 v) {{ return v + 2.0 * cross(q.yzw, cross(q.yzw, v) + q.x * v); }}

void main() {{
    int h = gl_InstanceID * {INSTANCE_VEC4};
    int palette_base = int(instances[h + 4].x + 0.5);
    ivec4 J[N_SETS] = ivec4[N_SETS]({js});
    vec4 W[N_SETS] = vec4[N_SETS]({ws});
    vec3 p;
    vec3 n;
    if (skin_dqs == 1) {{
        vec4 pivot = texel(palette_base + J[0].x * {TEXELS_PER_JOINT} + 3);
        vec4 br = vec4(0.0);
        vec4 bd = vec4(0.0);
        for (int s = 0; s < N_SETS; ++s) {{
            for (int k = 0; k < 4; ++k) {{
                float w = W[s][k];
                int b = palette_base + J[s][k] * {TEXELS_PER_JOINT};
                vec4 r = texel(b + 3);
                if (dot(r, pivot) < 0.0) w = -w;    // antipodality: same hemisphere as the pivot
                br += w * r;
                bd += w * texel(b + 4);
            }}
        }}
        float len = length(br);
        br /= len;
        bd /= len;
        // translation 2 (w_r d_v - w_d r_v + r_v x d_v)
        p = qrot(br, in_pos) + 2.0 * (br.x * bd.yzw - bd.x * br.yzw + cross(br.yzw, bd.yzw));
        n = qrot(br, in_normal);
    }} else {{
        vec4 m0 = vec4(0.0);
        vec4 m1 = vec4(0.0);
        vec4 m2 = vec4(0.0);
        for (int s = 0; s < N_SETS; ++s) {{
            for (int k = 0; k < 4; ++k) {{
                float w = W[s][k];
                int b = palette_base + J[s][k] * {TEXELS_PER_JOINT};
                m0 += w * texel(b);
                m1 += w * texel(b + 1);
                m2 += w * texel(b + 2);
            }}
        }}
        vec4 v = vec4(in_pos, 1.0);
        p = vec3(dot(m0, v), dot(m1, v), dot(m2, v));
        vec3 c0 = vec3(m0.x, m1.x, m2.x);
        vec3 c1 = vec3(m0.y, m1.y, m2.y);
        vec3 c2 = vec3(m0.z, m1.z, m2.z);
        n = mat3(c0, c1, c2) * in_normal;   // the blended linear part, as the CPU deform and three.js
    }}
    vec4 p4 = vec4(p, 1.0);
    v_world = vec3(dot(instances[h], p4), dot(instances[h + 1], p4), dot(instances[h + 2], p4));
    v_normal = vec3(dot(instances[h].xyz, n), dot(instances[h + 1].xyz, n), dot(instances[h + 2].xyz, n));
    v_uv = in_uv;
    v_color = instances[h + 3];
    gl_Position = view_proj * vec4(v_world, 1.0);
}}
"""


def skinned_fragment_shader(mask: bool) -> str:
    """:data:`SKINNED_FS`, with the alpha-cutoff ``discard`` only when ``mask`` (glTF alphaMode MASK)."""
    head = "#version 330 core\n"
    return SKINNED_FS.replace(head, head + "#define ALPHA_MASK\n", 1) if mask else SKINNED_FS


# Drawing skinned vertices (already skinned by transform feedback), instanced: per character a model matrix
# (placement: offset and uniform scale) and a colour (the base colour factor, linear).
SKINNED_DRAW_VS = """#version 330 core
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in mat4 in_model;
in vec4 in_color;
uniform mat4 view_proj;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
flat out vec4 v_color;
void main() {
    vec4 w = in_model * vec4(in_pos, 1.0);
    v_world = w.xyz;
    v_normal = mat3(in_model) * in_normal;
    v_uv = in_uv;
    v_color = in_color;
    gl_Position = view_proj * w;
}
"""

# Lit, textured skinned meshes.  Colours are linear: the base colour texture is an sRGB texture (decoded by
# the sampler), times the linear base colour factor; lit in linear light, written out sRGB-encoded.
SKINNED_FS = """#version 330 core
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in vec4 v_color;         // base colour factor, linear RGBA
uniform vec3 eye;
uniform vec3 light_dir;
uniform int has_texture;     // 0 none, 1 sRGB texture, 2 sRGB values in a plain texture
uniform sampler2D base_texture;
uniform int alpha_mode;       // 0 OPAQUE, 1 MASK (compiled with ALPHA_MASK), 2 BLEND
uniform float alpha_cutoff;
uniform float opacity;        // < 1 draws the mesh see-through (x-ray)
out vec4 color;

// sRGB encode and decode without pow(): a software renderer evaluates each pow() as a log2 and an exp2
// polynomial per channel and fragment, which was about a third of the fragment shader's time on llvmpipe.
// c^(1/2.4) and x^0.4 are fitted (minimax, in relative error for the decode) on square roots, which are one
// instruction: encode within 2e-4 (0.05 of an 8-bit step), decode within 1.8e-5 relative (0.002 of a step).
vec3 to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    vec3 s1 = sqrt(c), s2 = sqrt(s1), s3 = sqrt(s2);
    vec3 hi = 0.55449568 * s1 + 0.90003026 * s2 - 0.48876884 * s3 + 0.03444343;   // 1.055 c^(1/2.4) - 0.055
    return mix(c * 12.92, hi, step(0.0031308, c));
}

vec3 from_srgb(vec3 t) {
    vec3 x = (t + 0.055) / 1.055;
    vec3 s1 = sqrt(x), s2 = sqrt(s1), s3 = sqrt(s2);
    vec3 hi = x * x * (0.39610961 * s1 + 1.17417042 * s2 - 0.73098245 * s3 + 0.16072026);   // x^2.4
    return mix(t / 12.92, hi, step(0.04045, t));
}

void main() {
    vec4 base = v_color;
    if (has_texture == 1) base *= texture(base_texture, v_uv);     // an sRGB texture: decoded by the sampler
    if (has_texture == 2) {                                        // plain RGBA8 holding sRGB: decode here
        vec4 t = texture(base_texture, v_uv);
        base *= vec4(from_srgb(t.rgb), t.a);
    }
#ifdef ALPHA_MASK
    if (base.a < alpha_cutoff) discard;   // only in the MASK variant: a discard anywhere disables early depth tests
#endif
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 v = normalize(eye - v_world);
    vec3 l = light_dir;                   // unit length: normalised once on the CPU
    float diff = max(dot(n, l), 0.0);
    float hemi = 0.5 + 0.5 * n.y;
    // the bones' ambient and rim colours, linearised once (pow per fragment costs on a software renderer)
    vec3 ambient = mix(vec3(0.0222, 0.0194, 0.0194), vec3(0.147, 0.181, 0.233), hemi);
    vec3 h = normalize(l + v);
    float c1 = max(dot(n, h), 0.0), c2 = c1 * c1, c4 = c2 * c2, c8 = c4 * c4, c16 = c8 * c8;
    float spec = c16 * c16 * c16 * 0.12;  // (n·h)^48 by squaring
    float r1 = 1.0 - max(dot(n, v), 0.0);
    float rim = r1 * r1 * r1 * 0.12;
    vec3 lit = base.rgb * (ambient + 0.85 * diff) + vec3(spec) + rim * vec3(0.522, 0.638, 1.0);
    float a = alpha_mode == 2 ? base.a : 1.0;
    color = vec4(to_srgb(lit), a * opacity);
}
"""
