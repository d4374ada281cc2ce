"""Keyframe reduction: the world-position bound holds at every original frame."""

import numpy as np
import pytest

import quatrig
from quatrig import quat
from quatrig.anim import FrameClip, KeyframeClip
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
    assert red.reduction.ratio < 1.0
