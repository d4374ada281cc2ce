"""Keyframe reduction: the world-position bound holds at every original frame."""

import numpy as np
import pytest

import quatrig
from quatrig import quat
from quatrig.anim import FrameClip, KeyframeClip, Track
from quatrig.anim.demos import wave
from quatrig.anim.reduce import decimate
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from support import corpus_files


def _check(clip, tol):
    red = clip.reduce(tol)
    assert isinstance(red, KeyframeClip)
    t = clip.frame_times
    err = np.linalg.norm(red.world_positions(t) - clip.world_positions(t), axis=-1)
    assert err.max() <= tol * (1 + 1e-9)
    st = red.reduction
    assert st.keys_after == red.n_keys and np.isclose(st.ratio, st.keys_after / st.keys_before)
    assert np.isclose(st.max_error, err.max()) and red.metadata["reduction"] is st
    return red


def test_generated_clip_bound_and_ratio(rng):
    sk = humanoid()
    n = 120
    t = np.arange(n) / 30
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    for j in range(1, 31):
        axis = rng.normal(size=3)
        rot[:, j] = quat.from_axis_angle(axis, 0.4 * np.sin(2 * np.pi * (0.3 + 0.2 * rng.random()) * t + j))
    trans = np.broadcast_to(sk.offsets, (n, 31, 3)).copy()
    trans[:, 0, 2] = 0.5 * t
    clip = FrameClip(sk, rot, trans, fps=30)
    loose, tight = _check(clip, 0.01), _check(clip, 0.0005)
    assert loose.reduction.ratio < tight.reduction.ratio < 1
    assert loose.reduction.ratio < 0.5


def test_demo_reduces_a_lot():
    red = _check(wave(), 0.002)
    assert red.reduction.ratio < 0.1


def test_constant_clip_keeps_almost_nothing():
    sk = humanoid()
    clip = FrameClip(sk, np.tile(sk.rest_rotations, (50, 1, 1)))
    red = _check(clip, 1e-6)
    assert red.n_keys == 0


def test_decimate_line_and_bad_tolerance():
    t = np.linspace(0, 1, 50)
    assert list(decimate(t, np.outer(t, [1, 2, 3]), 1e-9, False)) == [0, 49]
    with pytest.raises(QuatrigError):
        wave().reduce(0)


BVH = corpus_files("bvh")


@pytest.mark.skipif(not BVH, reason="corpus BVH files absent")
def test_real_bvh_bound_at_every_original_frame():
    # a mid-sized file from the corpus: every joint within tolerance at every frame
    sizes = sorted((p.stat().st_size, p) for p in BVH if 20_000 < p.stat().st_size < 400_000)
    if not sizes:
        pytest.skip("no mid-sized BVH in the corpus")
    path = sizes[len(sizes) // 2][1]
    try:
        clip = quatrig.load(path)
    except (NotImplementedError, ImportError) as e:  # pragma: no cover - reader not there yet
        pytest.skip(f"BVH reader unavailable: {e}")
    height = np.ptp(clip.world_positions()[..., 1])
    tol = 0.002 * height  # ~3.5 mm on a 1.75 m figure
    red = _check(clip, tol)
    assert red.reduction.ratio < 0.8  # of the channels the file stores
    t = clip.frame_times  # the bound at every original frame, every joint
    assert np.linalg.norm(red.world_positions(t) - clip.world_positions(), axis=-1).max() <= tol


def _rdp_reference(times, values, tol, rotation):
    """Plain recursive Ramer–Douglas–Peucker (the textbook form), the oracle for the vectorized one."""
    keep = {0, len(times) - 1}

    def err(i, j, k):
        u = (times[k] - times[i]) / (times[j] - times[i])
        if rotation:
            est = quat.slerp(values[i], values[j], u)
            return quat.angle(est, values[k])
        return np.linalg.norm(values[i] + (values[j] - values[i]) * u - values[k])

    def rec(i, j):
        if j - i < 2:
            return
        e = [err(i, j, k) for k in range(i + 1, j)]
        k = int(np.argmax(e))
        if e[k] > tol:
            keep.add(i + 1 + k)
            rec(i, i + 1 + k)
            rec(i + 1 + k, j)

    rec(0, len(times) - 1)
    return sorted(keep)


@pytest.mark.parametrize("rotation", [False, True])
def test_vectorized_decimate_equals_textbook_rdp(rng, rotation):
    from quatrig.anim.reduce import decimate_many

    t = np.cumsum(rng.uniform(0.01, 0.05, 80))
    chans = []
    for _ in range(4):
        if rotation:
            v = quat.unroll(quat.normalize(np.cumsum(rng.normal(scale=0.05, size=(80, 4)), axis=0) + [3, 0, 0, 0]))
        else:
            v = np.cumsum(rng.normal(size=(80, 3)), axis=0)
        chans.append(v)
    tols = np.array([0.01, 0.03, 0.1, 0.3]) * (0.3 if rotation else 3)
    got = decimate_many(t, np.stack(chans), tols, rotation)
    for n in range(4):
        assert list(np.flatnonzero(got[n])) == _rdp_reference(t, chans[n], tols[n], rotation)
        assert list(decimate(t, chans[n], tols[n], rotation)) == _rdp_reference(t, chans[n], tols[n], rotation)


def test_held_pose_splits_once_per_segment():
    # a plateau of equal errors must not keep every tied sample
    t = np.arange(20.0)
    v = np.zeros((20, 3))
    v[5:15, 1] = 1.0
    assert len(decimate(t, v, 0.1, False)) <= 6


def test_keyframe_clip_bound_holds_between_keys():
    sk = humanoid()
    q = quat.from_axis_angle([0, 0, 1], np.array([0, 1.5, 0.0, 1.5]))
    kc = KeyframeClip(sk, {"LeftUpperArm": Track([0, 1, 2, 3], q, "cubic")})
    from quatrig.anim.reduce import check_times

    red = kc.reduce(0.01)
    ct = check_times(kc)
    assert len(ct) >= 91 and np.all(np.isin(kc.frame_times, ct))  # ≥ 30 fps and every key
    err = np.linalg.norm(red.world_positions(ct) - kc.world_positions(ct), axis=-1)
    assert err.max() <= 0.01 and np.isclose(red.reduction.max_error, err.max())
    t = np.linspace(0, 3, 1201)  # between the check samples too (linear vs the cubic curve: small)
    assert np.linalg.norm(red.world_positions(t) - kc.world_positions(t), axis=-1).max() <= 0.012
    assert red.reduction.keys_before == kc.n_keys == 4


def test_tiny_rotation_on_huge_chain_is_kept():
    from quatrig.skeleton import Skeleton

    sk = Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1e6, 0], [0, 1e6, 0]])
    n = 50
    rot = np.tile([1.0, 0, 0, 0], (n, 3, 1))
    rot[:, 0] = quat.from_axis_angle([0, 0, 1], 3e-8 * np.sin(np.linspace(0, 6, n)))
    clip = FrameClip(sk, rot, fps=30)
    assert np.ptp(clip.world_positions()[:, 2, 0]) > 0.1  # the tip moves 12 cm
    red = _check(clip, 0.01)
    assert 0 in red.rotation_tracks and len(red.rotation_tracks[0]) > 2


def test_ratio_counts_the_source_channels():
    sk = humanoid()
    n = 60
    t = np.arange(n) / 30
    rot = np.tile(sk.rest_rotations, (n, 1, 1))
    rot[:, sk.index("LeftUpperArm")] = quat.from_axis_angle([0, 0, 1], np.sin(t))
    trans = np.broadcast_to(sk.offsets, (n, 31, 3)).copy()
    clip = FrameClip(sk, rot, trans, fps=30)
    joints = int(np.sum(~sk.end_sites))  # every joint's rotation but end sites', as BVH stores them
    assert _check(clip, 0.001).reduction.keys_before == n * joints
    trans[:, 0, 2] = t  # the root translates: its translation channel counts too
    clip = FrameClip(sk, rot, trans, fps=30)
    assert _check(clip, 0.001).reduction.keys_before == n * (joints + 1)


def test_upward_refinement_keeps_no_more_keys(rng):
    from quatrig.anim.reduce import reduce_clip

    clip = wave()
    plain, refined = reduce_clip(clip, 0.002, refine=0), reduce_clip(clip, 0.002)
    assert refined.n_keys <= plain.n_keys and refined.reduction.max_error <= 0.002
