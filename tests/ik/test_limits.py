"""Joint limits: swing-twist cones, hinges, fixed joints; clamp and violations; human ranges on real rigs."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import quatrig
from quatrig import ik
from quatrig.errors import QuatrigError, SkeletonError
from quatrig.figures import humanoid
from quatrig.skeleton import Skeleton
from support import corpus_files


def chain3():
    return Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 0, 0]])


def sp(rotvec):
    """scipy rotation vector → (w, x, y, z)."""
    x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
    return np.array([w, x, y, z])


def test_hinge_violation_is_angle_outside_range():
    sk = chain3()
    lim = ik.Limits(sk, {"b": ik.hinge([0, 0, 1], 0.0, 1.0)})
    rot = np.tile([1.0, 0, 0, 0], (4, 3, 1))
    rot[0, 1] = sp([0, 0, 0.5])  # inside
    rot[1, 1] = sp([0, 0, 1.3])  # 0.3 past hi
    rot[2, 1] = sp([0, 0, -0.2])  # 0.2 below lo
    rot[3, 1] = sp([0.4, 0, 0])  # off-axis by 0.4
    v = lim.violations(rot)[:, 1]
    assert v == pytest.approx([0.0, 0.3, 0.2, 0.4], abs=1e-9)
    c = lim.clamp(rot)
    assert np.array_equal(c[0], rot[0])  # allowed rotations come back bit for bit
    assert lim.violations(c).max() == 0.0
    assert np.allclose(Rotation.from_quat(c[1, 1][[1, 2, 3, 0]]).as_rotvec(), [0, 0, 1.0])
    assert np.allclose(Rotation.from_quat(c[3, 1][[1, 2, 3, 0]]).as_rotvec(), [0, 0, 0], atol=1e-12)


def test_cone_swing_and_twist_split_against_scipy():
    sk = chain3()
    lim = ik.Limits(sk, {"b": ik.cone(0.5, twist=(-0.2, 0.3))})  # axis = bone direction +X
    # swing 0.8 about z (bone tilts 0.8 rad), twist 0.1 about x: swing must come back to 0.5
    q = ik._math.qmul(sp([0, 0, 0.8]), sp([0.1, 0, 0]))
    rot = np.tile([1.0, 0, 0, 0], (3, 1))
    rot[1] = q
    c = lim.clamp(rot)[1]
    bone = Rotation.from_quat(c[[1, 2, 3, 0]]).apply([1, 0, 0])
    assert math.acos(np.clip(bone[0], -1, 1)) == pytest.approx(0.5, abs=1e-9)
    twist_after = ik._math.qmul(ik._math.qconj(sp([0, 0, 0.5])), c)
    assert np.allclose(twist_after, sp([0.1, 0, 0]), atol=1e-9)
    assert lim.violations(rot)[1] == pytest.approx(0.3, abs=1e-9)
    # twist out of range only
    rot[1] = sp([0.6, 0, 0])
    assert lim.violations(rot)[1] == pytest.approx(0.3, abs=1e-9)
    assert np.allclose(lim.clamp(rot)[1], sp([0.3, 0, 0]))


def test_elliptical_cone_and_center():
    sk = chain3()
    lim = ik.Limits(sk, {"b": ik.cone((0.2, 0.6), axis=[1, 0, 0], ref=[0, 1, 0])})  # u = y, v = z
    rot = np.tile([1.0, 0, 0, 0], (3, 1))
    rot[1] = sp([0, 0, 0.5])  # swing about v = z: inside 0.6
    assert lim.violations(rot)[1] == 0.0
    rot[1] = sp([0, 0.5, 0])  # about u = y: outside 0.2
    assert lim.violations(rot)[1] == pytest.approx(0.3, abs=1e-9)
    lean = ik.Limits(sk, {"b": ik.cone(0.2, axis=[1, 0, 0], ref=[0, 1, 0], center=(0.0, 0.5))})
    rot[1] = sp([0, 0, 0.6])
    assert lean.violations(rot)[1] == 0.0
    rot[1] = sp([0, 0, 0.0])
    assert lean.violations(rot)[1] == pytest.approx(0.3, abs=1e-9)


def test_fixed_and_rest_relative():
    rest = np.array([[1.0, 0, 0, 0], sp([0, 0, 1.0]), [1.0, 0, 0, 0]])
    sk = Skeleton(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [1, 0, 0], [1, 0, 0]], rest_rotations=rest)
    lim = ik.Limits(sk, {"b": ik.fixed(), "c": ik.hinge([0, 0, 1], -0.1, 0.1)})
    rot = sk.rest_pose().rotations
    assert lim.violations(rot).max() == 0.0  # the rest pose is allowed (limits are on rest⁻¹·r)
    rot[1] = sp([0, 0, 1.4])
    assert lim.violations(rot)[1] == pytest.approx(0.4, abs=1e-9)
    assert np.allclose(lim.clamp(rot)[1], rest[1])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_clamp_is_inside_idempotent_and_no_farther_than_needed(seed):
    sk = humanoid()
    lim = sk.limits
    rng = np.random.default_rng(seed)
    rot = quatrig.quat.random((8, len(sk)), rng=rng)
    c = lim.clamp(rot)
    assert lim.violations(c).max() < 1e-7
    assert np.array_equal(lim.clamp(c), c) or np.allclose(lim.clamp(c), c, atol=1e-9)
    free = [j for j in range(len(sk)) if lim.kind[j] == 0]
    assert np.array_equal(c[:, free], rot[:, free])
    assert np.all(np.isfinite(c))


def test_errors():
    sk = chain3()
    with pytest.raises(QuatrigError, match="half_angle"):
        ik.cone(0.0)
    with pytest.raises(QuatrigError, match="hinge range"):
        ik.hinge([0, 0, 1], 1.0, 0.0)
    with pytest.raises(QuatrigError, match="no joint"):
        ik.Limits(sk, {"zz": ik.fixed()})
    with pytest.raises(QuatrigError, match="shape"):
        ik.Limits(sk, {}).clamp(np.zeros((2, 4)))
    other = ik.Limits(humanoid(), {})
    with pytest.raises(SkeletonError, match="another skeleton"):
        sk.replace(limits=other)


def test_skeleton_carries_limits():
    sk = humanoid()
    assert isinstance(sk.limits, ik.Limits)
    assert sk.limits["LeftLowerArm"].kind == "hinge" and sk.limits["RightLowerLeg"].kind == "hinge"
    assert sk.limits["LeftUpperArm"].kind == "cone" and sk.limits["LeftUpperLeg"].kind == "cone"
    bare = sk.replace(limits=None)
    assert bare.limits is None and bare == sk  # equality is about the tree, not the limits
    assert sk.replace(offsets=sk.offsets * 2).limits is sk.limits
    assert sk.replace(names=[n + "_" for n in sk.names]).limits is None
    assert chain3().limits is None


def test_human_knee_and_elbow_bend_the_right_way():
    sk = humanoid()
    lim = sk.limits
    rot = sk.rest_pose().rotations
    knee, elbow = sk.index("LeftLowerLeg"), sk.index("LeftLowerArm")
    rot[knee] = sp([1.0, 0, 0])  # shin backward: a real knee bend
    rot[elbow] = sp([0, -1.0, 0])  # forearm forward
    assert lim.violations(rot)[[knee, elbow]].max() == 0.0
    rot[knee] = sp([-1.0, 0, 0])
    rot[elbow] = sp([0, 1.0, 0])
    assert lim.violations(rot)[[knee, elbow]].min() > 0.9


@pytest.mark.parametrize(
    "pattern,knee,elbow",
    [
        ("bvh11_cmu_131_01.bvh", "LeftKnee", "LeftElbow"),
        ("fairmotion_cmu_01_01.bvh", "LeftLeg", "LeftForeArm"),
        ("games105_labS_mixamo_motion.bvh", "mixamorig:LeftLeg", "mixamorig:LeftForeArm"),
        ("games105_lab1_walk60.bvh", "lKnee", "lElbow"),
    ],
)
def test_name_patterns_on_corpus_rigs(pattern, knee, elbow):
    files = corpus_files("bvh", pattern)
    if not files:
        pytest.skip("corpus absent")
    clip = quatrig.load(files[0])
    lim = ik.human_limits(clip.skeleton)
    assert lim[knee].kind == "hinge" and lim[elbow].kind == "hinge"
    # the recorded knees bend within (or very near) the human range: the hinge axis points the right way
    rot = clip.rotations
    k = clip.skeleton.index(knee)
    v = lim.violations(rot)[:, k]
    assert np.median(v) < math.radians(10), np.degrees(np.median(v))


def test_hinge_axes_fitted_to_recorded_motion():
    files = corpus_files("bvh", "fairmotion_cmu_01_01.bvh")
    if not files:
        pytest.skip("corpus absent")
    clip = quatrig.load(files[0])
    sk = clip.skeleton
    e = sk.index("LeftForeArm")
    guessed = ik.human_limits(sk).violations(clip.rotations)[:, e]
    fitted = ik.human_limits(sk, motion=clip).violations(clip.rotations)[:, e]
    # CMU's elbows flex about an axis ~30° off the anatomical guess: the fit finds it
    assert np.percentile(guessed, 90) > np.radians(30) and np.percentile(fitted, 90) < np.radians(2)


def test_rest_pose_not_standing_needs_a_pose():
    files = corpus_files("bvh", "bandainamco_dataset-2_walk_elderly_004.bvh")
    if not files:
        pytest.skip("corpus absent")
    clip = quatrig.load(files[0])
    with pytest.raises(QuatrigError, match="not standing"):
        ik.human_limits(clip.skeleton)  # every Bandai-Namco bone points along +X at rest
    lim = ik.human_limits(clip.skeleton, pose=clip.rotations[0], motion=clip)
    assert np.array_equal(lim.rest, clip.rotations[0] / np.linalg.norm(clip.rotations[0], axis=1, keepdims=True))
    knee = clip.skeleton.index("LowerLeg_L")
    assert np.percentile(lim.violations(clip.rotations)[:, knee], 90) < np.radians(5)


@pytest.mark.parametrize("degrees", [False, True])
def test_to_dict_round_trip(degrees):
    from quatrig.ik.limits import limit_from_dict

    sk = humanoid()
    lim = sk.limits
    again = ik.Limits(sk, {n: limit_from_dict(d) for n, d in lim.to_dict(degrees=degrees).items()})
    assert again == lim
    rot = quatrig.quat.random((20, len(sk)), rng=4)
    assert np.allclose(again.clamp(rot), lim.clamp(rot), atol=1e-12)


def test_numba_clamp_equals_numpy(monkeypatch):
    import quatrig

    if not quatrig._kernels.numba_enabled():  # imports numba: large clamps then take the kernel
        pytest.skip("numba not available")
    sk = humanoid()
    specs = {
        "Spine": ik.cone((0.3, 0.6), twist=(-0.2, 0.5), center=(0.1, -0.05)),
        "Chest": ik.cone(0.4, twist=(-0.3, 0.3)),
        "Neck": ik.fixed(),
        "LeftLowerArm": ik.hinge([0, -1, 0], 0.0, 2.6),
        "RightLowerArm": ik.hinge([0, 1, 0], -2.0, 0.3),
        "Head": ik.cone(np.pi, twist=(-3.0, -2.5)),
    }
    for lim in (ik.Limits(sk, specs), sk.limits):
        r = quatrig.quat.random((1500, len(sk)), rng=5)
        r[:50] = lim.rest  # at rest: kept
        r[50:100] = lim.clamp(r[50:100])  # allowed: kept bit for bit
        sub = np.ascontiguousarray(r[:, lim.limited])
        assert sub.size // 4 >= 4096
        monkeypatch.setenv("QUATRIG_NUMBA", "0")
        want = lim.clamp_joints(sub, lim.limited)
        monkeypatch.setenv("QUATRIG_NUMBA", "1")
        got = lim.clamp_joints(sub, lim.limited)
        assert np.allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, atol=1e-12)
        assert np.array_equal(got == sub, want == sub)  # the same rotations kept unchanged
        assert np.array_equal(got[50:100], sub[50:100])
        assert lim.violations(lim.clamp(r)).max() < 1e-9
