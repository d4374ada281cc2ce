"""Cameras aim at what is rendered: one frame fills the picture, 'follow' tracks a travelling figure, named views
look from where they say (checked on the pixels of real renders)."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig.anim import FrameClip
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle
from quatrig.render.offscreen import OffscreenRenderer
from quatrig.render.output import FollowCamera, camera_from_spec, render_image
from quatrig.render.scene import Character, Scene

pytestmark = pytest.mark.gl

W, H = 240, 160
RED = "#ff1010"


def _walker(n=31, metres=8.0):
    """The humanoid sliding ``metres`` along +X in one second."""
    sk = humanoid()
    tr = np.broadcast_to(sk.offsets, (n, len(sk), 3)).copy()
    tr[:, 0, 0] = np.linspace(0.0, metres, n)
    return FrameClip(sk, sk.rest_pose((n,)).rotations, tr, fps=n - 1, name="walker")


def _red_box(img):
    red = (img[..., 0] >= 1.6 * img[..., 1:].max(-1)) & (img[..., 0] >= 50)
    ys, xs = np.nonzero(red)
    assert len(xs), "the figure is not in the picture"
    return xs.min(), xs.max(), ys.min(), ys.max(), xs.mean()


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    return OffscreenRenderer((W, H), samples=0, ctx=gl_ctx)


def _scene(clip):
    return Scene([Character(clip, color=RED)], show_grid=False, show_shadows=False)


def test_one_frame_of_a_travelling_clip_fills_the_picture(renderer):
    scene = _scene(_walker())
    cam = camera_from_spec(None, scene, W / H, times=[0.5])
    x0, x1, y0, y1, xm = _red_box(renderer.render(scene, 0.5, cam).astype(int))
    assert y1 - y0 > 0.75 * H  # framing the whole 8 m walk would leave it a sliver
    assert abs(xm - W / 2) < 0.15 * W
    whole = camera_from_spec(None, scene, W / H)  # the whole motion, for contrast
    assert _red_box(renderer.render(scene, 0.5, whole).astype(int))[3] - _red_box(
        renderer.render(scene, 0.5, whole).astype(int)
    )[2] < 0.5 * (y1 - y0)


def test_render_image_frames_its_time(gl_ctx):
    img = render_image(_walker(), time=1.0, size=(W, H), show_grid=False, show_shadows=False)
    assert img.shape == (H, W, 3)
    x0, x1, y0, y1, xm = _red_box(render_image(_scene(_walker()), time=1.0, size=(W, H)).astype(int))
    assert y1 - y0 > 0.75 * H and abs(xm - W / 2) < 0.15 * W


def test_follow_camera_keeps_the_figure_centred(renderer):
    scene = _scene(_walker())
    times = np.linspace(0.0, 1.0, 31)
    cam = camera_from_spec("follow", scene, W / H, times=times)
    assert isinstance(cam, FollowCamera)
    for t in (0.0, 0.5, 1.0):
        x0, x1, y0, y1, xm = _red_box(renderer.render(scene, t, cam.at(t)).astype(int))
        assert abs(xm - W / 2) < 0.2 * W, t
        assert y1 - y0 > 0.5 * H, t
    # smooth: the target moves steadily, no jumps between frames
    steps = np.diff([cam.target_at(t)[0] for t in times])
    assert np.all(steps > 0) and steps.max() < 3 * np.median(steps)


def test_yaw_pitch_distance_aims_at_the_rendered_frame(renderer):
    scene = _scene(_walker())
    cam = camera_from_spec("30,10,6", scene, W / H, times=[1.0])
    assert cam.distance == 6.0 and np.degrees(cam.yaw) == pytest.approx(30.0)
    x0, x1, y0, y1, xm = _red_box(renderer.render(scene, 1.0, cam).astype(int))
    assert abs(xm - W / 2) < 0.15 * W and abs((y0 + y1) / 2 - H / 2) < 0.2 * H


def test_front_view_shows_the_left_hand_on_the_right(renderer):
    """The figure faces +Z; seen from the front its left (+X) side is on the viewer's right."""
    sk = humanoid()
    rot = sk.rest_pose((1,)).rotations.copy()
    rot[0, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], np.radians(80))  # left arm straight up
    rot[0, sk.index("RightUpperArm")] = from_axis_angle([0, 0, 1], np.radians(80))  # right arm down
    scene = _scene(FrameClip(sk, rot, fps=30))
    hand = FrameClip(sk, rot, fps=30).world_positions([0.0])[0][sk.index("LeftHand")]
    assert hand[1] > 1.6  # the raised hand is the highest point but the head
    for view, right_side in (("front", True), ("back", False)):
        img = renderer.render(scene, 0.0, camera_from_spec(view, scene, W / H)).astype(int)
        x0, x1, y0, y1, xm = _red_box(img)
        red = (img[..., 0] >= 1.6 * img[..., 1:].max(-1)) & (img[..., 0] >= 50)
        top_rows = red[y0 : y0 + max(3, (y1 - y0) // 8)]
        xs = np.nonzero(top_rows.any(0))[0]
        # the raised arm reaches higher than the head: the top of the figure is off-centre, on its side
        assert (xs.mean() > xm) == right_side, view
