"""Camera, scene geometry and player: pure numpy, checked against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from quatrig.anim import FrameClip
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle
from quatrig.render.camera import Camera
from quatrig.render.meshes import bone_frames, octahedral_bone
from quatrig.render.player import Player
from quatrig.render.scene import Character, Path, Scene, parse_color


def test_project_centre_and_known_offset():
    cam = Camera(target=(0, 0, 0), distance=2.0, yaw=0.0, pitch=0.0, fov=np.pi / 2)
    # 90° fov: a point 1 unit right at depth 2 lands at ndc x = 0.5 / aspect
    px = cam.project([[0, 0, 0], [1, 0, 0]], 400, 200)
    assert np.allclose(px[0], [200, 100])
    assert np.allclose(px[1], [200 + 0.5 / 2 * 200, 100])


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (0.7, 0.3), (2.5, -0.4), (-1.2, 1.2)])
def test_frame_keeps_every_corner_in_view(yaw, pitch, rng):
    pts = rng.normal(size=(50, 3)) * [3.0, 1.0, 0.5] + [4, 1, -2]
    cam = Camera(yaw=yaw, pitch=pitch).frame(pts, 16 / 9, margin=1.0)
    lo, hi = pts.min(0), pts.max(0)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    px = cam.project(np.concatenate([pts, corners]), 1600, 900)
    assert np.all(px >= -1e-6) and np.all(px[:, 0] <= 1600 + 1e-6) and np.all(px[:, 1] <= 900 + 1e-6)
    # tight: a corner of the bounding box touches an edge of the view
    edge = np.abs(np.concatenate([px[-8:], [1600, 900] - px[-8:]], axis=1)) / [1600, 900, 1600, 900]
    assert edge.min() < 1e-6


def test_bone_frames_map_unit_bone_onto_head_tail(rng):
    head, tail = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    m = bone_frames(head, tail, None, 1.0)
    v = octahedral_bone()[:, :3]
    world = np.einsum("bij,vj->bvi", m[:, :3, :3], v) + m[:, None, :3, 3]
    assert np.allclose(world[:, v[:, 1] == 1.0], tail[:, None])
    assert np.allclose(world[:, v[:, 1] == 0.0], head[:, None])
    cols = m[:, :3, :3]
    gram = np.einsum("bji,bjk->bik", cols, cols)  # columns orthogonal: the shader's normal matrix relies on it
    assert np.allclose(gram[:, 0, 1], 0) and np.allclose(gram[:, 0, 2], 0) and np.allclose(gram[:, 1, 2], 0)


def _clip(n=5):
    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], np.linspace(0, 1.4, n))
    return FrameClip(sk, rot, fps=10)


def test_scene_frame_counts_and_end_sites_as_tips():
    clip = _clip()
    sk = clip.skeleton
    scene = Scene([clip], show_axes=True)
    f = scene.frame(0.2)
    ends = int(np.sum(sk.end_sites))
    assert len(f.joint_models) == len(sk) - ends  # no sphere at an End Site
    assert len(f.bone_models) == len(sk) - 1  # every joint but the root ends a bone
    assert len(f.tube_models) == 3 * (len(sk) - ends)  # three axes per joint
    # the joint spheres sit at the FK positions
    pos = clip.world_positions([0.2])[0]
    assert np.allclose(f.joint_models[:, :3, 3], pos[~np.asarray(sk.end_sites)], atol=1e-5)


def test_bounds_cover_whole_motion_and_arrange_separates():
    clip = _clip(20)
    scene = Scene([clip, clip])
    scene.arrange()
    a, b = (c.all_positions() for c in scene.characters)
    assert a[..., 0].max() < b[..., 0].min()  # side by side, no overlap
    lo, hi = scene.bounds()
    allp = np.concatenate([a.reshape(-1, 3), b.reshape(-1, 3)])
    assert np.allclose(lo, allp.min(0)) and np.allclose(hi, allp.max(0))


def test_path_grows_with_time():
    p = Path(np.arange(30).reshape(10, 3), times=np.arange(10) / 10)
    assert len(p.visible(0.0)) == 1 and len(p.visible(0.45)) == 5 and len(p.visible(0.9)) == 10


def test_parse_color():
    assert np.allclose(parse_color("#ff0000"), [1, 0, 0, 1])
    with pytest.raises(Exception, match="colour"):
        parse_color("nope")


def test_character_needs_clip():
    with pytest.raises(Exception, match="Clip"):
        Character("not a clip")


def test_player_real_time_and_controls():
    p = Player(1.0, 3.0, fps=10, loop=False)
    p.advance(0.5)
    assert p.time == pytest.approx(1.5) and p.frame == 5
    p.speed = 2.0
    p.advance(5.0)  # runs off the end: clamps and stops without looping
    assert p.time == pytest.approx(3.0) and not p.playing
    p.toggle()  # play again from the start
    assert p.playing and p.time == pytest.approx(1.0)
    p.step(-1)  # no loop: stays at frame 0
    assert p.frame == 0 and not p.playing
    p.faster()
    assert p.speed > 2.0
    p.seek(0.5)
    assert p.time == pytest.approx(2.0)


def test_reference_root_hidden_through_zero_length_chains():
    from quatrig.render.scene import reference_joints

    # an empty root node, a zero-length armature root on the floor, then a body 1 m above it
    par = np.array([-1, 0, 1, 2, 3, 2, 5, 2])
    pos = np.array([[0, 0, 0], [0, 0, 0], [0, 1.0, 0], [0.15, 0.55, 0], [0.15, 0.1, 0], [-0.15, 0.55, 0],
                    [-0.15, 0.1, 0], [0, 1.6, 0]], float)  # fmt: skip
    assert reference_joints(par, pos, 1.6).tolist() == [True, True] + [False] * 6
    # a rig of one bone standing on the floor is a body, not a reference point
    assert not reference_joints(np.array([-1, 0]), np.array([[0, 0, 0], [0, 2.0, 0]]), 2.0).any()
    # a human whose root is the hips is drawn whole
    sk = humanoid()
    assert not reference_joints(sk.parents, sk.fk().positions, 1.7).any()


def test_fox_draws_no_bone_from_the_floor():
    import quatrig
    from support import corpus_files

    files = list(corpus_files("gltf", "Fox.glb"))
    if not files:
        pytest.skip("corpus Fox.glb not present")
    clip = quatrig.load(files[0])
    clip = clip[0] if isinstance(clip, (list, tuple)) else clip
    ch = Character(clip)
    names = [clip.skeleton.names[j] for j in np.nonzero(ch.hidden)[0]]
    assert names == ["_rootJoint", "b_Root_00"]
    f = Scene([ch]).frame(clip.start)
    heads = f.bone_models[:, :3, 3]
    floor = clip.world_positions([clip.start])[0][~ch.hidden][:, 1].min()
    assert np.all(heads[:, 1] > floor + 0.05 * ch.size)  # every drawn bone starts on the body, none on the floor


@pytest.mark.parametrize("loop", [True, False])
def test_one_time_look_up_gives_what_raw_at_gives(loop):
    # the renderer's per-frame path (a dictionary look-up on the precomputed times) against raw_at, at
    # precomputed times, past the end (wrapped when looping, the last frame when not), and between frames
    sk = humanoid()
    f = 40
    rot = np.tile(sk.rest_rotations, (f, 1, 1))
    rot[:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], np.linspace(0, 1.2, f))
    ch = Character(FrameClip(sk, rot, fps=30.0), loop=loop)
    times = np.arange(90) / 30.0 + 1 / 7  # past the clip's 1.3 s end
    ch.precompute(times)
    between = [0.05, 2.0 / 3.0, 5.123]
    want = {t: ch.raw_at([t]) for t in [*times, *between]}
    asked = []

    def counting(self, t):
        asked.append(t)
        return Character.raw_at.__wrapped__(self, t)

    counting.__wrapped__ = Character.raw_at
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Character, "raw_at", counting)
        for t in [*times, *between]:
            tt, r, p = ch.raw_one(t)
            assert tt == float(ch.wrap(t)[0])
            np.testing.assert_array_equal(r, want[t][0][0])
            np.testing.assert_array_equal(p, want[t][1][0])
    assert len(asked) == len(between)  # the precomputed times are dictionary hits
    assert not ch.raw_one(times[0])[1].flags.writeable  # a hit: a view of the cache, read-only
    # a character whose raw_at is replaced (the window's IK targets) is asked through it
    ch.raw_at = lambda t: (want[between[0]][0] * 0 + 1, want[between[0]][1] * 0)
    _, r2, p2 = ch.raw_one(times[0])
    assert np.all(r2 == 1) and np.all(p2 == 0)
