"""Blends, weighted sums, masks, crossfades and additive layers."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quatrig import quat
from quatrig.anim import (
    FrameClip,
    add_layer,
    additive_clip,
    blend,
    blend_many,
    crossfade,
    difference,
    joint_mask,
    layer,
    upper_body_mask,
)
from quatrig.figures import humanoid
from quatrig.skeleton import Pose


def same_rot(a, b, atol=1e-9):
    return np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1) < atol)


def random_pose(rng, shape=()):
    sk = humanoid()
    return Pose(quat.random(shape + (31,), rng), sk.offsets + rng.normal(scale=0.01, size=shape + (31, 3)))


def test_weights_zero_and_one_return_inputs(rng):
    a, b = random_pose(rng, (5,)), random_pose(rng, (5,))
    for w, p in ((0.0, a), (1.0, b)):
        out = blend(a, b, w)
        assert np.array_equal(out.rotations, p.rotations) and np.array_equal(out.translations, p.translations)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 1000), st.floats(0, 1))
def test_blend_is_per_joint_slerp(seed, w):
    rng = np.random.default_rng(seed)
    a, b = random_pose(rng), random_pose(rng)
    out = blend(a, b, w)
    assert same_rot(out.rotations, quat.slerp(a.rotations, b.rotations, w), 1e-9)
    assert np.allclose(out.translations, (1 - w) * a.translations + w * b.translations)


def test_mask_limits_blend_to_upper_body(rng):
    sk = humanoid()
    a, b = random_pose(rng), random_pose(rng)
    m = upper_body_mask(sk)
    out = blend(a, b, 1.0, mask=m)
    up = np.array(sk.subtree("Spine"))
    low = np.setdiff1d(np.arange(31), up)
    assert np.array_equal(out.rotations[up], b.rotations[up]) and np.array_equal(out.rotations[low], a.rotations[low])
    assert joint_mask(sk, ["Spine"], exclude=["LeftShoulder"]).sum() == len(up) - 7


def test_blend_many_hemisphere_consistent(rng):
    a = random_pose(rng)
    neg = Pose(-a.rotations, a.translations)
    out = blend_many([a, neg, a], [0.2, 0.5, 0.3])
    assert same_rot(out.rotations, a.rotations, 1e-12)  # -q is the same rotation, no cancellation
    b = random_pose(rng)
    two = blend_many([a, b], [1, 3])
    half = quat.normalize(0.25 * a.rotations + 0.75 * np.where(np.sum(a.rotations * b.rotations, -1, keepdims=True) < 0,
                                                                -b.rotations, b.rotations))  # fmt: skip
    assert same_rot(two.rotations, half)
    assert np.allclose(two.translations, 0.25 * a.translations + 0.75 * b.translations)
    per_joint = blend_many([a, b], np.stack([np.zeros(31), np.ones(31)]))
    assert same_rot(per_joint.rotations, b.rotations)


def test_additive_order_and_weights(rng):
    ref, pose, base = random_pose(rng), random_pose(rng), random_pose(rng)
    d = difference(pose, ref)
    assert same_rot(quat.mul(ref.rotations, d.rotations), pose.rotations)  # pose = ref · delta
    full = add_layer(base, d, 1.0)
    assert same_rot(full.rotations, quat.mul(base.rotations, d.rotations))
    assert np.allclose(full.translations, base.translations + pose.translations - ref.translations)
    none = add_layer(base, d, 0.0)
    assert same_rot(none.rotations, base.rotations) and np.allclose(none.translations, base.translations)
    half = add_layer(base, d, 0.5)
    ident = np.broadcast_to([1.0, 0, 0, 0], d.rotations.shape)
    assert same_rot(half.rotations, quat.mul(base.rotations, quat.slerp(ident, d.rotations, 0.5)))
    assert same_rot(add_layer(ref, d).rotations, pose.rotations)


def _clip(rng, n=30, fps=30):
    sk = humanoid()
    rot = quat.unroll(quat.normalize(np.cumsum(rng.normal(scale=0.05, size=(n, 31, 4)), axis=0) + [1, 0, 0, 0]))
    return FrameClip(sk, rot, fps=fps)


def test_crossfade(rng):
    a, b = _clip(rng), _clip(rng)
    x = crossfade(a, b, 0.5)
    assert np.isclose(x.duration, a.duration + b.duration - 0.5)
    fade_start = a.duration - 0.5
    early = x.frame_times < fade_start - 1e-9
    late = x.frame_times > a.duration + 1e-9
    assert same_rot(x.rotations[early], a.sample(x.frame_times[early]).rotations)
    assert same_rot(x.rotations[late], b.sample(x.frame_times[late] - fade_start).rotations)
    assert np.all(np.sum(x.rotations[1:] * x.rotations[:-1], axis=-1) >= 0)
    # the fade region: slerp from A to B by the eased weight
    from quatrig.anim import ease

    mid = ~early & ~late
    assert mid.sum() >= 14
    tm = x.frame_times[mid]
    w = ease("smoothstep", np.clip((tm - fade_start) / 0.5, 0, 1))
    pa, pb = a.sample(tm), b.sample(tm - fade_start)
    expect = quat.slerp(pa.rotations, pb.rotations, w[:, None])
    assert same_rot(x.rotations[mid], expect, 1e-9)
    assert np.allclose(x.translations[mid], pa.translations + (pb.translations - pa.translations) * w[:, None, None])
    assert not same_rot(x.rotations[mid][1:-1], pa.rotations[1:-1], 1e-6)  # it really blends


def test_layer_clip(rng):
    base, extra = _clip(rng), _clip(rng)
    add = additive_clip(extra)
    assert same_rot(add.rotations[0], np.broadcast_to([1.0, 0, 0, 0], (31, 4)))
    out = layer(base, add, 1.0)
    expect = quat.mul(base.rotations, quat.mul(quat.conj(extra.rotations[:1]), extra.rotations))
    assert same_rot(out.rotations, expect)
    assert same_rot(layer(base, add, 0.0).rotations, base.rotations)


def test_bad_inputs(rng):
    from quatrig.errors import QuatrigError

    a = random_pose(rng)
    with pytest.raises(QuatrigError):
        blend(a, random_pose(rng, (2,)), 0.5)
    with pytest.raises(QuatrigError):
        blend_many([a, a], [0, 0])


def test_crossfade_layer_and_reduce_keep_the_meshes():
    from quatrig.anim import additive_clip, crossfade, layer
    from quatrig.mesh import body_mesh

    sk = humanoid()
    body = (body_mesh(sk),)
    a = FrameClip(sk, np.tile(sk.rest_rotations, (31, 1, 1)), fps=30, meshes=body)
    assert crossfade(a, a, 0.2).meshes == body
    assert layer(a, additive_clip(a)).meshes == body
    assert a.reduce(0.01).meshes == body
