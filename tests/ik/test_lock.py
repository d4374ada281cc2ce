"""Foot locking removes sliding during contacts and leaves every other frame alone."""

import numpy as np
import pytest

import quatrig
from quatrig import anim, ik
from quatrig.figures import humanoid
from support import corpus_files


def sliding_walk():
    """A fixture of our own: the humanoid steps in place while its hips drift 0.1 m/s forward, so each
    planted foot slides; the left foot is lifted in the middle of the clip."""
    sk = humanoid()
    f, fps = 90, 30.0
    t = np.arange(f) / fps
    rot = sk.rest_pose((f,)).rotations
    trans = sk.rest_pose((f,)).translations
    trans[:, 0, 2] = 0.1 * t  # drift: the planted feet slide along +Z
    lift = (t > 1.0) & (t < 2.0)
    ang = np.where(lift, 1.0 * np.sin(np.pi * (t - 1.0)), 0.0)
    hip, knee = sk.index("LeftUpperLeg"), sk.index("LeftLowerLeg")
    rot[:, hip] = np.stack([np.cos(-ang / 2), np.sin(-ang / 2), 0 * ang, 0 * ang], axis=1)
    rot[:, knee] = np.stack([np.cos(ang), np.sin(ang), 0 * ang, 0 * ang], axis=1)
    return anim.FrameClip(sk, rot, trans, fps=fps)


def test_fixture_sliding_removed_and_other_frames_identical():
    clip = sliding_walk()
    sk = clip.skeleton
    con = anim.contacts(clip, ["LeftFoot", "RightFoot"])
    assert con.mask[:, 1].all() and not con.mask[:, 0].all()
    before = anim.skating(clip, con)
    locked = ik.lock_feet(clip, ["LeftFoot", "RightFoot"], contacts=con, blend=0.1)
    after = anim.skating(locked, con)
    assert np.all(before > 0.08) and np.all(after < 0.1 * before), (before, after)
    # frames farther than `blend` from any contact of the left foot are identical
    t = clip.frame_times
    left = con.mask[:, 0]
    times_in = t[left]
    far = np.array([np.min(np.abs(times_in - x)) > 0.1 + 1e-9 for x in t])
    assert far.any()
    legs = sk.subtree("LeftUpperLeg")
    assert np.array_equal(locked.rotations[far][:, legs], clip.rotations[far][:, legs])
    # joints outside the legs never change; limits hold
    others = [j for j in range(len(sk)) if j not in sk.subtree("LeftUpperLeg") + sk.subtree("RightUpperLeg")]
    assert np.array_equal(locked.rotations[:, others], clip.rotations[:, others])
    assert sk.limits.violations(locked.rotations).max() < 1e-7
    # feet keep their world orientation
    w0, w1 = clip.fk().rotations, locked.fk().rotations
    j = sk.index("RightFoot")
    assert np.allclose(np.abs(np.sum(w0[:, j] * w1[:, j], axis=-1)), 1.0)


@pytest.mark.parametrize("pattern", ["games105_lab1_walk60.bvh", "bandainamco_dataset-2_walk_elderly_004.bvh"])
def test_corpus_walk(pattern):
    files = corpus_files("bvh", pattern)
    if not files:
        pytest.skip("corpus absent")
    clip = quatrig.load(files[0])
    feet = ik.lock._default_feet(clip.skeleton)
    con = anim.contacts(clip, [clip.skeleton.names[j] for j in feet])
    before = anim.skating(clip, con)
    every = anim.contacts(clip, anim.foot_joints(clip.skeleton))
    locked = ik.lock_feet(clip, contacts=every)
    after = anim.skating(locked, con)
    assert np.all(after < 0.25 * before), (before, after)
    # the toes slide less too (pinned through the foot's turn about the ankle)
    assert np.all(anim.skating(locked, every) < 0.5 * anim.skating(clip, every))
    # away from contacts of the foot and its toe (beyond the blend) the feet do not move
    sk = clip.skeleton
    p0, p1 = clip.world_positions(), locked.world_positions()
    t = clip.frame_times
    for j in feet:
        mine = [sk.names[j]] + [sk.names[c] for c in sk.children(j)]
        mask = np.any([every.mask[:, every.joints.index(n)] for n in mine if n in every.joints], axis=0)
        times_in = t[mask]
        if not len(times_in):
            continue
        far = np.array([np.min(np.abs(times_in - x)) > 0.1 + 1e-9 for x in t])
        if far.any():
            assert np.allclose(p0[far, j], p1[far, j], atol=1e-9 * clip.skeleton.bone_lengths().max())
    assert np.all(np.isfinite(locked.rotations)) and len(locked) == len(clip)
    del sk


def test_errors():
    clip = sliding_walk()
    with pytest.raises(quatrig.QuatrigError, match="blend"):
        ik.lock_feet(clip, blend=-1)
    con = anim.contacts(clip, ["RightFoot"])
    with pytest.raises(quatrig.QuatrigError, match="do not cover"):
        ik.lock_feet(clip, ["LeftFoot"], contacts=con)
