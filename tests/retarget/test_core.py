"""Retargeting math: bone directions follow the source, A ⇄ T rests, round trips, chains, root, numba = numpy."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig.anim import FrameClip
from quatrig.errors import QuatrigError
from quatrig.figures import humanoid
from quatrig.quat import mul, random
from quatrig.retarget import auto_slots, retarget
from quatrig.retarget.figures import scheme_skeleton
from support import same_rotation


def _random_clip(sk, frames=40, seed=1, amount=0.6):
    """Smooth-ish random motion: every joint turns up to ``amount`` rad from its rest; the root travels."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(len(sk), 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    t = np.linspace(0, 1, frames)[:, None]
    ang = amount * np.sin(2 * np.pi * t * rng.uniform(0.5, 2, len(sk)) + rng.uniform(0, 6, len(sk)))
    from quatrig.quat import from_axis_angle

    rot = mul(sk.rest_rotations, from_axis_angle(axis, ang))
    trans = np.broadcast_to(sk.offsets, (frames, len(sk), 3)).copy()
    trans[:, 0] += np.c_[np.linspace(0, 1, frames), 0.05 * np.sin(6 * t[:, 0]), np.linspace(0, 0.5, frames)]
    trans[:, 0] *= np.linalg.norm(sk.offsets[0]) or 1.0
    return FrameClip(sk, rot, trans, fps=30, name="random")


def _angle(u, v):
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.sum(u * v, axis=-1))


PAIRS = [
    ("T-pose → A-pose, cm, other proportions, rest rotations",
     dict(scheme="humanoid"), dict(scheme="mixamo", a_pose=45, units=100, rest_rotations=True,
                                   proportions={"upper_leg": 1.1, "lower_arm": 0.9, "spine": 1.2})),
    ("A-pose with rest rotations → T-pose", dict(scheme="unreal", a_pose=40, rest_rotations=True, seed=3),
     dict(scheme="humanoid", proportions={"lower_leg": 0.8, "upper_arm": 1.3})),
]  # fmt: skip


@pytest.mark.parametrize("label,src_spec,tgt_spec", PAIRS, ids=[p[0] for p in PAIRS])
def test_every_mapped_bone_points_where_the_source_bone_points(label, src_spec, tgt_spec):
    src = scheme_skeleton(**src_spec)
    tgt = scheme_skeleton(**tgt_spec)
    clip = _random_clip(src, amount=0.8)
    out = retarget(clip, tgt, verbose=False, ground=False)
    mapping = out.metadata["retarget"]["mapping"]
    ps, pt = clip.world_positions(), out.world_positions()
    checked = 0
    for t_child, s_child in mapping.items():
        jc = tgt.index(t_child)
        t_parent = tgt.names[tgt.parents[jc]] if tgt.parents[jc] >= 0 else None
        if t_parent not in mapping:
            continue
        s_parent = mapping[t_parent]
        bt = pt[:, jc] - pt[:, tgt.index(t_parent)]
        bs = ps[:, src.index(s_child)] - ps[:, src.index(s_parent)]
        assert _angle(bt, bs).max() <= 1e-9, (t_parent, t_child)
        checked += 1
    assert checked == 21  # every mapped bone: 22 mapped joints (3 in the spine), 21 bones between them


def test_a_to_b_to_a_gives_back_the_source_rotations():
    a = scheme_skeleton("humanoid")
    b = scheme_skeleton("mixamo", a_pose=45, units=100, rest_rotations=True, proportions={"upper_leg": 1.2})
    clip = _random_clip(a, amount=1.0, seed=7)
    there = retarget(clip, b, verbose=False, ground=False)
    back = retarget(there, a, verbose=False, ground=False)
    mapped = [a.index(n) for n in back.metadata["retarget"]["mapping"]]
    assert len(mapped) == 22
    assert same_rotation(back.rotations[:, mapped], clip.rotations[:, mapped], atol=1e-12)
    root = a.index("Hips")
    np.testing.assert_allclose(back.translations[:, root], clip.translations[:, root], atol=1e-9)


def test_rest_pose_source_puts_an_a_pose_target_into_the_source_t_pose():
    src = humanoid()
    tgt = scheme_skeleton("mixamo", a_pose=45, units=100, rest_rotations=True)
    rest = FrameClip(src, np.tile(src.rest_rotations, (2, 1, 1)), fps=30)
    out = retarget(rest, tgt, verbose=False)
    p = out.world_positions()[0]
    hand, arm = p[tgt.index("mixamorig:LeftHand")], p[tgt.index("mixamorig:LeftArm")]
    d = (hand - arm) / np.linalg.norm(hand - arm)
    np.testing.assert_allclose(d, [1, 0, 0], atol=1e-12)  # horizontal, to the figure's left, as the source's
    assert p[:, 1].min() == pytest.approx(src.world_positions()[:, 1].min() * 100, abs=1e-6)  # feet on the ground


def test_numba_and_numpy_paths_agree(monkeypatch):
    pytest.importorskip("numba")  # imported: calls from NUMBA_THRESHOLD on take the kernel

    src = scheme_skeleton("bandai-namco", a_pose=30, rest_rotations=True)  # 2 spine joints: blended chain
    tgt = scheme_skeleton("unity", rest_rotations=True, seed=5)
    clip = _random_clip(src, frames=400)
    fast = retarget(clip, tgt, verbose=False)
    monkeypatch.setenv("QUATRIG_NUMBA", "0")
    slow = retarget(clip, tgt, verbose=False)
    assert fast.metadata["retarget"]["drives"]  # the spine is distributed (slerped)
    np.testing.assert_allclose(fast.rotations, slow.rotations, atol=1e-13)
    np.testing.assert_allclose(fast.translations, slow.translations, atol=1e-12)


def test_spine_chains_of_different_lengths_are_distributed():
    src = scheme_skeleton("bandai-namco")  # Spine, Chest
    tgt = scheme_skeleton("humanoid")  # Spine, Spine1, Chest
    clip = _random_clip(src, amount=0.7)
    out = retarget(clip, tgt, verbose=False, ground=False)
    drives = out.metadata["retarget"]["drives"]
    assert drives["Spine"] == ("Hips", "Spine", pytest.approx(2 / 3))
    assert drives["Spine1"] == ("Spine", "Chest", pytest.approx(1 / 3))
    assert out.metadata["retarget"]["mapping"]["Chest"] == "Chest"
    # the chest (where arms and neck hang) turns exactly as the source's chest: its bones point the same way
    ps, pt = clip.world_positions(), out.world_positions()
    for a, b in (("Chest", "Neck"), ("Neck", "Head")):
        bs = ps[:, src.index(b)] - ps[:, src.index(a)]
        bt = pt[:, tgt.index(b)] - pt[:, tgt.index(a)]
        assert _angle(bs, bt).max() < 1e-9
    # and the other way: three source joints collapse onto two, the top one carries the chest
    back = retarget(out, src, verbose=False, ground=False)
    assert back.metadata["retarget"]["mapping"] == {**back.metadata["retarget"]["mapping"], "Spine": "Spine1",
                                                    "Chest": "Chest"}  # fmt: skip


def test_root_scaled_by_leg_length_and_feet_kept_on_the_ground():
    src = humanoid()
    tgt = scheme_skeleton("mixamo", units=100, proportions={"upper_leg": 1.25, "lower_leg": 1.25})
    clip = _random_clip(src, amount=0.2)
    out = retarget(clip, tgt, verbose=False, stance=False)
    k = out.metadata["retarget"]["scale"]
    assert k == pytest.approx(100 * 1.25)
    # root='legs' (default): the point between the hip joints follows the source's, scaled (x, z); with
    # stance=False nothing else moves it (the stance correction is tested below)
    ps, pt = clip.world_positions(), out.world_positions()
    mid_s = ps[:, [src.index("LeftUpperLeg"), src.index("RightUpperLeg")]].mean(axis=1)
    mid_t = pt[:, [tgt.index("mixamorig:LeftUpLeg"), tgt.index("mixamorig:RightUpLeg")]].mean(axis=1)
    np.testing.assert_allclose(mid_t[:, [0, 2]], k * mid_s[:, [0, 2]], atol=1e-9)
    # root='hips': the hips joint does
    hips = retarget(clip, tgt, verbose=False, root="hips", stance=False).world_positions()
    hips = hips[:, tgt.index("mixamorig:Hips")]
    np.testing.assert_allclose(hips[:, [0, 2]], k * ps[:, 0, [0, 2]], atol=1e-9)
    with pytest.raises(QuatrigError, match="root must be"):
        retarget(clip, tgt, verbose=False, root="feet")
    # ground: the feet's low level is the source's (scaled), whatever the different ankle height
    fs = clip.world_positions()[:, [src.index("LeftFoot"), src.index("RightFoot"), src.index("LeftToe"),
                                    src.index("RightToe")], 1].min(axis=1)  # fmt: skip
    ft = out.world_positions()[:, [tgt.index(n) for n in ("mixamorig:LeftFoot", "mixamorig:RightFoot",
                                                          "mixamorig:LeftToeBase", "mixamorig:RightToeBase")],
                               1].min(axis=1)  # fmt: skip
    assert np.percentile(ft, 2) == pytest.approx(k * np.percentile(fs, 2), abs=1e-6)


@pytest.mark.parametrize("scheme", ["mixamo", "unreal"])  # Unreal's pelvis has a parent (root), rest-rotated
def test_stance_correction_moves_each_planted_foot_as_the_source_foot_scaled(scheme):
    from quatrig.anim.contacts import _detect

    src = humanoid()
    tgt = scheme_skeleton(scheme, units=100, proportions={"upper_leg": 1.25, "lower_leg": 1.25, "hip": 1.6},
                          rest_rotations=scheme == "unreal", seed=4)  # fmt: skip
    clip = _random_clip(src, amount=0.2)  # hip widths differ from the legs' ratio: planted feet would slide
    out, plain = retarget(clip, tgt, verbose=False), retarget(clip, tgt, verbose=False, stance=False)
    meta = out.metadata["retarget"]
    k = meta["scale"]
    assert meta["stance"] and meta["stance_shift"] > 0 and not plain.metadata["retarget"]["stance"]
    ankles_s = [src.index(n) for n in ("LeftFoot", "RightFoot")]
    ankles_t = [tgt.index(auto_slots(tgt).joint(f"{side}_foot")) for side in ("left", "right")]
    ps, pt, p0 = clip.world_positions()[:, ankles_s], out.world_positions()[:, ankles_t], plain.world_positions()
    np.testing.assert_array_equal(out.rotations, plain.rotations)  # only the root's horizontal path changes
    np.testing.assert_allclose(out.world_positions()[..., 1], p0[..., 1], atol=1e-9)
    rp = quatrig.retarget.plan(src, tgt, verbose=False)  # its contacts: as the plan detects them
    c = _detect(("LeftFoot", "RightFoot"), clip.frame_times, ps, rp._source_figure_height, 0.06 * rp.source_height,
                0.35 * rp.source_height, None, 0.5, 0.05)  # fmt: skip
    both = c.mask[1:] & c.mask[:-1]
    one = both.sum(axis=1) == 1  # steps with exactly one ankle planted: it moves as the source's, scaled
    assert one.sum() > 5
    step_s, step_t = np.diff(ps[..., [0, 2]], axis=0), np.diff(pt[..., [0, 2]], axis=0)
    planted = both[one]
    np.testing.assert_allclose(step_t[one][planted], k * step_s[one][planted], atol=1e-9)
    # without the correction the same planted steps slide
    step_0 = np.diff(p0[:, ankles_t][..., [0, 2]], axis=0)
    assert np.abs(step_0[one][planted] - k * step_s[one][planted]).max() > 1e-3


def test_stance_correction_is_nothing_on_a_scaled_copy():
    src = humanoid()
    tgt = scheme_skeleton("humanoid", units=100)  # the same figure in centimetres: feet already move as k × source
    clip = _random_clip(src, amount=0.2)
    out, plain = retarget(clip, tgt, verbose=False), retarget(clip, tgt, verbose=False, stance=False)
    assert out.metadata["retarget"]["stance"]
    np.testing.assert_allclose(out.translations, plain.translations, atol=1e-9)


def test_retarget_takes_files_and_names_the_result(tmp_path):
    from quatrig.anim import demos

    path = tmp_path / "wave.bvh"
    quatrig.save(demos.wave(30), path)
    tgt = tmp_path / "mixamo.bvh"
    quatrig.save(FrameClip(scheme_skeleton("mixamo", units=100), np.tile(
        scheme_skeleton("mixamo", units=100).rest_rotations, (1, 1, 1)), fps=30), tgt)  # fmt: skip
    out = quatrig.retarget(str(path), str(tgt), verbose=False)
    assert out.skeleton.names[0] == "mixamorig:Hips" and out.name == "wave"
    assert out.metadata["retarget"]["mapping"]["mixamorig:LeftArm"] == "LeftUpperArm"


def test_auto_prints_what_it_matched(capsys):
    from quatrig.anim import demos

    retarget(demos.wave(10), scheme_skeleton("unreal"))
    err = capsys.readouterr().err
    assert "20 of 20 target slots matched (humanoid → unreal)" in err


def test_feet_lock_needs_the_ik_module_or_cleans_the_feet():
    from quatrig.anim import demos

    try:
        import quatrig.ik  # noqa: F401
    except ImportError:
        with pytest.raises(QuatrigError, match=r"feet='lock' needs quatrig.ik"):
            retarget(demos.wave(10), humanoid(), feet="lock", verbose=False)
        pytest.skip("quatrig.ik is not in this branch: the clear error was checked")
    out = retarget(demos.wave(10), humanoid(), feet="lock", verbose=False)
    assert out.metadata["retarget"]["mapping"]


def test_bad_arguments_say_what_is_wrong():
    from quatrig.anim import demos

    with pytest.raises(QuatrigError, match="feet must be"):
        retarget(demos.wave(10), humanoid(), feet="ik")
    with pytest.raises(QuatrigError, match="scale must be"):
        retarget(demos.wave(10), humanoid(), scale="hips", verbose=False)
    with pytest.raises(QuatrigError, match="target must be a Skeleton"):
        retarget(demos.wave(10), 3)
    with pytest.raises(QuatrigError, match="no joint 'Nope' in the source"):
        retarget(demos.wave(10), humanoid(), {"Hips": "Nope"})


def test_explicit_dict_maps_only_what_it_says():
    src = humanoid()
    clip = _random_clip(src)
    out = retarget(clip, src, {"Hips": "Hips", "LeftUpperArm": "LeftUpperArm"}, ground=False)
    assert set(out.metadata["retarget"]["mapping"]) == {"Hips", "LeftUpperArm"}
    j = src.index("LeftUpperArm")
    # world rotation of the mapped arm equals the source's; an unmapped joint keeps its rest
    assert same_rotation(out.fk().rotations[:, j], clip.fk().rotations[:, j], atol=1e-12)
    assert same_rotation(out.rotations[:, src.index("Spine")], src.rest_rotations[src.index("Spine")])


def test_auto_slots_of_an_a_pose_with_random_rest_axes():
    m = auto_slots(scheme_skeleton("biped", a_pose=45, rest_rotations=True))
    assert m.joint("left_upper_arm") == "Bip01 L UpperArm" and m.joint("right_toe") == "Bip01 R Toe0"
    assert random(2).shape == (2, 4)


def _cmu_hands(sk):
    """``sk`` with CMU's hands: under each hand a finger joint at the wrist (zero offset) whose child carries
    the fingers' length, and a thumb joint at the wrist leaning 45° forward; the hand's own end site dropped."""
    names, parents, offsets = list(sk.names), list(sk.parents), [np.asarray(o, float) for o in sk.offsets]
    keep = [j for j, n in enumerate(names) if not (n.endswith("Hand_End"))]
    index = {j: k for k, j in enumerate(keep)}
    names = [names[j] for j in keep]
    parents = [index[parents[j]] if parents[j] >= 0 else -1 for j in keep]
    offsets = [offsets[j] for j in keep]
    for side, x in (("Left", 1.0), ("Right", -1.0)):
        hand = names.index(f"{side}Hand")
        s = side[0]
        for name, parent, off in ((f"{side}FingerBase", hand, (0, 0, 0)), (f"{s}Fingers", None, (0.07 * x, 0, 0)),
                                  (f"{s}Fingers_End", None, (0.06 * x, 0, 0)), (f"{s}Thumb", hand, (0, 0, 0)),
                                  (f"{s}Thumb_End", None, (0.04 * x, 0, 0.04))):  # fmt: skip
            names.append(name)
            parents.append(parent if parent is not None else len(names) - 2)
            offsets.append(np.array(off, float))
    return quatrig.Skeleton(names, parents, np.array(offsets))


def test_a_hand_turned_by_a_joint_at_the_wrist_points_where_the_source_hand_points():
    """CMU's hands: the hand bone's direction is found through the finger joint at the wrist (zero offset),
    along the fingers rather than the mean of fingers and thumb, and that finger joint's rotation turns it."""
    from quatrig.quat import from_axis_angle

    src = _cmu_hands(scheme_skeleton("humanoid"))
    clip = _random_clip(src, amount=0.5, seed=4)
    for side in ("Left", "Right"):  # the wrist's bend is all in the finger joint, as in fairmotion's CMU files
        j = src.index(f"{side}FingerBase")
        bend = np.linspace(0.0, 0.9, len(clip.rotations))
        clip.rotations[:, j] = from_axis_angle(np.array([0.0, 1.0, 0.3]) / np.hypot(1, 0.3), bend)
    for tgt in (scheme_skeleton("mixamo", a_pose=45, units=100), scheme_skeleton("humanoid")):
        out = retarget(clip, tgt, verbose=False, ground=False)
        ps, pt = clip.world_positions(), out.world_positions()
        for side in ("Left", "Right"):
            s = side[0]
            th = next(n for n in tgt.names if n.endswith(f"{side}Hand"))
            bt = pt[:, tgt.index(th + "_End")] - pt[:, tgt.index(th)]
            bs = ps[:, src.index(f"{s}Fingers")] - ps[:, src.index(f"{side}Hand")]
            assert np.degrees(_angle(bt, bs)).max() <= 1e-6, (tgt.names[0], side)


def test_a_built_in_figure_by_name(tmp_path):
    """As ``quatrig retarget --to mixamo``: a name that is not a file is a built-in figure; else a clear error."""
    clip = _random_clip(scheme_skeleton("humanoid"), frames=5)
    out = retarget(clip, "mixamo", verbose=False)
    assert out.skeleton.names == scheme_skeleton("mixamo").names
    assert retarget(clip, "humanoid", verbose=False).skeleton.names == humanoid().names
    with pytest.raises(QuatrigError, match=r"'nope': no such file, and not a built-in figure \(humanoid, mixamo"):
        retarget(clip, "nope", verbose=False)
