"""Mirror, root motion (split / join / align) and trim_idle."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig.anim import FrameClip, demos, timeline_from_dict
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from quatrig.quat import from_axis_angle, mul
from quatrig.retarget.figures import scheme_skeleton
from quatrig.retarget.mirror import mirror, twins
from quatrig.retarget.root import align, join_root, split_root, trajectory
from support import corpus_files


def _random_motion(sk, frames=30, seed=0):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(frames, len(sk), 3))
    rot = mul(sk.rest_rotations, from_axis_angle(axis / np.linalg.norm(axis, axis=-1, keepdims=True),
                                                 rng.uniform(0, 1.5, (frames, len(sk)))))  # fmt: skip
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    trans[:, 0] += rng.normal(size=(frames, 3))
    return FrameClip(sk, rot, trans, fps=30)


def _reflect_x(p):
    return p * np.array([-1.0, 1.0, 1.0])


@pytest.mark.parametrize("sk", [humanoid(), scheme_skeleton("unreal", rest_rotations=True, seed=2)],
                         ids=["humanoid", "unreal with random rest axes"])  # fmt: skip
def test_mirrored_world_positions_are_the_reflected_originals(sk):
    clip = _random_motion(sk)
    out = mirror(clip)
    tw = twins(sk)
    np.testing.assert_allclose(out.world_positions(), _reflect_x(clip.world_positions()[:, tw]), atol=1e-12)
    # a symmetric skeleton keeps its own bone offsets
    np.testing.assert_allclose(out.translations[:, 1:], np.broadcast_to(sk.offsets[1:], (30, len(sk) - 1, 3)),
                               atol=1e-12)  # fmt: skip


def test_mirror_twice_is_the_identity():
    clip = _random_motion(scheme_skeleton("mixamo", rest_rotations=True), seed=4)
    back = mirror(mirror(clip))
    d = np.abs(np.sum(back.rotations * clip.rotations, axis=-1))
    assert np.all(np.abs(d - 1) < 1e-12)
    np.testing.assert_allclose(back.translations, clip.translations, atol=1e-12)


def test_twins_by_name_across_schemes():
    for scheme, (a, b) in {"humanoid": ("LeftHand", "RightHand"), "mixamo": ("mixamorig:LeftArm", "mixamorig:RightArm"),
                           "unreal": ("thigh_l", "thigh_r"), "smpl-caps": ("L_Hip", "R_Hip"),
                           "bandai-namco": ("Foot_L", "Foot_R"), "rigify": ("shin.L", "shin.R"),
                           "biped": ("Bip01 L Calf", "Bip01 R Calf")}.items():  # fmt: skip
        sk = scheme_skeleton(scheme)
        tw = twins(sk)
        assert sk.names[tw[sk.index(a)]] == b, scheme
        assert tw[0] == 0


def _left_wave():
    moves = [m for m in demos.WAVE["move"] if m["bone"].startswith("Left")]
    spec = {**demos.WAVE, "move": moves, "initial": {k: v for k, v in demos.WAVE["initial"].items()}}
    return timeline_from_dict(spec).to_clip(30)


def test_a_left_hand_wave_becomes_a_right_hand_wave():
    clip = _left_wave()
    sk = clip.skeleton
    lh, rh = sk.index("LeftHand"), sk.index("RightHand")
    p = clip.world_positions()
    assert p[:, lh, 1].max() > 1.7 and p[:, rh, 1].max() < 1.0  # the left hand goes above the head
    out = mirror(clip)
    q = out.world_positions()
    assert q[:, rh, 1].max() > 1.7 and q[:, lh, 1].max() < 1.0
    np.testing.assert_allclose(q[:, rh], _reflect_x(p[:, lh]), atol=1e-12)
    assert (q[:, rh, 0] < 0).all()  # the right side of a figure facing +Z is -X


def test_corpus_left_hand_wave_mirrors_to_the_right_hand(corpus_dir):
    clip = quatrig.load(corpus_dir / "bvh" / "bandainamco_dataset-2_wave-left-hand_active_011.bvh")
    sk = clip.skeleton
    lh, rh = sk.index("Hand_L"), sk.index("Hand_R")
    p, q = clip.world_positions(), mirror(clip, plane="auto").world_positions()
    assert p[:, lh, 1].max() > p[:, rh, 1].max() + 20  # cm: the left hand is the raised one
    assert q[:, rh, 1].max() > q[:, lh, 1].max() + 20
    np.testing.assert_allclose(q[:, rh, 1], p[:, lh, 1], atol=1e-9)


def test_mirror_plane_argument():
    clip = _random_motion(humanoid(), frames=3)
    out = mirror(clip, plane=[2.0, 0, 0])
    np.testing.assert_allclose(out.world_positions(), mirror(clip).world_positions(), atol=1e-12)
    with pytest.raises(QuatrigError, match="plane must be"):
        mirror(clip, plane="w")


def _walk_and_turn(frames=90):
    sk = humanoid()
    t = np.linspace(0, 3, frames)
    yaw = 0.8 * t
    rot = np.tile(sk.rest_rotations, (frames, 1, 1))
    rot[:, 0] = from_axis_angle([0, 1, 0], yaw)
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    trans[:, 0] += np.c_[np.sin(t), 0.03 * np.sin(5 * t), 1.2 * t]
    return FrameClip(sk, rot, trans, fps=30), yaw


def test_split_root_gives_an_in_place_clip_and_the_trajectory():
    clip, yaw = _walk_and_turn()
    still, motion = split_root(clip)
    np.testing.assert_allclose(motion.headings, yaw, atol=1e-12)
    hips = still.world_positions()[:, 0]
    np.testing.assert_allclose(hips[:, [0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(hips[:, 1], clip.world_positions()[:, 0, 1], atol=1e-12)  # bobbing kept
    np.testing.assert_allclose(trajectory(still).headings, 0.0, atol=1e-12)
    back = join_root(still, motion)
    np.testing.assert_allclose(back.world_positions(), clip.world_positions(), atol=1e-12)


def test_align_puts_the_start_at_a_place_and_heading():
    clip, _ = _walk_and_turn()
    out = align(clip, position=(3.0, 5.0, -2.0), heading=-90, degrees=True)
    m = trajectory(out)
    np.testing.assert_allclose(m.positions[0], [3.0, 0.0, -2.0], atol=1e-12)
    assert np.degrees(m.headings[0]) == pytest.approx(-90)
    # a rigid motion of the whole figure: distances between joints and heights are kept
    a, b = clip.world_positions(), out.world_positions()
    np.testing.assert_allclose(np.linalg.norm(a[:, 1] - a[:, 20], axis=-1), np.linalg.norm(b[:, 1] - b[:, 20], axis=-1))
    np.testing.assert_allclose(a[..., 1], b[..., 1], atol=1e-12)
    with pytest.raises(QuatrigError, match="position must be"):
        align(clip, position=(1, 2, 3, 4))
    with pytest.raises(QuatrigError, match="trajectory"):
        join_root(clip, trajectory(clip.frames(slice(0, 5))))


def test_split_root_on_a_corpus_walk(corpus_dir):
    clip = quatrig.load(corpus_dir / "bvh" / "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh")
    still, motion = split_root(clip)
    travel = np.linalg.norm(np.diff(motion.positions, axis=0), axis=1).sum()
    assert travel > 300  # cm walked (a figure of eight)
    hips = still.world_positions()[:, 0]
    assert np.abs(hips[:, [0, 2]]).max() < 1e-9
    np.testing.assert_allclose(join_root(still, motion).world_positions(), clip.world_positions(), atol=1e-8)


def test_trim_idle_drops_still_frames_at_both_ends():
    sk = humanoid()
    n = 60
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    rot[20:40, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], np.linspace(0, 1.5, 20))
    rot[40:, sk.index("LeftUpperArm")] = from_axis_angle([0, 0, 1], 1.5)
    clip = FrameClip(sk, rot, fps=30, start=1.0)
    out = clip.trim_idle()
    assert len(out) == 20 and out.start == pytest.approx(1.0 + 20 / 30)
    kept = clip.trim_idle(keep=0.2)
    assert len(kept) == 32
    assert len(FrameClip(sk, rot[:5] * 0 + sk.rest_rotations, fps=30).trim_idle()) == 1
    with pytest.raises(QuatrigError, match="keep must be"):
        clip.trim_idle(keep=-1)


def test_trim_idle_on_corpus_start_walk_stop(corpus_dir):
    files = corpus_files("bvh", "bvh11_cmu_131_01.bvh")
    clip = quatrig.load(files[0])
    out = clip.trim_idle()
    assert 0 < len(out) < len(clip)
