"""GLSL 3.30 core sources of the renderer's programs (strings only; no OpenGL import here)."""

from __future__ import annotations

HEADER = "#version 330 core\n"

# Full-screen vertical gradient (one triangle, no vertex buffer).
BACKGROUND_VS = (
    HEADER
    + """
out vec2 v_uv;
uniform float y_sign;        // -1 draws upside down (top row first in memory, for read-back)
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    v_uv = p;
    gl_Position = vec4(p.x * 2.0 - 1.0, (p.y * 2.0 - 1.0) * y_sign, 0.9999, 1.0);
}
"""
)
BACKGROUND_FS = (
    HEADER
    + """
in vec2 v_uv;
uniform vec3 top;
uniform vec3 bottom;
out vec4 color;
void main() {
    float t = smoothstep(0.0, 1.0, v_uv.y);
    vec3 c = mix(bottom, top, t);
    vec2 d = v_uv - 0.5;
    c *= 1.0 - 0.35 * dot(d, d);              // soft vignette
    color = vec4(c, 1.0);
}
"""
)

# Instanced lit meshes: bones, joints, axes, traced paths.  Per instance: model matrix and colour.
LIT_VS = (
    HEADER
    + """
in vec3 in_pos;
in vec3 in_normal;
in mat4 in_model;
in vec4 in_color;
uniform mat4 view_proj;
uniform float in_front;     // 1: squeeze depth into the nearest 0.2 % (bones drawn over the meshes, x-ray)
out vec3 v_world;
out vec3 v_normal;
out vec4 v_color;
void main() {
    vec4 w = in_model * vec4(in_pos, 1.0);
    v_world = w.xyz;
    // every instance matrix has orthogonal columns, so its inverse transpose scales each column by 1/|c|^2
    mat3 m = mat3(in_model);
    v_normal = mat3(m[0] / dot(m[0], m[0]), m[1] / dot(m[1], m[1]), m[2] / dot(m[2], m[2])) * in_normal;
    v_color = in_color;
    gl_Position = view_proj * w;
    if (in_front > 0.5) gl_Position.z = (gl_Position.z / gl_Position.w * 0.002 - 0.998) * gl_Position.w;
}
"""
)
LIT_FS = (
    HEADER
    + """
in vec3 v_world;
in vec3 v_normal;
in vec4 v_color;
uniform vec3 eye;
uniform vec3 light_dir;     // towards the light
uniform float emissive;     // 0 = lit, 1 = flat colour
out vec4 color;
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 v = normalize(eye - v_world);
    vec3 l = normalize(light_dir);
    float diff = max(dot(n, l), 0.0);
    float hemi = 0.5 + 0.5 * n.y;
    vec3 ambient = mix(vec3(0.16, 0.15, 0.15), vec3(0.42, 0.46, 0.52), hemi);
    vec3 h = normalize(l + v);
    float spec = pow(max(dot(n, h), 0.0), 48.0) * 0.35;
    float rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * 0.35;
    vec3 base = v_color.rgb;
    vec3 lit = base * (ambient + 0.95 * diff) + vec3(spec) + rim * vec3(0.75, 0.82, 1.0);
    color = vec4(mix(lit, base, emissive), v_color.a);
}
"""
)

# Soft contact shadows: each bone (a segment; joints are zero-length segments) splats a blurred
# footprint into a top-down texture with MAX blending.
SHADOW_VS = (
    HEADER
    + """
in vec2 in_corner;          // (-1..1, -1..1) quad corner
in vec3 in_a;
in vec3 in_b;
in float in_radius;
uniform vec2 center;        // ground centre (x, z)
uniform float half_size;    // ground half extent
uniform float ground_y;
uniform float height_scale;
out vec2 v_xz;
flat out vec3 v_a;
flat out vec3 v_b;
flat out float v_r;
void main() {
    float h = max(min(in_a.y, in_b.y) - ground_y, 0.0);
    float soft = in_radius * 2.0 + 0.6 * h;
    vec2 lo = min(in_a.xz, in_b.xz) - soft;
    vec2 hi = max(in_a.xz, in_b.xz) + soft;
    vec2 xz = mix(lo, hi, in_corner * 0.5 + 0.5);
    v_xz = xz; v_a = in_a; v_b = in_b; v_r = in_radius;
    gl_Position = vec4((xz - center) / half_size, 0.0, 1.0);
}
"""
)
SHADOW_FS = (
    HEADER
    + """
in vec2 v_xz;
flat in vec3 v_a;
flat in vec3 v_b;
flat in float v_r;
uniform float ground_y;
uniform float height_scale;
out vec4 color;
void main() {
    vec2 ab = v_b.xz - v_a.xz;
    float t = clamp(dot(v_xz - v_a.xz, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0);
    float d = length(v_xz - (v_a.xz + t * ab));
    float h = max(mix(v_a.y, v_b.y, t) - ground_y, 0.0);
    float soft = v_r * 2.0 + 0.6 * h;
    float k = 1.0 - smoothstep(0.0, soft, d);
    k *= exp(-h / height_scale);
    color = vec4(k, k, k, k);
}
"""
)

# The ground: a grid drawn procedurally, darkened by the shadow texture, fading into the background.
GROUND_VS = (
    HEADER
    + """
in vec2 in_corner;
uniform vec2 center;
uniform float half_size;
uniform float ground_y;
uniform mat4 view_proj;
out vec2 v_xz;
void main() {
    v_xz = center + in_corner * half_size;
    gl_Position = view_proj * vec4(v_xz.x, ground_y, v_xz.y, 1.0);
}
"""
)
GROUND_FS = (
    HEADER
    + """
in vec2 v_xz;
uniform vec2 center;
uniform float half_size;
uniform float spacing;
uniform float show_grid;
uniform vec3 floor_color;
uniform vec3 line_color;
out vec4 color;
float grid(vec2 p, float s, float w) {
    vec2 g = abs(fract(p / s - 0.5) - 0.5) / fwidth(p / s);
    return 1.0 - clamp(min(g.x, g.y) / w, 0.0, 1.0);
}
void main() {
    float r = length(v_xz - center) / half_size;
    float fade = 1.0 - smoothstep(0.45, 1.0, r);
    vec3 c = floor_color;
    if (show_grid > 0.5) {
        float minor = grid(v_xz, spacing, 1.0) * 0.3;
        float major = grid(v_xz, spacing * 5.0, 1.2) * 0.7;
        c = mix(c, line_color, max(minor, major) * (0.35 + 0.65 * fade));
    }
    color = vec4(c, fade);
}
"""
)

# Contact shadows over the (cached) ground: ground rectangles (x0, z0, x1, z1) around each figure's footprint
# sample the top-down shadow texture and darken what is below (blend ZERO, ONE_MINUS_SRC_ALPHA).
SHADOW_GROUND_VS = (
    HEADER
    + """
in vec2 in_corner;          // (-1..1, -1..1)
in vec4 in_rect;
uniform float ground_y;
uniform mat4 view_proj;
out vec2 v_xz;
void main() {
    v_xz = mix(in_rect.xy, in_rect.zw, in_corner * 0.5 + 0.5);
    gl_Position = view_proj * vec4(v_xz.x, ground_y, v_xz.y, 1.0);
}
"""
)
SHADOW_GROUND_FS = (
    HEADER
    + """
in vec2 v_xz;
uniform vec2 center;
uniform float half_size;
uniform sampler2D shadow;
out vec4 color;
void main() {
    float r = length(v_xz - center) / half_size;
    float fade = 1.0 - smoothstep(0.45, 1.0, r);
    vec2 uv = (v_xz - center) / half_size * 0.5 + 0.5;
    float s = texture(shadow, uv).r;
    color = vec4(0.0, 0.0, 0.0, 0.75 * s * fade);
}
"""
)

# Multisampled figures composited over the single-sampled picture: the average of the samples
# (premultiplied: empty samples are transparent black), blended ONE, ONE_MINUS_SRC_ALPHA.
COMPOSITE_FS = (
    HEADER
    + """
uniform sampler2DMS figure;
uniform int samples;
out vec4 color;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 s = vec4(0.0);
    for (int i = 0; i < samples; ++i) s += texelFetch(figure, p, i);
    color = s / float(samples);
}
"""
)

# Text: glyph quads from an atlas.  Anchors in world space (names) or pixels (HUD).
TEXT_VS = (
    HEADER
    + """
in vec2 in_corner;          // (0..1, 0..1)
in vec3 in_anchor;          // world position, or pixel position when screen_space
in vec4 in_rect;            // pixel offset (x, y) and size (w, h) of the glyph, y down
in vec4 in_uv;              // atlas u0, v0, u1, v1
in vec4 in_color;
uniform mat4 view_proj;
uniform vec2 viewport;
uniform float screen_space;
uniform float y_sign;
out vec2 v_uv;
out vec4 v_color;
void main() {
    vec2 ndc;
    float depth = 0.0;
    if (screen_space > 0.5) {
        ndc = vec2(in_anchor.x / viewport.x * 2.0 - 1.0, (1.0 - in_anchor.y / viewport.y * 2.0) * y_sign);
    } else {                                 // view_proj already draws upside down when y_sign < 0
        vec4 c = view_proj * vec4(in_anchor, 1.0);
        ndc = c.xy / c.w;
        if (c.w <= 0.0) ndc = vec2(10.0);   // behind the eye: off screen
    }
    vec2 px = in_rect.xy + in_corner * in_rect.zw;
    ndc += vec2(px.x, -px.y * y_sign) * 2.0 / viewport;
    v_uv = mix(in_uv.xy, in_uv.zw, in_corner);
    v_color = in_color;
    gl_Position = vec4(ndc, depth, 1.0);
}
"""
)
TEXT_FS = (
    HEADER
    + """
in vec2 v_uv;
in vec4 v_color;
uniform sampler2D atlas;
out vec4 color;
void main() {
    vec2 t = texture(atlas, v_uv).rg;        // r: fill coverage, g: fill + outline coverage
    float a = t.g;
    if (a <= 0.003) discard;
    vec3 c = mix(vec3(0.05, 0.06, 0.08), v_color.rgb, clamp(t.r / max(a, 1e-3), 0.0, 1.0));
    color = vec4(c, a * v_color.a);
}
"""
)

# Flat rectangles in pixels (timeline bar, HUD panel).
RECT_VS = (
    HEADER
    + """
in vec2 in_corner;
in vec4 in_rect;            // x, y, w, h in pixels, y down
in vec4 in_color;
uniform vec2 viewport;
uniform float y_sign;
out vec4 v_color;
void main() {
    vec2 p = in_rect.xy + in_corner * in_rect.zw;
    v_color = in_color;
    gl_Position = vec4(p.x / viewport.x * 2.0 - 1.0, (1.0 - p.y / viewport.y * 2.0) * y_sign, 0.0, 1.0);
}
"""
)
RECT_FS = (
    HEADER
    + """
in vec4 v_color;
out vec4 color;
void main() { color = v_color; }
"""
)
