"""Skinned meshes in pictures: sRGB textures, alpha modes, bones over the mesh, LBS vs DQS, the twist demo."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig.anim import FrameClip
from quatrig.mesh import Material, SkinnedMesh
from quatrig.render.offscreen import OffscreenRenderer
from quatrig.render.scene import Character, Scene
from quatrig.skeleton import Skeleton
from support import corpus_files

pytestmark = pytest.mark.gl

W, H = 160, 120


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    r = OffscreenRenderer((W, H), samples=0, ctx=gl_ctx)
    yield r
    r.release()


def _srgb_to_linear(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _card(material: Material, uvs=True):
    """A 1 x 1 square facing +Z at height 1, bound to the one joint of a still clip."""
    sk = Skeleton(["root"], [-1], [[0.0, 0.0, 0.0]])
    pos = np.array([[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, 1.5, 0.0], [-0.5, 1.5, 0.0]])
    mesh = SkinnedMesh(pos, [[0, 0, 1]] * 4, [[0, 1, 2], [0, 2, 3]], [[0]] * 4, [[1.0]] * 4,
                       inverse_bind=np.eye(4)[None], uvs=[[0, 1], [1, 1], [1, 0], [0, 0]] if uvs else None,
                       material=material)  # fmt: skip
    clip = FrameClip(sk, sk.rest_pose((2,)).rotations, fps=1)
    scene = Scene([Character(clip, meshes=[mesh])], show_grid=False, show_shadows=False)
    return scene


def _shot(renderer, scene):
    from quatrig.render.camera import Camera

    cam = Camera(yaw=0.0, pitch=0.0, target=np.array([0.0, 1.0, 0.0]), distance=3.0)
    return renderer.render(scene, 0.0, cam).astype(int)


def _texture(rgba) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.array(rgba, np.uint8), (8, 8, 4)))


def test_base_colour_texture_is_decoded_from_srgb(renderer):
    srgb = np.array([128, 64, 200])
    textured = _shot(renderer, _card(Material(texture=_texture([*srgb, 255]))))
    factor = _shot(renderer, _card(Material(base_color=(*_srgb_to_linear(srgb / 255), 1.0))))
    naive = _shot(renderer, _card(Material(base_color=(*(srgb / 255), 1.0))))
    c = textured[H // 2, W // 2]
    assert np.abs(c - factor[H // 2, W // 2]).max() <= 2  # texel decoded to linear, like the linear factor
    assert np.abs(c - naive[H // 2, W // 2]).max() >= 20  # not taken as linear values
    # texture x factor
    half = _shot(renderer, _card(Material(base_color=(0.5, 0.5, 0.5, 1.0), texture=_texture([*srgb, 255]))))
    assert np.all(half[H // 2, W // 2] < c)


def test_alpha_mask_blend_and_double_sided(renderer):
    empty = _shot(renderer, Scene([], show_grid=False, show_shadows=False))
    tex = _texture([230, 40, 40, 255]).copy()
    tex[:, :4, 3] = 0  # left half transparent
    masked = _shot(renderer, _card(Material(texture=tex, alpha_mode="MASK", alpha_cutoff=0.5)))
    left, right = (H // 2, W // 2 - 12), (H // 2, W // 2 + 12)
    assert np.abs(masked[left] - empty[left]).max() <= 2
    assert masked[right][0] > 1.5 * masked[right][1]
    opaque = _shot(renderer, _card(Material(texture=tex, alpha_mode="OPAQUE")))
    assert opaque[left][0] > 1.5 * opaque[left][1]  # OPAQUE ignores alpha
    blended = _shot(renderer, _card(Material(base_color=(0.9, 0.1, 0.1, 0.5), alpha_mode="BLEND")))
    full = _shot(renderer, _card(Material(base_color=(0.9, 0.1, 0.1, 1.0))))
    b, f, e = blended[right], full[right], empty[right]
    assert np.all(np.minimum(f, e) - 3 <= b) and np.all(b <= np.maximum(f, e) + 3) and abs(b[0] - f[0]) > 10
    # seen from behind: culled unless double sided
    from quatrig.render.camera import Camera

    back = Camera(yaw=np.pi, pitch=0.0, target=np.array([0.0, 1.0, 0.0]), distance=3.0)
    single = renderer.render(_card(Material(base_color=(0.9, 0.1, 0.1, 1.0))), 0.0, back).astype(int)
    double = renderer.render(_card(Material(base_color=(0.9, 0.1, 0.1, 1.0), double_sided=True)), 0.0, back)
    assert np.abs(single[H // 2, W // 2] - empty[H // 2, W // 2]).max() <= 2
    assert double.astype(int)[H // 2, W // 2][0] > 1.5 * double.astype(int)[H // 2, W // 2][1]


def _wave_body_scene(**kw):
    from quatrig.anim.demos import wave

    return Scene([Character(wave(fps=10), body=True)], show_shadows=False, show_grid=False, **kw)


def test_body_bones_and_skinning_switches_change_the_picture(renderer):
    scene = _wave_body_scene()
    cam = scene.camera_for(W / H, times=[3.0])
    body = renderer.render(scene, 3.0, cam).astype(int)
    scene.show_bones = True
    bones_over = renderer.render(scene, 3.0, cam).astype(int)
    scene.show_bones, scene.show_meshes = False, False
    bones_only = renderer.render(scene, 3.0, cam).astype(int)
    scene.show_meshes, scene.skin = True, "lbs"
    lbs = renderer.render(scene, 3.0, cam).astype(int)
    assert np.mean(np.any(body != bones_over, -1)) > 0.002
    assert np.mean(np.any(body != bones_only, -1)) > 0.005
    assert np.any(body != lbs)  # the wave bends elbows: LBS and DQS differ a little
    # framing: the mesh is inside the picture (framed by its sample vertices, not only the joints)
    figure = np.any(np.abs(body - renderer.render(Scene([], show_grid=False, show_shadows=False), 3.0, cam)) > 8, -1)
    assert not figure[0].any() and not figure[-1].any() and not figure[:, 0].any() and not figure[:, -1].any()


@pytest.mark.parametrize("name", ["CesiumMan.glb", "Fox.glb"])
def test_corpus_characters_are_drawn_as_meshes(renderer, name):
    files = [p for p in corpus_files("gltf") if p.name == name]
    if not files:
        pytest.skip(f"{name} is not in the corpus")
    clip = quatrig.load(files[0])
    scene = Scene([Character(clip, color="#ff1010")], show_grid=False, show_shadows=False)
    assert scene.has_meshes
    cam = scene.camera_for(W / H, times=[clip.start])
    empty = renderer.render(Scene([], show_grid=False, show_shadows=False), 0.0, cam).astype(int)
    mesh = np.any(np.abs(renderer.render(scene, clip.start, cam).astype(int) - empty) > 8, -1)
    scene.show_meshes = False
    bones = np.any(np.abs(renderer.render(scene, clip.start, cam).astype(int) - empty) > 8, -1)
    assert mesh.mean() > 1.5 * bones.mean() > 0  # a body, not a stick figure


def test_twist_demo_keeps_volume_with_dqs_and_not_with_lbs():
    from quatrig.render.twist import twist_demo

    d = twist_demo(fps=10)
    (tl, td), (bl, bd) = d.extremes()["twist"], d.extremes()["bend"]
    assert td >= 0.99 and tl < 0.9  # candy wrapper at 179 degrees of twist
    assert bd >= 0.99 and bl < 0.97  # elbow bent 135 degrees
    assert float(d.twist.max()) == pytest.approx(179.0) and float(d.bend.max()) == pytest.approx(135.0)
    # the demo's numpy skinning is the library's CPU deform
    from quatrig.render.twist import deform

    sk = d.clip_lbs.skeleton
    k = int(np.argmax(d.twist))
    wp = sk.fk(sk.rest_pose()._replace(rotations=d.clip_lbs.rotations[k]))
    for method in ("lbs", "dqs"):
        assert np.allclose(deform(d.mesh, wp, method), d.mesh.deform(wp, method=method), atol=1e-12)


def test_twist_scene_renders_side_by_side_with_volume_labels(renderer):
    from quatrig.render.twist import twist_scene

    scene, d = twist_scene()
    assert [c.skin for c in scene.characters] == ["lbs", "dqs"]
    t = float(d.times[np.argmax(d.twist)])
    labels = scene.frame(t).labels
    kept = d.kept_at(t)
    assert f"{100 * kept[0]:.1f} %" in labels[0].text and f"{100 * kept[1]:.1f} %" in labels[1].text
    img = renderer.render(scene, t, scene.camera_for(W / H)).astype(int)
    orange = (img[..., 0] > img[..., 2] + 40).mean()
    blue = (img[..., 2] > img[..., 0] + 40).mean()
    assert orange > 0.005 and blue > 0.005


@pytest.mark.parametrize("cull", [False, True], ids=["all triangles", "front triangles"])
@pytest.mark.parametrize("cpu", [False, True], ids=["skinned in the shader", "skinned by the CPU kernels"])
def test_characters_in_their_own_poses_match_the_transform_feedback_path(renderer, cpu, cull, monkeypatch):
    """Six bodies, each in its own pose: one instanced call skinning in the drawing shader (poses drawn once,
    on a GPU), or the CPU kernels' vertices drawn by one multi-draw (on a software renderer; all triangles or
    only those facing the camera), gives the picture of six transform-feedback passes drawn one by one."""
    from quatrig.anim.demos import wave
    from quatrig.render.skinned import SkinnedMeshDrawer

    clip = wave(fps=10)
    frames = clip.to_frames(10.0)
    clips = [FrameClip(frames.skeleton, np.roll(frames.rotations, 7 * k, axis=0), frames.translations, fps=10.0)
             for k in range(6)]  # fmt: skip
    body = Character(clip, body=True).meshes
    scene = Scene([Character(c, meshes=body, offset=(1.2 * k, 0.0, 0.0)) for k, c in enumerate(clips)],
                  show_grid=False, show_shadows=False)  # fmt: skip
    cam = scene.camera_for(W / H, times=[1.0])
    drawer = renderer.renderer.skinned  # in the renderer's context
    if cpu:
        _cpu_path(drawer, monkeypatch)
    kernel = []
    real = SkinnedMeshDrawer.cpu_skin
    monkeypatch.setattr(SkinnedMeshDrawer, "cpu_skin", lambda *a, **k: kernel.append(1) or real(*a, **k))
    monkeypatch.setattr(drawer, "cpu_skinning", cpu)
    monkeypatch.setattr(drawer, "cull_back_faces", cull)
    instanced = renderer.render(scene, 1.0, cam).astype(int)
    assert len(kernel) == cpu  # one kernel call for the six poses, or none
    monkeypatch.setattr(drawer, "cpu_skinning", False)
    monkeypatch.setattr(drawer, "share_min", 1)  # every pose skinned by transform feedback first
    passes = renderer.render(scene, 1.0, cam).astype(int)
    monkeypatch.setattr(drawer, "cpu_skinning", cpu)
    monkeypatch.setattr(drawer, "share_min", 2)
    assert len(kernel) == cpu
    shared = Scene([Character(clips[0], meshes=body, offset=(1.2 * k, 0.0, 0.0)) for k in range(6)],
                   show_grid=False, show_shadows=False)  # fmt: skip
    same_pose = renderer.render(shared, 1.0, cam).astype(int)
    differ = np.mean(np.any(np.abs(instanced - passes) > 24, -1))
    assert differ < 0.002, differ  # float rounding moves a few edge pixels, no more
    assert np.mean(np.any(np.abs(instanced - same_pose) > 24, -1)) > 20 * max(differ, 1e-4)  # the poses show


def test_one_mesh_skinned_both_ways_by_the_cpu_keeps_each_pose(renderer, monkeypatch):
    """Characters of one mesh in their own poses, some LBS and some DQS: the CPU path puts every pose in the
    mesh's one crowd buffer; the picture is the one the drawing shader gives."""
    from quatrig.anim.demos import wave

    clip = wave(fps=10)
    frames = clip.to_frames(10.0)
    body = Character(clip, body=True).meshes
    scene = Scene([Character(FrameClip(frames.skeleton, np.roll(frames.rotations, 5 * k, axis=0), frames.translations,
                                       fps=10.0), meshes=body, offset=(1.2 * k, 0.0, 0.0), skin=("lbs", "dqs")[k % 2])
                   for k in range(5)], show_grid=False, show_shadows=False)  # fmt: skip
    cam = scene.camera_for(W / H, times=[1.0])
    drawer = renderer.renderer.skinned
    _cpu_path(drawer, monkeypatch)
    monkeypatch.setattr(drawer, "cpu_skinning", True)
    cpu = renderer.render(scene, 1.0, cam).astype(int)
    monkeypatch.setattr(drawer, "cpu_skinning", False)
    shader = renderer.render(scene, 1.0, cam).astype(int)
    assert np.mean(np.any(np.abs(cpu - shader) > 24, -1)) < 0.002
    empty = renderer.render(Scene(show_grid=False, show_shadows=False), 1.0, cam)
    assert np.mean(np.any(np.abs(cpu - empty) > 24, -1)) > 0.05


def _cpu_path(drawer, monkeypatch=None) -> None:
    """Skip unless this context can draw the CPU-skinned path (OpenGL 4.3 multi-draw, numba); take it from one
    character on (``monkeypatch`` given)."""
    from quatrig import _kernels

    if drawer.ctx.version_code < 430 or not _kernels.numba_enabled():
        pytest.skip("the CPU-skinned path needs OpenGL 4.3 and numba")
    if monkeypatch is not None:
        monkeypatch.setattr(drawer, "cpu_skinning_min", 1)


@pytest.mark.parametrize("counts", [(2, 9, 3), (5, 1, 12)], ids=["2, 9, 3 characters", "5, 1, 12 characters"])
def test_the_crowd_buffers_follow_the_number_of_characters(renderer, counts, monkeypatch):
    """Frames with more, then fewer characters (the buffers grow, then are reused): each picture is the one the
    drawing shader gives."""
    from quatrig.anim.demos import wave

    clip = wave(fps=10)
    frames = clip.to_frames(10.0)
    body = Character(clip, body=True).meshes
    clips = [FrameClip(frames.skeleton, np.roll(frames.rotations, 3 * k, axis=0), frames.translations, fps=10.0)
             for k in range(max(counts))]  # fmt: skip
    renderer.render(Scene([Character(clips[0], meshes=body)]), 1.0, Scene().default_camera(W / H))
    drawer = renderer.renderer.skinned
    _cpu_path(drawer, monkeypatch)
    for n in counts:
        scene = Scene([Character(clips[k], meshes=body, offset=(1.0 * (k % 4), 0.0, 1.0 * (k // 4))) for k in range(n)],
                      show_grid=False, show_shadows=False)  # fmt: skip
        cam = scene.camera_for(W / H, times=[1.0])
        monkeypatch.setattr(drawer, "cpu_skinning", True)
        cpu = renderer.render(scene, 1.0, cam).astype(int)
        monkeypatch.setattr(drawer, "cpu_skinning", False)
        shader = renderer.render(scene, 1.0, cam).astype(int)
        assert np.mean(np.any(np.abs(cpu - shader) > 24, -1)) < 0.002, n
        empty = renderer.render(Scene(show_grid=False, show_shadows=False), 1.0, cam)
        assert np.mean(np.any(np.abs(cpu - empty) > 24, -1)) > 0.02, n


def _glsl_functions(source: str, first: str) -> str:
    """The GLSL text of ``source`` from the function ``first`` up to ``void main``."""
    return source[source.index(first) : source.index("void main")]


def test_shader_srgb_encode_and_decode_match_the_exact_curves(gl_ctx):
    """The drawing shader's pow-free sRGB curves, run on this OpenGL (transform feedback over 4,096 values),
    against the exact piecewise curves: encoding within a tenth of an 8-bit step, decoding within 1e-4 relative."""
    from quatrig.render.skinning import SKINNED_FS

    funcs = _glsl_functions(SKINNED_FS, "vec3 to_srgb")
    x = np.linspace(0.0, 1.0, 4096).astype(np.float32)
    with gl_ctx:  # make it current: the renderers of other tests leave no context current
        prog = gl_ctx.program(vertex_shader=f"""#version 330 core
in float x;
out float enc;
out float dec;
{funcs}
void main() {{ enc = to_srgb(vec3(x)).x; dec = from_srgb(vec3(x)).x; gl_Position = vec4(0.0); }}
""", varyings=["enc", "dec"])  # fmt: skip
        src = gl_ctx.buffer(x.tobytes())
        out = gl_ctx.buffer(reserve=x.nbytes * 2)
        vao = gl_ctx.vertex_array(prog, [(src, "f", "x")])
        try:
            vao.transform(out, vertices=len(x))
            enc, dec = np.frombuffer(out.read(), np.float32).reshape(-1, 2).T.astype(np.float64)
        finally:
            for obj in (vao, out, src, prog):
                obj.release()
    xs = x.astype(np.float64)
    exact_enc = np.where(xs < 0.0031308, xs * 12.92, 1.055 * xs ** (1 / 2.4) - 0.055)
    exact_dec = _srgb_to_linear(xs)
    assert np.abs(enc - exact_enc).max() * 255 < 0.1
    assert (np.abs(dec - exact_dec) / np.maximum(exact_dec, 1e-3)).max() < 1e-4
    assert np.abs(dec - exact_dec).max() < 2e-6 + 1e-4 * exact_dec.max()


@pytest.mark.parametrize("per", [1, 4], ids=["1 a call", "4 + 2"])
@pytest.mark.parametrize("how", ["shader", "cpu", "cpu, front triangles"])
@pytest.mark.parametrize("distinct", [False, True], ids=["one pose", "own poses"])
def test_characters_drawn_in_flushed_chunks_give_the_same_picture(renderer, distinct, how, per, monkeypatch):
    """A software renderer draws the characters of a mesh in flushed chunks (to rasterize some while drawing
    the next): the picture is the one of one draw call, pixel for pixel, whether all share a pose or not and
    however they are skinned (in the shader, by the CPU: all triangles or the front ones), and there is a
    flush between every two chunks."""
    import quatrig.render.skinned as skinned
    from quatrig.anim.demos import wave

    clip = wave(fps=10)
    frames = clip.to_frames(10.0)
    clips = [FrameClip(frames.skeleton, np.roll(frames.rotations, 7 * k * distinct, axis=0), frames.translations,
                       fps=10.0) for k in range(6)]  # fmt: skip
    if not distinct:
        clips = [clips[0]] * 6
    body = Character(clip, body=True).meshes
    scene = Scene([Character(c, meshes=body, offset=(1.2 * k, 0.0, 0.0)) for k, c in enumerate(clips)])
    cam = scene.camera_for(W / H, times=[1.0])
    renderer.render(scene, 1.0, cam)
    drawer = renderer.renderer.skinned  # made by the first render, in its context
    if how != "shader":
        _cpu_path(drawer, monkeypatch)
    monkeypatch.setattr(drawer, "cpu_skinning", how != "shader")
    monkeypatch.setattr(drawer, "cull_back_faces", how == "cpu, front triangles")
    triangles = drawer.gpu(body[0]).n_indices // 3
    real = skinned.gl_flush()
    assert real is not None, "glFlush not found: the chunks would not be flushed"
    flushes = []

    def counting():
        flushes.append(1)
        real()

    monkeypatch.setattr(skinned, "gl_flush", lambda: counting)
    saved = drawer.flush_triangles
    try:
        drawer.flush_triangles = None
        whole = renderer.render(scene, 1.0, cam)
        assert not flushes
        drawer.flush_triangles = per * triangles  # `per` characters a draw call, a flush after each but the last
        chunked = renderer.render(scene, 1.0, cam)
    finally:
        drawer.flush_triangles = saved
    if how == "cpu, front triangles":  # chunks: characters whose front triangles (~half) reach the flush size
        assert (0 < len(flushes) < 5) if per == 1 else not flushes
    else:
        assert len(flushes) == -(-6 // per) - 1
    assert np.array_equal(whole, chunked)
    assert (np.abs(whole.astype(int) - renderer.render(Scene(show_grid=False), 1.0, cam)).max(-1) > 24).mean() > 0.05


@pytest.mark.parametrize("flip", [True, False], ids=["drawn upside down (offscreen)", "drawn upright (window)"])
def test_front_triangles_give_the_picture_of_all_triangles(renderer, flip, monkeypatch):
    """Culled on the CPU by OpenGL's own test, with the front face either way round: not a pixel changes."""
    from quatrig.anim.demos import wave

    clip = wave(fps=10)
    frames = clip.to_frames(10.0)
    body = Character(clip, body=True).meshes
    clips = [FrameClip(frames.skeleton, np.roll(frames.rotations, 4 * k, axis=0), frames.translations, fps=10.0)
             for k in range(4)]  # fmt: skip
    scene = Scene([Character(c, meshes=body, offset=(1.2 * k, 0.0, 0.6 * k)) for k, c in enumerate(clips)])
    cam = scene.camera_for(W / H, times=[1.0])
    renderer.render(scene, 1.0, cam)
    drawer = renderer.renderer.skinned
    _cpu_path(drawer, monkeypatch)
    monkeypatch.setattr(renderer.renderer, "flip", flip)
    monkeypatch.setattr(drawer, "cpu_skinning", True)
    culled = []
    import quatrig.render.skinned as skinned

    front = skinned.front_triangles
    monkeypatch.setattr(skinned, "front_triangles", lambda *a, **k: culled.append(front(*a, **k)) or culled[-1])
    monkeypatch.setattr(drawer, "cull_back_faces", True)
    some = renderer.render(scene, 1.0, cam)
    assert culled
    kept = culled[0][1].sum() / (4 * drawer.gpu(body[0]).n_indices // 3)
    assert 0.3 < kept < 0.7, kept  # about half of a closed mesh faces away
    monkeypatch.setattr(drawer, "cull_back_faces", False)
    every = renderer.render(scene, 1.0, cam)
    assert len(culled) == 1
    assert np.array_equal(some, every)
    assert (np.abs(every.astype(int) - renderer.render(Scene(show_grid=False), 1.0, cam)).max(-1) > 24).mean() > 0.05
