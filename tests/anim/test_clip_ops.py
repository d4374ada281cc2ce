"""Clip sampling and editing: loop, slice, reverse, time scaling, concatenation, resample, sign continuity."""

import numpy as np
import pytest

from quatrig import quat
from quatrig.anim import FrameClip, KeyframeClip, Track, concatenate
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid


def same_rot(a, b, atol=1e-9):
    return np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1) < atol)


@pytest.fixture
def frames(rng):
    sk = humanoid()
    rot = quat.unroll(quat.normalize(np.cumsum(rng.normal(scale=0.05, size=(40, 31, 4)), axis=0) + [1, 0, 0, 0]))
    trans = np.broadcast_to(sk.offsets, (40, 31, 3)).copy()
    trans[:, 0] += np.linspace(0, 1, 40)[:, None] * [0, 0, 1]
    return FrameClip(sk, rot, trans, fps=20, start=0.5, name="random")


@pytest.fixture
def keys(rng):
    sk = humanoid()
    return KeyframeClip(sk, {"LeftHand": Track([0.2, 1.0, 1.7], quat.random(3, rng), "linear"),
                             "Head": Track([0.0, 0.5, 2.0], quat.random(3, rng), "cubic"),
                             "Neck": Track([0.1, 0.9], quat.random(2, rng), "step")},
                        {"Hips": Track([0.0, 2.0], [[0, 0.9, 0], [1, 0.9, 0]])})  # fmt: skip


def test_sample_scalar_and_array_and_clamp(frames):
    p = frames.sample(0.5)
    assert p.rotations.shape == (31, 4) and p.translations.shape == (31, 3)
    assert np.allclose(p.rotations, frames.rotations[0])
    b = frames.sample([0.0, 0.5, frames.end, 100.0])
    assert b.rotations.shape == (4, 31, 4)
    assert np.allclose(b.rotations[[0, 1]], frames.rotations[[0, 0]])
    assert np.allclose(b.rotations[[2, 3]], frames.rotations[[-1, -1]])
    fk = frames.skeleton.fk(b)
    assert fk.positions.shape == (4, 31, 3)


def test_loop_wraps(frames, keys):
    for clip in (frames, keys):
        t = clip.start + np.array([0.3, 0.77])
        assert np.allclose(clip.sample(t + clip.duration, loop=True).rotations, clip.sample(t).rotations)
        assert np.allclose(clip.sample(t - 2 * clip.duration, loop=True).rotations, clip.sample(t).rotations)


def test_slice_frames(frames):
    s = frames.slice(1.0, 1.5)
    assert np.isclose(s.start, 1.0) and np.isclose(s.end, 1.5) and len(s) == 11
    assert np.allclose(s.rotations, frames.rotations[10:21])


def test_slice_keyframes_is_exact_for_linear_and_step(keys):
    s = keys.slice(0.4, 1.3)
    assert np.isclose(s.start, 0.4) and np.isclose(s.end, 1.3)
    t = np.linspace(0.4, 1.3, 37)
    for j in ("LeftHand", "Neck", "Hips"):
        k = keys.skeleton.index(j)
        assert np.allclose(s.sample(t).rotations[:, k], keys.sample(t).rotations[:, k], atol=1e-12)
    assert np.allclose(s.sample(t).translations, keys.sample(t).translations)
    with pytest.raises(QuatrigError):
        keys.slice(5, 6)


def test_reverse(frames, keys):
    r = frames.reverse()
    assert np.allclose(r.rotations, frames.rotations[::-1]) and r.start == frames.start
    rk = keys.reverse()
    t = np.linspace(keys.start, keys.end, 29)[1:-1] + 1e-4  # away from step keys
    s = keys.start + keys.end
    for j in ("LeftHand", "Head", "Neck"):
        k = keys.skeleton.index(j)
        assert same_rot(rk.sample(t).rotations[:, k], keys.sample(s - t).rotations[:, k], 1e-9), j
    assert np.allclose(rk.reverse().sample(t).rotations, keys.sample(t).rotations)


def test_scale_time_and_shift(frames, keys):
    slow = frames.scale_time(2.0)
    assert np.isclose(slow.duration, 2 * frames.duration) and np.isclose(slow.fps, 10)
    t = np.linspace(0, 1, 13)
    for c in (frames, keys):
        slow = c.scale_time(2.0)
        assert np.allclose(slow.sample(c.start + 2 * t).rotations, c.sample(c.start + t).rotations, atol=1e-12)
        moved = c.shift(-c.start + 3)
        assert np.isclose(moved.start, 3)
        assert np.allclose(moved.sample(3 + t).rotations, c.sample(c.start + t).rotations, atol=1e-12)
    with pytest.raises(QuatrigError):
        frames.scale_time(0)


def test_concatenate_with_sign_continuity(frames):
    flipped = FrameClip(frames.skeleton, -frames.rotations, frames.translations, fps=20)
    c = concatenate([frames, flipped])
    assert len(c) == 2 * len(frames) and np.isclose(c.duration, (2 * len(frames) - 1) / 20)
    d = np.sum(c.rotations[1:] * c.rotations[:-1], axis=-1)
    assert np.all(d >= 0)
    assert same_rot(c.rotations[len(frames) :], frames.rotations)
    mixed = frames.then(frames.resample(40))
    assert mixed.fps == 20


def test_resample_and_to_frames_unrolled(keys):
    f = keys.resample(50)
    assert f.fps == 50 and np.isclose(f.duration, keys.duration)
    assert np.all(np.sum(f.rotations[1:] * f.rotations[:-1], axis=-1) >= 0)
    assert same_rot(f.rotations, keys.sample(f.frame_times).rotations)


def test_keyframe_tracks_need_not_share_times(keys):
    assert keys.start == 0.0 and keys.end == 2.0
    p = keys.sample([0.05])  # before LeftHand's first key: it holds
    k = keys.skeleton.index("LeftHand")
    assert np.allclose(p.rotations[0, k], keys.rotation_tracks[k].values[0])


@pytest.mark.parametrize("kind,tangents", [("step", False), ("linear", False), ("cubic", False), ("cubic", True),
                                           ("squad", False)])  # fmt: skip
def test_slice_is_exact_for_every_interpolant(rng, kind, tangents):
    sk = humanoid()
    times = np.array([0.0, 0.7, 1.0, 2.2, 3.0, 4.0])
    q = quat.unroll(quat.random(6, rng))
    v = rng.normal(size=(6, 3))
    rt = rng.normal(scale=0.5, size=(6, 2, 4)) if tangents else None
    vt = rng.normal(scale=2.0, size=(6, 2, 3)) if tangents else None
    clip = KeyframeClip(sk, {"Head": Track(times, q, kind, tangents=rt)}, {"Hips": Track(times, v, kind, tangents=vt)})
    h = sk.index("Head")
    for t0, t1 in ((0.5, 3.5), (1.5, 4.0), (0.0, 0.8), (0.7, 2.2), (1.2, 1.3)):
        s = clip.slice(t0, t1)
        assert np.isclose(s.start, t0) and np.isclose(s.end, t1)
        t = np.linspace(t0, t1, 61)
        a, b = s.sample(t), clip.sample(t)
        assert np.allclose(a.translations, b.translations, atol=1e-12), (t0, t1)
        assert same_rot(a.rotations[:, h], b.rotations[:, h], 1e-12), (t0, t1)
        # outside the slice: clamps to the slice's ends
        out = s.sample([t0 - 1, t1 + 1])
        assert np.allclose(out.translations[:, 0], b.translations[[0, -1], 0], atol=1e-12)
        # time editing of the slice keeps it exact
        moved = s.shift(-t0)
        assert np.isclose(moved.start, 0) and np.allclose(moved.sample(t - t0).translations, b.translations, atol=1e-12)
        if kind != "step":
            r = s.reverse()
            assert np.isclose(r.start, t0) and np.isclose(r.end, t1)
            assert np.allclose(r.sample(t).translations, clip.sample(t0 + t1 - t).translations, atol=1e-12)
        slow = s.scale_time(2.0)
        assert np.isclose(slow.duration, 2 * (t1 - t0))
        assert np.allclose(slow.sample(t0 + 2 * (t - t0)).translations, b.translations, atol=1e-12)


def test_reverse_step_is_exact_at_key_instants():
    sk = humanoid()
    tr = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [2, 0, 0]], "step")
    for start in (0.0, -0.5):  # the track's first key at the clip start, or after it
        other = {"Head": Track([start, 2.0], [[1, 0, 0, 0], [1, 0, 0, 0]])}
        kc = KeyframeClip(sk, other, {"Hips": tr})
        t = np.array([start, 0.0, 0.5, 1.0, 1.5, 2.0]) if start < 0 else np.array([0.0, 0.5, 1.0, 1.5, 2.0])
        s = kc.start + kc.end
        r = kc.reverse()
        assert np.array_equal(r.sample(s - t).translations[:, 0], kc.sample(t).translations[:, 0]), start
        rr = r.reverse()
        assert np.array_equal(rr.sample(t).translations, kc.sample(t).translations)
        assert np.array_equal(rr.sample(kc.end).translations[0], [2, 0, 0])


def test_reverse_every_interpolant_at_and_between_keys(keys):
    s = keys.start + keys.end
    t = np.unique(np.concatenate([keys.frame_times, np.linspace(keys.start, keys.end, 29)]))  # keys included
    rk = keys.reverse()
    for j in ("LeftHand", "Head", "Neck"):
        k = keys.skeleton.index(j)
        assert same_rot(rk.sample(s - t).rotations[:, k], keys.sample(t).rotations[:, k], 1e-12), j
    assert np.allclose(rk.sample(s - t).translations, keys.sample(t).translations, atol=1e-12)


@pytest.mark.parametrize("fps", [7, 10, 30, 33.3])
def test_to_frames_and_resample_end_on_the_last_pose(fps):
    sk = humanoid()
    h = sk.index("Head")
    end_q = quat.from_axis_angle([0, 1, 0], 1.0)
    kk = KeyframeClip(sk, {"Head": Track([0, 1.05], [[1, 0, 0, 0], end_q])})
    for f in (kk.to_frames(fps), kk.resample(fps)):
        assert f.end >= kk.end - 1e-12 and f.end < kk.end + 1 / fps
        assert same_rot(f.rotations[-1, h], end_q, 1e-12)
    dense = kk.to_frames(20)  # a FrameClip resampled to a rate that does not divide its duration
    r = dense.resample(fps)
    assert same_rot(r.rotations[-1, h], dense.rotations[-1, h], 1e-12)
    both = concatenate([kk, kk], fps=fps)
    assert same_rot(both.rotations[-1, h], end_q, 1e-12)


def test_crossfade_ends_on_b_last_pose(rng):
    from quatrig.anim import crossfade

    sk = humanoid()
    a = KeyframeClip(sk, {"Head": Track([0, 1.0], quat.random(2, rng))})
    b = KeyframeClip(sk, {"Head": Track([0, 1.05], quat.random(2, rng))})
    x = crossfade(a, b, 0.3, fps=10)
    h = sk.index("Head")
    assert same_rot(x.rotations[-1, h], b.sample(b.end).rotations[h], 1e-12)


def test_timeline_to_clip_ends_on_the_final_pose():
    from quatrig.anim import Timeline

    sk = humanoid()
    tl = Timeline(sk, fps=10).move("Head", 0, 1.05, axis=[0, 1, 0], angle=1.0, easing="linear")
    clip = tl.to_clip()
    assert same_rot(clip.rotations[-1, sk.index("Head")], quat.from_axis_angle([0, 1, 0], 1.0), 1e-12)
    assert len(clip) == len(tl.to_clip(10)) == 12


def test_stacked_times_keep_their_shape(frames, keys):
    from quatrig.anim import Timeline

    t = np.array([[0.6, 0.9, 1.2], [1.5, 1.7, 1.9]])
    tl = Timeline(frames.skeleton).move("Head", 0.5, 1, axis=[0, 1, 0], angle=1.0)
    for clip in (frames, keys, tl.to_clip(), tl):
        p = clip.sample(t)
        assert p.rotations.shape == (2, 3, 31, 4) and p.translations.shape == (2, 3, 31, 3)
        flat = clip.sample(t.ravel())
        assert np.array_equal(p.rotations.reshape(6, 31, 4), flat.rotations)
        assert np.array_equal(p.translations.reshape(6, 31, 3), flat.translations)
        if not isinstance(clip, Timeline):
            assert clip.world_positions(t).shape == (2, 3, 31, 3)
            assert clip.sample(t, loop=True).rotations.shape == (2, 3, 31, 4)


def test_loop_period_is_the_duration_and_end_wraps_to_start(frames, keys):
    for clip in (frames, keys):
        start = clip.sample(clip.start)
        at_end = clip.sample(clip.end, loop=True)
        assert np.array_equal(at_end.rotations, start.rotations) and np.array_equal(at_end.translations,
                                                                                   start.translations)  # fmt: skip
        assert np.array_equal(clip.sample(clip.end).rotations, clip.sample(clip.end + 5).rotations)  # clamps
        just_before = clip.sample(clip.end - 1e-9, loop=True).rotations
        assert same_rot(just_before, clip.sample(clip.end).rotations, 1e-6)


def test_frame_clip_makes_signs_continuous():
    from quatrig.figures import humanoid

    sk = humanoid()
    rot = np.tile(sk.rest_rotations, (6, 1, 1))
    rot[1::2] *= -1  # the same rotations, alternating hemispheres
    clip = FrameClip(sk, rot, fps=30)
    d = np.einsum("fji,fji->fj", clip.rotations[1:], clip.rotations[:-1])
    assert np.all(d > 0)
    assert np.allclose(np.abs(np.sum(clip.rotations * rot, axis=-1)), 1)
