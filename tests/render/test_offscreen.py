"""Offscreen renders through a real EGL context (llvmpipe): what is drawn where, and the files written."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

import quatrig
from quatrig.anim import FrameClip
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle
from quatrig.render.offscreen import OffscreenRenderer
from quatrig.render.output import render_file
from quatrig.render.scene import Character, Scene

pytestmark = pytest.mark.gl

W, H = 320, 240
RED = "#ff1010"


def _moving_clip(n=8):
    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], np.linspace(0, 1.5, n))
    rot[:, sk.index("RightUpperLeg")] = from_axis_angle([1, 0, 0], np.linspace(0, -1.0, n))
    return FrameClip(sk, rot, fps=8, name="moving")


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    return OffscreenRenderer((W, H), samples=0, ctx=gl_ctx)


def test_known_pose_lands_where_the_camera_projects_it(renderer):
    sk = humanoid()
    clip = FrameClip(sk, sk.rest_pose((1,)).rotations, fps=30)
    scene = Scene([Character(clip, color=RED)], show_grid=False, show_shadows=False)
    cam = scene.default_camera(W / H)
    img = renderer.render(scene, 0.0, cam).astype(int)
    empty = renderer.render(Scene([], show_grid=False, show_shadows=False), 0.0, cam).astype(int)
    assert img.shape == (H, W, 3)
    body = ~np.asarray(sk.end_sites)
    px = np.round(cam.project(clip.world_positions([0.0])[0][body], W, H)).astype(int)
    assert np.all((px >= 0) & (px < [W, H]))
    r, g, b = (img[px[:, 1], px[:, 0], k] for k in range(3))
    # every joint centre is figure-coloured (red dominant, lit or in shade), where the empty scene is grey-blue
    assert np.all(r >= 1.6 * np.maximum(g, b)) and np.all(r >= 50), (r, g, b)
    e = empty[px[:, 1], px[:, 0]]
    assert np.all(e[:, 0] <= e[:, 2] + 5)
    # corners are background: the same as without the figure, and not red
    for y, x in ((0, 0), (0, W - 1), (H - 1, 0), (H - 1, W - 1)):
        assert np.abs(img[y, x] - empty[y, x]).max() <= 2
        assert img[y, x, 0] < img[y, x, 2] + 10
    # the figure covers a reasonable part of the image, not all of it
    red = (img[..., 0] >= 1.6 * img[..., 1:].max(-1)) & (img[..., 0] >= 50)
    assert 0.01 < red.mean() < 0.5


def test_two_frames_of_a_moving_clip_differ_and_same_frame_repeats(renderer):
    scene = Scene([_moving_clip()])
    cam = scene.default_camera(W / H)
    a = renderer.render(scene, 0.0, cam)
    b = renderer.render(scene, 0.875, cam)
    a2 = renderer.render(scene, 0.0, cam)
    assert np.array_equal(a, a2)
    assert np.mean(np.any(a != b, axis=-1)) > 0.005


def test_axes_names_and_grid_change_the_picture(renderer):
    scene = Scene([_moving_clip()])
    cam = scene.default_camera(W / H)
    base = renderer.render(scene, 0.5, cam)
    for attr in ("show_axes", "show_names"):
        setattr(scene, attr, True)
        assert np.any(renderer.render(scene, 0.5, cam) != base), attr
        setattr(scene, attr, False)
    scene.show_grid = False
    assert np.any(renderer.render(scene, 0.5, cam) != base)


def test_several_characters_each_in_its_colour(renderer):
    clip = _moving_clip()
    scene = Scene([Character(clip, color="#ff1010"), Character(clip, color="#10ff10")], show_grid=False)
    scene.arrange()
    img = renderer.render(scene, 0.0).astype(int)
    red = (img[..., 0] > img[..., 1] + 60) & (img[..., 0] > img[..., 2] + 60)
    green = (img[..., 1] > img[..., 0] + 60) & (img[..., 1] > img[..., 2] + 60)
    cols_red, cols_green = np.nonzero(red.any(0))[0], np.nonzero(green.any(0))[0]
    assert len(cols_red) and len(cols_green)
    assert cols_red.max() < cols_green.min() or cols_green.max() < cols_red.min()  # side by side


@pytest.mark.parametrize("ext", ["png", "gif", "mp4"])
def test_files_written_with_size_and_frame_count(tmp_path, gl_ctx, ext):
    out = tmp_path / f"clip.{ext}"
    path, n = render_file(_moving_clip(), out, size=(W, H), fps=8, samples=0, progress=False)
    frames = iio.imread(path, index=None) if ext != "png" else iio.imread(path)[None]
    expected = 1 if ext == "png" else 8
    assert n == expected and frames.shape[0] == expected
    assert frames.shape[1:3] == (H, W)
    if ext != "png":
        assert not np.array_equal(frames[0], frames[-1])
    with pytest.raises(quatrig.QuatrigError, match="exists; use --force"):
        render_file(_moving_clip(), out, size=(W, H), samples=0, progress=False)


def test_frame_selection(tmp_path, gl_ctx):
    path, n = render_file(_moving_clip(), tmp_path / "part.gif", size=(160, 120), fps=8, frames=slice(2, 5),
                          samples=0, progress=False)  # fmt: skip
    assert n == 3 and iio.imread(path, index=None).shape[0] == 3


def test_gimbal_scene_renders_both_limbs(renderer):
    from quatrig.render.gimbal import gimbal_scene

    scene, d = gimbal_scene()
    le, ls = d.path_lengths
    assert le > 3 * ls  # the Euler path wanders
    img = renderer.render(scene, d.times[-1]).astype(int)
    orange = (img[..., 0] > img[..., 2] + 60) & (img[..., 0] > 150)
    blue = (img[..., 2] > img[..., 0] + 60) & (img[..., 2] > 150)
    assert orange.sum() > 50 and blue.sum() > 50
    assert np.nonzero(orange.any(0))[0].mean() < np.nonzero(blue.any(0))[0].mean()  # Euler left, slerp right


def test_two_contexts_in_one_process_do_not_mix(renderer):
    scene = Scene([_moving_clip()])
    cam = scene.default_camera(W / H)
    before = renderer.render(scene, 0.5, cam)
    other = OffscreenRenderer((160, 120), samples=0)  # its own context, made current on creation
    try:
        small = other.render(scene, 0.5)
        assert small.shape == (120, 160, 3)
        assert np.array_equal(renderer.render(scene, 0.5, cam), before)
    finally:
        other.release()


def test_cached_background_follows_the_camera(gl_ctx):
    scene = Scene([_moving_clip()])
    cam = scene.default_camera(W / H)
    cached = OffscreenRenderer((W, H), samples=0, ctx=gl_ctx)
    cached.render(scene, 0.0, cam)  # fills the background cache
    a = cached.render(scene, 0.5, cam)
    fresh = OffscreenRenderer((W, H), samples=0, ctx=gl_ctx)
    assert np.array_equal(a, fresh.render(scene, 0.5, cam))  # the copy is what drawing it anew gives
    moved = cam.copy()
    moved.orbit(0.6, 0.0)
    b = cached.render(scene, 0.5, moved)
    assert np.array_equal(b, fresh.render(scene, 0.5, moved))  # a new camera redraws the ground
    assert np.mean(np.any(a != b, axis=-1)) > 0.05
    scene.show_grid = False
    c = cached.render(scene, 0.5, moved)
    assert np.array_equal(c, fresh.render(scene, 0.5, moved)) and not np.array_equal(b, c)


def test_multisampled_figures_match_the_plain_render_with_smoother_edges(gl_ctx):
    sk = humanoid()
    clip = FrameClip(sk, sk.rest_pose((1,)).rotations, fps=30)
    scene = Scene([Character(clip, color=RED)], show_grid=False, show_shadows=False)
    cam = scene.default_camera(W / H)
    plain = OffscreenRenderer((W, H), samples=0, ctx=gl_ctx).render(scene, 0.0, cam).astype(int)
    smooth = OffscreenRenderer((W, H), samples=4, ctx=gl_ctx).render(scene, 0.0, cam).astype(int)
    differ = np.any(np.abs(plain - smooth) > 40, axis=-1)
    assert 0 < differ.mean() < 0.02  # only edge pixels change
    body = ~np.asarray(sk.end_sites)
    px = np.round(cam.project(clip.world_positions([0.0])[0][body], W, H)).astype(int)
    r, g = smooth[px[:, 1], px[:, 0], 0], smooth[px[:, 1], px[:, 0], 1]
    assert np.all(r >= 1.6 * g)  # the joints are still figure-coloured
    # partly covered edge pixels: values strictly between figure and background appear only with MSAA
    red_plain = (plain[..., 0] >= 1.6 * plain[..., 1:].max(-1)) & (plain[..., 0] >= 50)
    mixed = lambda img: np.sum((img[..., 0] > img[..., 2] + 15) & (img[..., 0] < img[..., 2] + 60))  # noqa: E731
    assert mixed(smooth) > mixed(plain) and red_plain.any()


def test_characters_sharing_a_clip_share_one_fk():
    clip = _moving_clip()
    scene = Scene([clip, clip, clip])
    scene.arrange()
    scene.precompute(np.arange(8) / 8)
    caches = {id(ch._cache) for ch in scene.characters}
    assert len(caches) == 1
    f = scene.frame(0.375)
    for k, ch in enumerate(scene.characters):  # and each still stands where its own offset puts it
        n = len(f.joint_models) // 3
        pos = clip.world_positions([0.375])[0][~np.asarray(clip.skeleton.end_sites)] + ch.offset
        assert np.allclose(f.joint_models[k * n : (k + 1) * n, :3, 3], pos, atol=1e-5)


def test_names_are_drawn_beside_their_joints_without_overlapping(renderer):
    from quatrig.render.renderer import _visible_names

    clip = _moving_clip()
    scene = Scene([clip], show_grid=False, show_shadows=False)
    cam = scene.default_camera(W / H)
    plain = renderer.render(scene, 0.5, cam).astype(int)
    scene.show_names = True
    named = renderer.render(scene, 0.5, cam).astype(int)
    frame = scene.frame(0.5)
    atlas = renderer.renderer.atlas(13)[0]
    items = _visible_names(frame.names, cam, (W, H), atlas)
    assert 0 < len(items) < len(frame.names)  # some names are skipped at this size...
    drawn = {it[1] for it in items}
    assert "Hips" in drawn  # ...the root's is kept
    px = cam.project(np.array([it[0] for it in items]), W, H)
    boxes = [(x + 8 - 3, y - 8 - 3, x + 8 + atlas.text_width(it[1]) + 3, y - 8 + atlas.line_height + 3)
             for (x, y), it in zip(px, items, strict=True)]  # fmt: skip
    for i, a in enumerate(boxes):  # no two drawn names overlap (boxes without the outline margin)
        for b in boxes[i + 1 :]:
            assert not (a[0] + 4 < b[2] - 4 and b[0] + 4 < a[2] - 4 and a[1] + 4 < b[3] - 4 and b[1] + 4 < a[3] - 4)
    ys, xs = np.nonzero(np.any(np.abs(named - plain) > 30, axis=-1))
    assert len(xs) > 50
    inside = np.zeros(len(xs), bool)
    for x0, y0, x1, y1 in boxes:
        inside |= (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)
    assert inside.mean() > 0.95  # the text is where the names belong (not mirrored, not elsewhere)


def test_axes_keep_a_minimum_length_on_screen():
    clip = _moving_clip()
    scene = Scene([clip], show_axes=True)
    near = scene.frame(0.5, pixel_size=1e-4)  # zoomed in: the axes keep their world length
    far = scene.frame(0.5, pixel_size=0.05)  # far away: 28 px at least
    ln = lambda f: np.linalg.norm(f.tube_models[:, :3, 1], axis=1)  # noqa: E731
    assert np.allclose(ln(near), 0.07 * scene.characters[0].size, rtol=1e-5)
    assert np.allclose(ln(far), 28 * 0.05, rtol=1e-5)


def test_frames_made_ahead_are_the_frames_rendered_one_by_one(renderer):
    """frames() prepares each frame's instances while the one before is still drawn: the images are those of
    render() at each time, with a moving camera, skinned bodies and bones alike."""
    from quatrig.render.camera import Camera

    clip = _moving_clip()
    scene = Scene([Character(clip, color=RED), Character(clip, body=True, offset=(1.5, 0.0, 0.0))])
    base = scene.default_camera(W / H)

    class Orbit:
        def at(self, t: float) -> Camera:
            return Camera(yaw=base.yaw + 0.4 * t, pitch=base.pitch, target=base.target, distance=base.distance)

    times = np.arange(6) / 8.0
    ahead = list(renderer.frames(scene, times, Orbit()))
    one_by_one = [renderer.render(scene, float(t), Orbit().at(float(t))) for t in times]
    assert len(ahead) == len(times)
    for a, b in zip(ahead, one_by_one, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(ahead[0], ahead[-1])
    assert ahead[0] is not ahead[1] and not np.shares_memory(ahead[0], ahead[1])  # each image its own array
