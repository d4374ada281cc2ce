"""The one-pass retargeting: numba = numpy, plans cached per skeleton pair, the trusted result is what the
checked clip constructor gives (unit, sign-continuous), ``retarget.plan`` reused over many clips."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig import _kernels
from quatrig.anim import FrameClip
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from quatrig.quat import random
from quatrig.retarget import clear_plans, core, plan, retarget
from quatrig.retarget.figures import scheme_skeleton

needs_numba = pytest.mark.skipif(not _kernels.numba_enabled(), reason="numba is not installed (or QUATRIG_NUMBA=0)")


def _clip(sk, frames=300, seed=2, amount=0.7):
    """Smooth random motion on every joint, the root travelling and bobbing."""
    from quatrig.quat import from_axis_angle, mul

    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(len(sk), 3))
    t = np.linspace(0, 3, frames)[:, None]
    ang = amount * np.sin(2 * np.pi * t * rng.uniform(0.3, 1.5, len(sk)) + rng.uniform(0, 6, len(sk)))
    rot = mul(sk.rest_rotations, from_axis_angle(axis / np.linalg.norm(axis, axis=1, keepdims=True), ang))
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    h = np.linalg.norm(sk.offsets[0]) or 1.0
    trans[:, 0] += h * np.c_[t[:, 0], 0.05 * np.sin(5 * t[:, 0]), 0.3 * t[:, 0]]
    return FrameClip(sk, rot, trans, fps=60, name="random")


def _checked(out):
    """The same clip through the checked constructor (normalizes and unrolls what needs it)."""
    return FrameClip(out.skeleton, out.rotations, out.translations, fps=out.fps, start=out.start)


@needs_numba
@pytest.mark.parametrize("root", ["legs", "hips"])
@pytest.mark.parametrize("ground", [True, False])
def test_numba_kernel_and_numpy_path_give_the_same_clip(root, ground):
    src = scheme_skeleton("bandai-namco", a_pose=30, rest_rotations=True)  # 2 spine joints: a blended chain
    tgt = scheme_skeleton("unity", rest_rotations=True, seed=5, units=100)
    clip = _clip(src, frames=500)
    rp = plan(src, tgt, verbose=False)
    assert rp.mapping.drives and any(d.w for d in rp.mapping.drives.values())
    fast = rp._apply(clip, tgt, ground=ground, root=root, name=None, use_numba=True)
    slow = rp._apply(clip, tgt, ground=ground, root=root, name=None, use_numba=False)
    np.testing.assert_allclose(fast.rotations, slow.rotations, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.translations, slow.translations, rtol=0, atol=1e-10)  # centimetres
    assert fast.metadata["retarget"]["ground_shift"] == pytest.approx(slow.metadata["retarget"]["ground_shift"])
    assert (fast.metadata["retarget"]["ground_shift"] != 0) == ground


@needs_numba
def test_numba_and_numpy_paths_give_the_same_stance_correction():
    src = humanoid()
    tgt = scheme_skeleton("unreal", units=100, proportions={"hip": 1.6, "lower_leg": 1.2}, rest_rotations=True)
    clip = _clip(src, frames=400, amount=0.2)
    rp = plan(src, tgt, verbose=False)
    fast = rp._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=True)
    slow = rp._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=False)
    assert fast.metadata["retarget"]["stance_shift"] > 0.1  # cm: the correction is at work
    assert fast.metadata["retarget"]["stance_shift"] == pytest.approx(slow.metadata["retarget"]["stance_shift"])
    np.testing.assert_allclose(fast.translations, slow.translations, rtol=0, atol=1e-10)


@pytest.mark.parametrize("jump", [False, True], ids=["every frame", "at a chunk start"])
@pytest.mark.parametrize("use_numba", [pytest.param(True, marks=needs_numba), False])
def test_result_is_what_the_checked_constructor_gives_even_for_wild_motion(use_numba, jump):
    # new random rotations on every joint (at every frame, or once at the start of the kernel's second
    # chunk of frames): a target joint driven by two source joints (the humanoid's Spine1 and Chest onto
    # Bandai-Namco's Chest) flips sign between frames, and must come out unrolled
    from quatrig.retarget._kernels import CLIP_CHUNK

    src, tgt = humanoid(), scheme_skeleton("bandai-namco", rest_rotations=True, seed=1)
    rng = np.random.default_rng(0 if jump else 3)
    if jump:  # this seed flips one joint exactly there (only the check across chunks can see it)
        rot = np.empty((2 * CLIP_CHUNK, len(src), 4))
        rot[:CLIP_CHUNK], rot[CLIP_CHUNK:] = random(len(src), rng), random(len(src), rng)
    else:
        rot = random((200, len(src)), rng)
    clip = FrameClip(src, rot, fps=30)
    out = plan(src, tgt, verbose=False)._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=use_numba)
    assert np.all(np.einsum("fji,fji->fj", out.rotations[1:], out.rotations[:-1]) >= 0)
    ref = _checked(out)
    np.testing.assert_array_equal(out.rotations, ref.rotations)
    np.testing.assert_array_equal(out.translations, ref.translations)


@pytest.mark.parametrize("use_numba", [pytest.param(True, marks=needs_numba), False])
def test_rotations_off_unit_by_what_the_constructor_allows_come_out_unit(use_numba):
    src, tgt = humanoid(), scheme_skeleton("unreal", rest_rotations=True, seed=2)
    clip = _clip(src, frames=100)
    clip.rotations *= np.sqrt(1 + 1.9e-12)  # |q|² = 1 + 1.9e-12: kept as is by the clip's checks
    assert np.array_equal(FrameClip(src, clip.rotations).rotations, clip.rotations)
    out = plan(src, tgt, verbose=False)._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=use_numba)
    n2 = np.einsum("fji,fji->fj", out.rotations, out.rotations)
    assert np.abs(n2 - 1).max() <= 2e-12
    np.testing.assert_array_equal(out.rotations, _checked(out).rotations)


def test_a_second_call_on_the_same_pair_builds_no_plan(monkeypatch, capsys):
    built = []
    init = core.RetargetPlan.__init__

    def counting(self, *a, **k):
        built.append(1)
        init(self, *a, **k)

    monkeypatch.setattr(core.RetargetPlan, "__init__", counting)
    clear_plans()
    src = scheme_skeleton("lafan1", units=100)
    clip = _clip(src, frames=50)
    first = retarget(clip, humanoid())
    said = capsys.readouterr().err
    assert "target slots matched" in said
    again_target = humanoid()  # an equal skeleton, another object: the same plan
    again_clip = FrameClip(scheme_skeleton("lafan1", units=100), clip.rotations, clip.translations, fps=60)
    second = retarget(again_clip, again_target)
    assert len(built) == 1
    assert capsys.readouterr().err == said  # verbose still says what was matched
    assert second.skeleton is again_target and first.skeleton is not again_target
    np.testing.assert_array_equal(first.rotations, second.rotations)
    np.testing.assert_array_equal(first.translations, second.translations)
    retarget(clip, humanoid(), root="hips", ground=False, verbose=False)  # per-call options: same plan
    assert len(built) == 1
    retarget(clip, humanoid(), scale=0.02, verbose=False)  # another scale: another plan
    retarget(clip, scheme_skeleton("unreal"), verbose=False)  # another target: another plan
    assert len(built) == 3
    # metadata are the caller's own: editing one result's leaves the next untouched
    second.metadata["retarget"]["mapping"]["Hips"] = "edited"
    assert retarget(clip, humanoid(), verbose=False).metadata["retarget"]["mapping"]["Hips"] == "Hips"


def test_an_edited_mapping_file_is_read_again(tmp_path):
    src = scheme_skeleton("lafan1")
    clip = _clip(src, frames=20)
    path = tmp_path / "map.toml"
    path.write_text('auto = true\n[map]\nLeftToe = ""\n')
    assert "LeftToe" not in retarget(clip, humanoid(), mapping=path, verbose=False).metadata["retarget"]["mapping"]
    path.write_text('auto = true\n[map]\nRightToe = ""\n# now the right toe\n')
    meta = retarget(clip, humanoid(), mapping=path, verbose=False).metadata["retarget"]
    assert "LeftToe" in meta["mapping"] and "RightToe" not in meta["mapping"]


def test_plan_applies_to_many_clips_as_retarget_does():
    src, tgt = scheme_skeleton("bandai-namco", a_pose=30), scheme_skeleton("mixamo", units=100)
    rp = quatrig.retarget.plan(src, tgt, verbose=False)
    for seed in (1, 2):
        clip = _clip(src, frames=80, seed=seed)
        a, b = rp(clip), retarget(clip, tgt, verbose=False)
        assert a.skeleton is tgt and a.name == "random" and a.fps == 60
        np.testing.assert_array_equal(a.rotations, b.rotations)
        np.testing.assert_array_equal(a.translations, b.translations)
        assert a.metadata == b.metadata
    assert rp.apply(clip, root="hips", name="hips").name == "hips"
    with pytest.raises(QuatrigError, match="not on this plan's source skeleton"):
        rp(_clip(humanoid(), frames=5))


@needs_numba
@pytest.mark.parametrize("name", [None, "fairmotion_cmu_01_01.bvh", "bandainamco_dataset-2_walk_elderly_004.bvh"])
def test_stance_kernel_finds_the_contacts_the_shared_detector_finds(name):
    from quatrig.anim.contacts import _detect
    from support import CORPUS

    if name is None:
        clip = _clip(humanoid(), frames=400, amount=0.2)
    else:
        if not (CORPUS / "bvh" / name).exists():
            pytest.skip(f"corpus file {name} not found")
        clip = quatrig.load(CORPUS / "bvh" / name)
    tgt = scheme_skeleton("unreal", units=100, proportions={"hip": 1.6, "lower_leg": 1.1})
    rp = plan(clip.skeleton, tgt, verbose=False)
    plain = rp._apply(clip, tgt, ground=True, root="legs", stance=False, name=None, use_numba=False)
    ks, kt = rp._stance
    feet_s = clip.world_positions()[:, rp.source_feet]
    feet_t = plain.world_positions()[:, rp.target_feet]  # the target's feet before the correction
    fast = core._stance_shift(rp, feet_s, feet_t, clip.fps, use_numba=True)
    slow = core._stance_shift(rp, feet_s, feet_t, clip.fps, use_numba=False)
    np.testing.assert_array_equal(fast, slow)
    h = rp.source_height
    ref = _detect(("l", "r"), np.arange(len(clip)) / clip.fps, feet_s[:, ks], rp._source_figure_height, 0.06 * h,
                  0.35 * h, None, 0.5, 0.05)  # fmt: skip
    _, mask, pairs = core._stance_nb(rp, feet_s, feet_t, clip.fps)
    assert ref.mask.any() and ref.count().sum() >= 3 and pairs > 0
    np.testing.assert_array_equal(mask, ref.mask)


@needs_numba
def test_unmapped_joints_between_mapped_ones_follow_their_parent_on_both_paths():
    # a mapping with holes: LowerArm and Spine1 unmapped, their children mapped (the kernel must still
    # compute the holes' world rotations), the fingers unmapped leaves (the kernel skips theirs)
    src, tgt = humanoid(), scheme_skeleton("humanoid", units=100, rest_rotations=True, seed=8)
    names = [n for n in src.names if not src.end_sites[src.index(n)] and n not in ("LeftLowerArm", "Spine1")]
    names = [n for n in names if "Finger" not in n and "Thumb" not in n]
    clip = _clip(src, frames=300)
    rp = plan(src, tgt, mapping={n: n for n in names}, verbose=False)
    kmode = rp._fused("legs")[-1]
    assert kmode[tgt.index("LeftLowerArm")] == 0 and (kmode == -1).any()
    fast = rp._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=True)
    slow = rp._apply(clip, tgt, ground=True, root="legs", name=None, use_numba=False)
    np.testing.assert_allclose(fast.rotations, slow.rotations, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.translations, slow.translations, rtol=0, atol=1e-10)
    j = tgt.index("LeftLowerArm")
    np.testing.assert_allclose(fast.rotations[:, j], np.broadcast_to(tgt.rest_rotations[j], (300, 4)), atol=0)


def test_a_quiet_first_call_does_not_silence_a_later_verbose_one(monkeypatch, capsys):
    built = []
    init = core.RetargetPlan.__init__

    def counting(self, *a, **k):
        built.append(1)
        init(self, *a, **k)

    monkeypatch.setattr(core.RetargetPlan, "__init__", counting)
    clear_plans()
    clip = _clip(scheme_skeleton("smpl"), frames=10)
    retarget(clip, humanoid(), verbose=False)
    assert capsys.readouterr().err == ""
    retarget(clip, humanoid())  # verbose by default for mapping='auto': says what it matched, plan reused
    retarget(clip, humanoid())
    err = capsys.readouterr().err
    assert err.count("target slots matched (smpl → humanoid)") == 2 and len(built) == 1
