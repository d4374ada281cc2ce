"""Two-bone IK: law-of-cosines angles, reach, poles, hinge limits, degenerate input, batches."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quatrig import ik
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from quatrig.skeleton import Skeleton


def leg(l1=0.4, l2=0.3):
    return Skeleton(["hip", "knee", "foot"], [-1, 0, 1], [[0, 0, 0], [0, -l1, 0], [0, -l2, 0]])


def angle_at(p, a, b):
    u, v = a - p, b - p
    return math.acos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))


@pytest.mark.parametrize("d", [0.15, 0.3, 0.45, 0.6, 0.69])
def test_law_of_cosines(d):
    sk = leg()
    target = np.array([0.2, -0.5, 0.1])
    target = target / np.linalg.norm(target) * d
    r = ik.two_bone(sk, None, "foot", target, pole=[0, -0.3, 1.0])
    p = sk.world_positions(r)
    assert np.allclose(p[2], target, atol=1e-12)
    l1, l2 = 0.4, 0.3
    knee = math.acos((l1 * l1 + l2 * l2 - d * d) / (2 * l1 * l2))  # interior angle at the knee
    hip = math.acos((l1 * l1 + d * d - l2 * l2) / (2 * l1 * d))  # between thigh and hip→target
    assert angle_at(p[1], p[0], p[2]) == pytest.approx(knee, abs=1e-9)
    assert angle_at(p[0], p[1], p[2]) == pytest.approx(hip, abs=1e-9)
    assert np.linalg.norm(p[1] - p[0]) == pytest.approx(l1) and np.linalg.norm(p[2] - p[1]) == pytest.approx(l2)
    # the knee bends toward the pole: it lies on the pole's side of the hip→target line
    axis = target / d
    side = (p[1] - np.dot(p[1], axis) * axis) @ (np.array([0, -0.3, 1.0]) - np.dot([0, -0.3, 1.0], axis) * axis)
    assert side > 0


def test_unreachable_is_straight_toward_target():
    sk = leg()
    for target in ([3.0, 0.0, 0.0], [0.0, 0.0, -5.0], [1, -1, 1]):
        p = sk.world_positions(ik.two_bone(sk, None, "foot", target))
        u = np.asarray(target, float) / np.linalg.norm(target)
        assert np.allclose(p[1], 0.4 * u, atol=1e-9) and np.allclose(p[2], 0.7 * u, atol=1e-9)


def test_degenerate_target_and_pole_are_defined():
    sk = leg()
    straight = sk.rest_pose().rotations
    for target, pole in [([0, 0, 0], None), ([0, -0.7, 0], [0, -0.35, 0]), ([0, -0.2, 0], [0, -1.0, 0]),
                         ([0, -0.2, 0], None)]:  # fmt: skip
        r = ik.two_bone(sk, straight, "foot", target, pole)
        assert np.all(np.isfinite(r))
        p = sk.world_positions(r)
        assert np.linalg.norm(p[1] - p[0]) == pytest.approx(0.4) and np.linalg.norm(p[2] - p[1]) == pytest.approx(0.3)


def test_hinge_respected_and_untouched_joints_identical():
    sk = humanoid()
    rng = np.random.default_rng(1)
    base = sk.rest_pose((50,)).rotations
    hip = np.array([0.09, 0.9, 0.0])
    dirs = rng.normal(size=(50, 3)) * [0.3, 1.0, 0.5] + [0, -1.5, 0.3]
    targets = hip + dirs / np.linalg.norm(dirs, axis=1, keepdims=True) * rng.uniform(0.2, 0.8, (50, 1))
    r = ik.two_bone(sk, base, "LeftFoot", targets, pole=hip + [0, -0.4, 1.0])
    knee = sk.index("LeftLowerLeg")
    assert sk.limits.violations(r)[:, knee].max() < 1e-9  # a hinge, bent within 0..135°
    assert sk.limits.violations(r).max() < 1e-9  # and every other joint, every frame
    changed = {sk.index("LeftUpperLeg"), knee}
    others = [j for j in range(len(sk)) if j not in changed]
    assert np.array_equal(r[:, others], base[:, others])
    feet = sk.world_positions(r)[:, sk.index("LeftFoot")]
    reached = np.linalg.norm(feet - targets, axis=1)
    assert np.median(reached) < 1e-9  # the hip's cone limit stops a few targets short
    assert np.all(np.isfinite(r))


def test_limits_off_can_bend_backwards():
    sk = humanoid()
    behind = [0.6, 1.39, -0.25]  # the hand behind the shoulder line, elbow forced the wrong way
    on = ik.two_bone(sk, None, "LeftHand", behind, pole=[0.4, 1.4, -1.0])
    off = ik.two_bone(sk, None, "LeftHand", behind, pole=[0.4, 1.4, -1.0], limits=False)
    e = sk.index("LeftLowerArm")
    assert sk.limits.violations(off)[e] > 0.1 and sk.limits.violations(on)[e] < 1e-9


def test_soft_weight_twist_translations():
    sk = leg()
    t = [0.0, -0.69, 0.0]
    hard = sk.world_positions(ik.two_bone(sk, None, "foot", t))[2]
    soft = sk.world_positions(ik.two_bone(sk, None, "foot", t, soft=0.1))[2]
    assert np.linalg.norm(hard - t) < 1e-12 and 0 < np.linalg.norm(soft - t) < 0.05
    half = ik.two_bone(sk, None, "foot", [0.3, -0.3, 0.0], weight=0.0)
    assert np.allclose(half, sk.rest_pose().rotations)
    tw = ik.two_bone(sk, None, "foot", [0.3, -0.3, 0.0], pole=[0, 0, 1], twist=0.5)
    p = sk.world_positions(tw)
    assert np.allclose(p[2], [0.3, -0.3, 0.0], atol=1e-12)
    moved = np.zeros((3, 3))
    moved[0] = [1.0, 2.0, 3.0]
    trans = sk.offsets + moved
    r = ik.two_bone(sk, None, "foot", [1.2, 1.6, 3.0], translations=trans)
    assert np.allclose(sk.world_positions(r, trans)[2], [1.2, 1.6, 3.0], atol=1e-12)


def test_errors():
    sk = leg()
    with pytest.raises(QuatrigError, match="no parent"):
        ik.two_bone(sk, None, "knee", [0, 0, 0])
    with pytest.raises(QuatrigError, match="target"):
        ik.two_bone(sk, None, "foot", [0, 0])
    with pytest.raises(QuatrigError, match="soft"):
        ik.two_bone(sk, None, "foot", [0, 0, 0], soft=1.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_random_limbs_reach_or_straighten(seed):
    rng = np.random.default_rng(seed)
    l1, l2 = rng.uniform(0.1, 2.0, 2)
    sk = Skeleton(["r", "m", "e"], [-1, 0, 1], [[0, 0, 0], rng.normal(size=3) * 0 + [l1, 0, 0], [l2, 0, 0]])
    rot = np.asarray(ik._math.qnormalize(rng.normal(size=(20, 3, 4))))
    tgt = rng.normal(size=(20, 3)) * (l1 + l2)
    r = ik.two_bone(sk, rot, "e", tgt, pole=rng.normal(size=(20, 3)))
    p = sk.world_positions(r)
    d = np.linalg.norm(tgt, axis=1)
    reach = (d <= l1 + l2) & (d >= abs(l1 - l2))
    err = np.linalg.norm(p[:, 2] - tgt, axis=1)
    assert np.all(err[reach] < 1e-8 * (l1 + l2))
    far = d > l1 + l2
    assert np.allclose(err[far], d[far] - (l1 + l2), atol=1e-8)
    assert np.allclose(np.linalg.norm(p[:, 1] - p[:, 0], axis=1), l1)
    assert np.allclose(np.linalg.norm(p[:, 2] - p[:, 1], axis=1), l2)


def test_numba_and_numpy_paths_agree():
    import quatrig

    if not quatrig._kernels.numba_enabled():
        pytest.skip("numba not available")
    from quatrig.ik.two_bone import solve_two_bone

    sk = humanoid()
    rng = np.random.default_rng(7)
    n = 600
    rot = ik._math.qnormalize(rng.normal(size=(n, len(sk), 4)) * [1, 0.3, 0.3, 0.3])
    tg = rng.normal(size=(n, 3)) * 0.5 + [0.1, 0.3, 0]
    wr, wp = sk.fk(rot)
    e = sk.index("LeftFoot")
    for pole in (None, rng.normal(size=(n, 3))):
        for lim in (None, sk.limits):
            a = solve_two_bone(sk, rot, wr, wp, 0, e - 1, e, tg, pole, lim, 0.1, 0.2, numba=True)
            b = solve_two_bone(sk, rot, wr, wp, 0, e - 1, e, tg, pole, lim, 0.1, 0.2, numba=False)
            for x, y in zip(a, b, strict=True):
                assert np.allclose(np.abs(np.sum(x * y, axis=-1)), 1.0, atol=1e-12)


def test_named_mid_and_root_with_a_twist_bone_between():
    sk = Skeleton(["root", "twist", "mid", "end"], [-1, 0, 1, 2], [[0, 0, 0], [0, -0.2, 0], [0, -0.2, 0], [0, -0.3, 0]])
    rot = sk.rest_pose().rotations
    rot[1] = [np.cos(0.3), 0, np.sin(0.3), 0]  # the twist bone turns about the limb
    target = [0.2, -0.4, 0.25]
    r = ik.two_bone(sk, rot, "end", target, mid="mid", root="root")
    assert np.allclose(sk.world_positions(r)[3], target, atol=1e-12)
    assert np.array_equal(r[1], rot[1]) and np.array_equal(r[3], rot[3])
    with pytest.raises(QuatrigError, match="above"):
        ik.two_bone(sk, rot, "end", target, mid="root", root="mid")


def _batch(n=600, seed=11):
    sk = humanoid()
    rng = np.random.default_rng(seed)
    rot = ik._math.qnormalize(rng.normal(size=(n, len(sk), 4)) * [1, 0.3, 0.3, 0.3])
    tg = rng.normal(size=(n, 3)) * 0.5 + [0.1, 0.3, 0]
    pole = rng.normal(size=(n, 3))
    return sk, rot, tg, pole


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("kw", [{}, {"soft": 0.1, "twist": 0.2}, {"limits": False}, {"weight": 0.4}])
def test_out_equals_the_allocating_call(monkeypatch, numba, kw):
    monkeypatch.setenv("QUATRIG_NUMBA", "1" if numba else "0")
    sk, rot, tg, pole = _batch()
    want = ik.two_bone(sk, rot, "LeftFoot", tg, pole, **kw)
    buf = np.full_like(rot, np.nan)
    got = ik.two_bone(sk, rot, "LeftFoot", tg, pole, out=buf, **kw)
    assert got is buf and np.array_equal(buf, want)
    # one pose broadcast over the frames, into a reused buffer
    one = np.broadcast_to(sk.rest_rotations, rot.shape)
    assert np.array_equal(ik.two_bone(sk, one, "LeftFoot", tg, pole, out=buf, **kw),
                          ik.two_bone(sk, one, "LeftFoot", tg, pole, **kw))  # fmt: skip


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("kw", [{}, {"weight": 0.4}])
def test_out_may_be_the_rotations_themselves(monkeypatch, numba, kw):
    monkeypatch.setenv("QUATRIG_NUMBA", "1" if numba else "0")
    sk, rot, tg, pole = _batch()
    want = ik.two_bone(sk, rot, "LeftFoot", tg, pole, **kw)
    assert not np.array_equal(want, rot)
    work = rot.copy()
    assert ik.two_bone(sk, work, "LeftFoot", tg, pole, out=work, **kw) is work
    assert np.array_equal(work, want)


def test_out_is_checked():
    sk, rot, tg, pole = _batch(n=300)
    for bad, msg in [
        (np.empty((300, len(sk), 3)), "shape"),
        (np.empty((300, len(sk), 4), np.float32), "float64"),
        (np.broadcast_to(np.zeros(4), (300, len(sk), 4)), "writable"),
        (np.empty((len(sk), 4, 300)).transpose(2, 0, 1)[::1], None),  # strided but viewable as rows: fine
    ]:
        if msg is None:
            ik.two_bone(sk, rot, "LeftFoot", tg, out=bad)
            continue
        with pytest.raises(QuatrigError, match=msg):
            ik.two_bone(sk, rot, "LeftFoot", tg, out=bad)
    work = rot.copy()
    shifted = np.concatenate([work, work[:1]])  # overlaps the rotations one frame off
    with pytest.raises(QuatrigError, match="overlaps"):
        ik.two_bone(sk, shifted[:-1], "LeftFoot", tg, out=shifted[1:])


def test_numba_and_numpy_give_the_same_two_bone(monkeypatch):
    sk, rot, tg, pole = _batch()
    for kw in ({}, {"soft": 0.1, "twist": 0.3}, {"limits": False}):
        monkeypatch.setenv("QUATRIG_NUMBA", "0")
        b = ik.two_bone(sk, rot, "LeftFoot", tg, pole, **kw)
        monkeypatch.setenv("QUATRIG_NUMBA", "1")
        a = ik.two_bone(sk, rot, "LeftFoot", tg, pole, **kw)
        assert np.allclose(np.abs(np.sum(a * b, axis=-1)), 1.0, atol=1e-12)


@pytest.mark.parametrize("numba", [True, False])
def test_bad_rotations_in_a_big_batch_are_reported(monkeypatch, numba):
    import quatrig

    monkeypatch.setenv("QUATRIG_NUMBA", "1" if numba else "0")
    if numba and quatrig._kernels.numba_enabled():  # imported: validation takes the one-pass kernel
        q = ik._math.qnormalize(np.random.default_rng(0).normal(size=(5000, 4)))
        lo, hi, total = ik._kernels.norm2_range(q)
        assert abs(lo - 1) < 1e-12 and abs(hi - 1) < 1e-12 and abs(total - 5000) < 1e-8
        q[4321, 1] = np.inf
        assert not np.isfinite(ik._kernels.norm2_range(q)[2])
    sk, rot, tg, _ = _batch(n=2000)
    bad = rot.copy()
    bad[1234, 7, 2] = np.nan
    with pytest.raises(QuatrigError, match="NaN"):
        ik.two_bone(sk, bad, "LeftFoot", tg)
    bad[1234, 7] = 0.0
    with pytest.raises(QuatrigError, match="zero"):
        ik.two_bone(sk, bad, "LeftFoot", tg)
    scaled = rot.copy()
    scaled[55, 3] *= 3.0  # non-unit: normalized, as if given unit
    fixed = rot.copy()
    assert np.allclose(ik.two_bone(sk, scaled, "LeftFoot", tg), ik.two_bone(sk, fixed, "LeftFoot", tg), atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.sampled_from([1, 7, 300]),
    nj=st.integers(3, 9),
    pole=st.booleans(),
)
def test_out_and_in_place_on_random_trees(seed, n, nj, pole):
    rng = np.random.default_rng(seed)
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, nj)]
    sk = Skeleton([f"j{j}" for j in range(nj)], parents, rng.normal(size=(nj, 3)))
    deep = [j for j in range(nj) if len(sk.ancestors(j)) >= 2]
    if not deep:
        parents[2] = 1
        parents[1] = 0
        sk = Skeleton([f"j{j}" for j in range(nj)], parents, rng.normal(size=(nj, 3)))
        deep = [2]
    end = int(rng.choice(deep))
    rot = ik._math.qnormalize(rng.normal(size=(n, nj, 4)))
    tg = rng.normal(size=(n, 3)) * 2
    pl = rng.normal(size=(n, 3)) if pole else None
    want = ik.two_bone(sk, rot, end, tg, pl)
    buf = np.full((n, nj, 4), np.nan)
    assert ik.two_bone(sk, rot, end, tg, pl, out=buf) is buf and np.array_equal(buf, want)
    work = rot.copy()
    ik.two_bone(sk, work, end, tg, pl, out=work)
    assert np.array_equal(work, want)
    moved = [int(sk.parents[end]), int(sk.parents[sk.parents[end]])]
    others = [j for j in range(nj) if j not in moved]
    assert np.array_equal(want[:, others], rot[:, others])
