"""Skeleton.fk through the numba kernel and the numpy path: same answers, broadcasting, out=, layouts.

Independent truth: a recursive seed-style FK (one frame, one bone at a time, plain Python floats).
"""

import math

import numpy as np
import pytest

from quatrig import Pose, Skeleton, SkeletonError, WorldPose, _kernels
from quatrig import quat as Q
from quatrig.figures import humanoid

pytestmark = pytest.mark.skipif(not _kernels.numba_enabled(), reason="numba not installed or disabled")

SK = humanoid()
J = len(SK)
F = 2 * math.ceil(_kernels.NUMBA_THRESHOLD / J)  # frames enough for the numba path


# ---------------------------------------------------------------- the seed's recursive FK, plain Python
def _qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _qrot(q, v):
    w, x, y, z = _qmul(_qmul(q, (0.0, *v)), (q[0], -q[1], -q[2], -q[3]))
    return (x, y, z)


def seed_fk_frame(parents, rot, trans):
    """World rotations and positions of one frame by recursion from each root."""
    children = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    out_q = [None] * len(parents)
    out_p = [None] * len(parents)

    def visit(j, parent_q, parent_pos):
        off = _qrot(parent_q, tuple(trans[j]))
        out_p[j] = tuple(parent_pos[k] + off[k] for k in range(3))
        out_q[j] = _qmul(parent_q, tuple(rot[j]))
        for c in children[j]:
            visit(c, out_q[j], out_p[j])

    for j, p in enumerate(parents):
        if p < 0:
            visit(j, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return np.array(out_q), np.array(out_p)


def numpy_fk(monkeypatch, sk, *args, **kw):
    with monkeypatch.context() as m:
        m.setenv("QUATRIG_NUMBA", "0")
        m.setattr(_kernels, "run", lambda *a: pytest.fail("numba kernel ran with QUATRIG_NUMBA=0"))
        return sk.fk(*args, **kw)


def assert_same(a: WorldPose, b: WorldPose, atol=1e-15):
    assert a.rotations.shape == b.rotations.shape and a.positions.shape == b.positions.shape
    np.testing.assert_allclose(a.rotations, b.rotations, rtol=0, atol=atol)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=atol * 4)


def random_pose(rng, frames, sk=SK, root_motion=True):
    rot = Q.random((frames, len(sk)), rng)
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    if root_motion:
        trans[:, sk.roots] += rng.normal(size=(frames, len(sk.roots), 3))
    return rot, trans


# ---------------------------------------------------------------- same answers
def test_numba_equals_numpy_path(rng, monkeypatch, calls):
    rot, trans = random_pose(rng, F)
    got = SK.fk(rot, trans)
    assert calls == ["fk"]
    assert_same(got, numpy_fk(monkeypatch, SK, rot, trans))


def test_numba_matches_recursive_seed_reference(rng, calls):
    rot, trans = random_pose(rng, F)
    got = SK.fk(rot, trans)
    assert calls == ["fk"]
    for f in (0, 1, F // 2, F - 1):
        wq, wp = seed_fk_frame(SK.parents.tolist(), rot[f].tolist(), trans[f].tolist())
        np.testing.assert_allclose(got.rotations[f], wq, rtol=0, atol=1e-14)
        np.testing.assert_allclose(got.positions[f], wp, rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_forests_numba_equals_numpy_and_reference(monkeypatch, calls, seed):
    r = np.random.default_rng(seed)
    n = int(r.integers(2, 60))
    parents = [-1] + [int(r.integers(-1, j)) for j in range(1, n)]  # several roots possible
    order = r.permutation(n)  # given in a shuffled order: stored parents-first
    inv = np.argsort(order)
    sk = Skeleton([f"j{order[k]}" for k in range(n)], [-1 if parents[order[k]] < 0 else int(inv[parents[order[k]]])
                                                       for k in range(n)], r.normal(size=(n, 3)))  # fmt: skip
    frames = math.ceil(_kernels.NUMBA_THRESHOLD / n) + 3
    rot, trans = random_pose(r, frames, sk)
    got = sk.fk(rot, trans)
    assert calls == ["fk"]
    assert_same(got, numpy_fk(monkeypatch, sk, rot, trans), atol=1e-14)
    wq, wp = seed_fk_frame(sk.parents.tolist(), rot[-1].tolist(), trans[-1].tolist())
    np.testing.assert_allclose(got.rotations[-1], wq, rtol=0, atol=1e-13)
    np.testing.assert_allclose(got.positions[-1], wp, rtol=0, atol=1e-13)


def test_deep_chain_through_numba(monkeypatch, calls):
    n = 10_000  # one frame of a 10,000-joint chain is already above the threshold
    sk = Skeleton([f"j{k}" for k in range(n)], np.arange(n) - 1, np.tile([0.0, 0.01, 0.0], (n, 1)))
    rot = Q.from_axis_angle([0, 0, 1], np.full(n, 2 * np.pi / n))
    got = sk.fk(rot)
    assert calls == ["fk"]
    assert_same(got, numpy_fk(monkeypatch, sk, rot), atol=1e-12)
    # a full turn in n steps closes the chain into a circle: the tip comes back near the root
    assert np.linalg.norm(got.positions[-1] - got.positions[0]) < 0.02


# ---------------------------------------------------------------- broadcasting (no copies needed)
@pytest.mark.parametrize(
    "rot_shape, trans_shape",
    [
        ((F,), None),  # default rest offsets, shared by every frame
        ((F,), ()),  # one (J, 3) set of translations
        ((F,), (F,)),
        ((), (F,)),  # one pose, many translations
        ((2, F // 2), (F // 2,)),  # partial broadcast of the leading axes
        ((F // 2, 1), (1, 2)),
        ((2, 3, F // 6), (1, 1, 1)),
    ],
)
def test_broadcasting(rng, monkeypatch, calls, rot_shape, trans_shape):
    rot = Q.random(rot_shape + (J,), rng)
    trans = None if trans_shape is None else SK.offsets + rng.normal(size=trans_shape + (J, 3)) * 0.01
    got = SK.fk(rot, trans)
    lead = np.broadcast_shapes(rot_shape, () if trans_shape is None else trans_shape)
    assert got.rotations.shape == lead + (J, 4) and got.positions.shape == lead + (J, 3)
    assert calls == ["fk"]
    assert_same(got, numpy_fk(monkeypatch, SK, rot, trans))
    # and frame by frame, against the whole-batch answer
    rot_b = np.broadcast_to(rot, lead + (J, 4)).reshape(-1, J, 4)
    trans_b = np.broadcast_to(SK.offsets if trans is None else trans, lead + (J, 3)).reshape(-1, J, 3)
    k = rot_b.shape[0] - 1
    one = SK.fk(rot_b[k], trans_b[k])
    np.testing.assert_allclose(got.positions.reshape(-1, J, 3)[k], one.positions, rtol=0, atol=1e-15)


def test_default_offsets_are_passed_without_copying(rng, monkeypatch):
    rot = Q.random((F, J), rng)
    seen = {}

    def spy(name, parents, r, t, out_r, out_p):
        seen["trans_strides"] = t.strides
        seen["rot_shares"] = np.shares_memory(r, rot)
        return real(name, parents, r, t, out_r, out_p)

    real = _kernels.run
    monkeypatch.setattr(_kernels, "run", spy)
    SK.fk(rot)
    assert seen["trans_strides"][0] == 0  # a broadcast view of the (J, 3) offsets
    assert seen["rot_shares"]  # the caller's rotations, not a copy


# ---------------------------------------------------------------- layouts and dtypes of the input
@pytest.mark.parametrize("layout", ["strided", "reversed", "fortran", "swapped"])
def test_non_contiguous_inputs(rng, calls, layout):
    rot, trans = random_pose(rng, F)
    want = SK.fk(rot, trans)
    if layout == "strided":
        big_r, big_t = np.empty((2 * F, J, 4)), np.empty((2 * F, J, 3))
        big_r[1::2], big_t[1::2] = rot, trans
        r, t = big_r[1::2], big_t[1::2]
    elif layout == "reversed":
        r, t = np.ascontiguousarray(rot[::-1])[::-1], np.ascontiguousarray(trans[::-1])[::-1]
    elif layout == "fortran":
        r, t = np.asfortranarray(rot), np.asfortranarray(trans)
    else:  # frames as the last axis in memory
        r = np.ascontiguousarray(rot.transpose(1, 2, 0)).transpose(2, 0, 1)
        t = np.ascontiguousarray(trans.transpose(1, 2, 0)).transpose(2, 0, 1)
    assert not r.flags.c_contiguous
    got = SK.fk(r, t)
    assert np.array_equal(got.rotations, want.rotations) and np.array_equal(got.positions, want.positions)
    assert calls == ["fk", "fk"]


def test_float32_input_equals_float64_of_same_values(rng):
    rot, trans = random_pose(rng, F)
    r32, t32 = rot.astype(np.float32), trans.astype(np.float32)
    got = SK.fk(r32, t32)
    want = SK.fk(r32.astype(np.float64), t32.astype(np.float64))
    assert got.rotations.dtype == np.float64
    assert np.array_equal(got.rotations, want.rotations) and np.array_equal(got.positions, want.positions)


def test_pose_and_tuple_input(rng):
    rot, trans = random_pose(rng, F)
    want = SK.fk(rot, trans)
    for arg in (Pose(rot, trans), (rot, trans)):
        got = SK.fk(arg)
        assert np.array_equal(got.positions, want.positions)


# ---------------------------------------------------------------- out=
def test_out_is_written_in_place_and_returned(rng, monkeypatch, calls):
    rot, trans = random_pose(rng, F)
    out = WorldPose(np.full((F, J, 4), np.nan), np.full((F, J, 3), np.nan))
    res = SK.fk(rot, trans, out=out)
    assert res is out
    assert calls == ["fk"]
    assert_same(out, numpy_fk(monkeypatch, SK, rot, trans))


def test_out_with_stacked_leading_axes(rng):
    rot = Q.random((3, F // 3, J), rng)
    out = WorldPose(np.empty((3, F // 3, J, 4)), np.empty((3, F // 3, J, 3)))
    SK.fk(rot, out=out)
    want = SK.fk(rot)
    assert np.array_equal(out.rotations, want.rotations) and np.array_equal(out.positions, want.positions)


@pytest.mark.parametrize("kind", ["strided", "fortran", "float32", "tuple"])
def test_out_of_other_layouts_and_dtypes(rng, kind):
    rot, trans = random_pose(rng, F)
    want = SK.fk(rot, trans)
    if kind == "strided":
        out = WorldPose(np.zeros((2 * F, J, 4))[::2], np.zeros((F, J, 6))[:, :, ::2])
    elif kind == "fortran":
        out = WorldPose(np.zeros((F, J, 4), order="F"), np.zeros((F, J, 3), order="F"))
    elif kind == "float32":
        out = WorldPose(np.zeros((F, J, 4), np.float32), np.zeros((F, J, 3), np.float32))
    else:
        out = (np.zeros((F, J, 4)), np.zeros((F, J, 3)))
    assert SK.fk(rot, trans, out=out) is out
    tol = 1e-6 if kind == "float32" else 0
    np.testing.assert_allclose(out[0], want.rotations, rtol=0, atol=tol)
    np.testing.assert_allclose(out[1], want.positions, rtol=0, atol=tol)


def test_out_small_input_numpy_path(rng, calls):
    rot = Q.random((2, J), rng)
    out = WorldPose(np.empty((2, J, 4)), np.empty((2, J, 3)))
    assert SK.fk(rot, out=out) is out
    assert calls == []
    want = SK.fk(rot)
    assert np.array_equal(out.positions, want.positions)


@pytest.mark.parametrize(
    "out, match",
    [
        (WorldPose(np.empty((F, J, 4)), np.empty((F, J, 4))), "positions as an array of shape"),
        (WorldPose(np.empty((F - 1, J, 4)), np.empty((F - 1, J, 3))), "rotations as an array of shape"),
        (WorldPose(np.empty((F, J, 4), dtype=np.int64), np.empty((F, J, 3))), "float"),
        (WorldPose(np.broadcast_to(np.zeros(4), (F, J, 4)), np.empty((F, J, 3))), "read-only"),
        (np.empty((F, J, 4)), "WorldPose of two arrays"),
        (WorldPose([[0.0] * 4] * J, np.empty((F, J, 3))), "rotations as an array"),
    ],
)
def test_bad_out(rng, out, match):
    rot = Q.random((F, J), rng)
    with pytest.raises(SkeletonError, match=match):
        SK.fk(rot, out=out)


# ---------------------------------------------------------------- dispatch threshold and the forced numpy path
def test_dispatch_threshold_counts_joint_frames(rng, calls):
    below = _kernels.NUMBA_THRESHOLD // J  # below * J < threshold
    assert below * J < _kernels.NUMBA_THRESHOLD <= (below + 1) * J
    SK.fk(Q.random((below, J), rng))
    assert calls == []
    SK.fk(Q.random((below + 1, J), rng))
    assert calls == ["fk"]


def test_forced_numpy_path(rng, monkeypatch):
    rot, trans = random_pose(rng, F)
    got = numpy_fk(monkeypatch, SK, rot, trans)  # fails if a kernel runs
    wq, wp = seed_fk_frame(SK.parents.tolist(), rot[7].tolist(), trans[7].tolist())
    np.testing.assert_allclose(got.rotations[7], wq, rtol=0, atol=1e-14)
    np.testing.assert_allclose(got.positions[7], wp, rtol=0, atol=1e-14)


def test_empty_batch(calls):
    got = SK.fk(np.zeros((0, J, 4)))
    assert got.rotations.shape == (0, J, 4) and got.positions.shape == (0, J, 3)
