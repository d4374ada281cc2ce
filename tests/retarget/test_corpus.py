"""Auto mapping on every corpus skeleton, no left/right swap, Fox refused; corpus walks keep their feet."""

from __future__ import annotations

import numpy as np
import pytest

import quatrig
from quatrig.anim.contacts import Contacts, contacts, skating
from quatrig.figures import humanoid
from quatrig.retarget import NotHumanoid, auto_slots, leg_length, retarget
from quatrig.retarget.figures import scheme_skeleton
from support import CORPUS

_ARM = ("shoulder", "upper_arm", "lower_arm", "hand")
_LEG = ("upper_leg", "lower_leg", "foot", "toe")


def _side(prefix, arm, leg):
    return {f"{prefix}_{s}": j for s, j in zip(_ARM + _LEG, arm + leg, strict=True) if j}


def _both(arm, leg):
    """Slot table of both sides from the left side's names (L→R by the scheme's own swap)."""
    out = _side("left", arm, leg)
    swap = [("Left", "Right"), ("_L", "_R"), ("lT", "rT"), ("lS", "rS"), ("lE", "rE"), ("lW", "rW"), ("lH", "rH"),
            ("lK", "rK"), ("lA", "rA"), ("lToe", "rToe"), ("leg_joint_L", "leg_joint_R"),
            ("arm_joint_L", "arm_joint_R")]  # fmt: skip

    def right(n):
        for a, b in swap:
            if a in n:
                return n.replace(a, b, 1)
        return n

    out.update(_side("right", tuple(right(j) if j else None for j in arm), tuple(right(j) if j else None for j in leg)))
    return out


CMU_FM = dict(hips="Hips", spine=("LowerBack", "Spine", "Spine1"), neck=("Neck", "Neck1"), head="Head",
              **_both(("LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"),
                      ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")))  # fmt: skip
CMU_CG = dict(hips="Hips", spine=("lowerback", "Chest", "Chest2"), neck=("lowerneck", "Neck"), head="Head",
              **_both(("LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist"),
                      ("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe")))  # fmt: skip
MOCAPBANK = dict(hips="Hips", spine=("Chest", "Chest2"), neck=("Neck",), head="Head",
                 **_both(("LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist"),
                         ("LeftHip", "LeftKnee", "LeftAnkle", None)))  # fmt: skip
BANDAI = dict(
    hips="Hips",
    spine=("Spine", "Chest"),
    neck=("Neck",),
    head="Head",
    **_both(("Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L"), ("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L")),
)
MIXAMO = dict(
    hips="mixamorig:Hips",
    spine=("mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2"),
    neck=("mixamorig:Neck",),
    head="mixamorig:Head",
    **_both(
        ("mixamorig:LeftShoulder", "mixamorig:LeftArm", "mixamorig:LeftForeArm", "mixamorig:LeftHand"),
        ("mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot", "mixamorig:LeftToeBase"),
    ),
)
GAMES105 = dict(
    hips="RootJoint",
    spine=("pelvis_lowerback", "lowerback_torso"),
    neck=(),
    head="torso_head",
    **_both(("lTorso_Clavicle", "lShoulder", "lElbow", "lWrist"), ("lHip", "lKnee", "lAnkle", "lToeJoint")),
)
LAFAN_LIKE = dict(
    hips="Hips",
    spine=("Spine", "Spine1"),
    neck=("Neck",),
    head="Head",
    **_both(("LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"), ("LeftUpLeg", "LeftLeg", "LeftFoot", None)),
)
PYMO = dict(hips="Hips", spine=("Spine",), neck=(), head="Head",
            **_both(("LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand"),
                    ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")))  # fmt: skip
RIGGED = dict(hips="torso_joint_1", spine=("torso_joint_2", "torso_joint_3"), neck=("neck_joint_1",),
              head="neck_joint_2",
              **_both((None, "arm_joint_L_1", "arm_joint_L_2", "arm_joint_L_3"),
                      ("leg_joint_L_1", "leg_joint_L_2", "leg_joint_L_3", "leg_joint_L_5")))  # fmt: skip
CESIUM = dict(RIGGED, hips="Skeleton_torso_joint_1", spine=("Skeleton_torso_joint_2", "torso_joint_3"),
              neck=("Skeleton_neck_joint_1",), head="Skeleton_neck_joint_2",
              left_upper_arm="Skeleton_arm_joint_L__4_", left_lower_arm="Skeleton_arm_joint_L__3_",
              left_hand="Skeleton_arm_joint_L__2_", right_upper_arm="Skeleton_arm_joint_R",
              right_lower_arm="Skeleton_arm_joint_R__2_", right_hand="Skeleton_arm_joint_R__3_")  # fmt: skip

#: Every human corpus skeleton: the slots the automatic mapper must find (and nothing else).
EXPECTED = {
    "bandainamco_dataset-1_bow_normal_001.bvh": BANDAI,
    "bandainamco_dataset-1_dance-short_normal_001.bvh": BANDAI,
    "bandainamco_dataset-1_dash_normal_001.bvh": BANDAI,
    "bandainamco_dataset-2_walk_elderly_004.bvh": BANDAI,
    "bandainamco_dataset-2_wave-left-hand_active_011.bvh": BANDAI,
    "bvh11_cmu_131_01.bvh": CMU_CG,
    "bvh11_cmu_131_03.bvh": CMU_CG,
    "bvh11_cmu_scaled_131_01.bvh": CMU_CG,
    "bvhanim_test_mocapbank.bvh": MOCAPBANK,
    "bvhpython_test_freebvh.bvh": MIXAMO,
    "bvhpython_test_mocapbank_crlf.bvh": MOCAPBANK,
    "bvhtoolbox_test_mocapbank.bvh": MOCAPBANK,
    "bvhtoolbox_walk01.bvh": LAFAN_LIKE,
    "dme_blender_rendering_example.bvh": CMU_FM,
    "dme_rest_1frame.bvh": CMU_FM,
    "dme_xia_angry_13_000.bvh": CMU_FM,
    "fairmotion_cmu_01_01.bvh": CMU_FM,
    "fairmotion_pfnn_hierarchy.bvh": CMU_FM,
    "games105_lab1_walk60.bvh": GAMES105,
    "games105_lab2_run_forward.bvh": GAMES105,
    "games105_lab2_walk_forward_100fps.bvh": GAMES105,
    "games105_labS_mixamo_motion.bvh": MIXAMO,
    "pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh": PYMO,
    "CesiumMan.glb": CESIUM,
    "RiggedFigure.glb": RIGGED,
}
#: Not human figures: refused with a reason, never guessed.
NOT_HUMAN = {
    "Fox.glb": "tail",
    "bvhanim_test_simple.bvh": "limbs",
    "fairmotion_sinusoidal.bvh": "limbs",
    "fairmotion_sinusoidal_2.bvh": "limbs",
    "RiggedSimple.glb": "limbs",
    "SimpleSkin.gltf": "limbs",
    "AnimatedTriangle.gltf": "limbs",
}


def _path(name):
    return CORPUS / ("gltf" if name.endswith((".glb", ".gltf")) else "bvh") / name


def _load(name):
    p = _path(name)
    if not p.exists():
        pytest.skip(f"corpus file {name} not found")
    return quatrig.load(p)


def test_the_lists_cover_the_whole_corpus(corpus_dir):
    files = {p.name for p in (corpus_dir / "bvh").glob("*.bvh")} | {p.name for p in (corpus_dir / "gltf").glob("*.gl*")}
    assert files == set(EXPECTED) | set(NOT_HUMAN)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_auto_slots_of_corpus_skeletons(name):
    clip = _load(name)
    m = auto_slots(clip.skeleton, name=name)
    want = {k: (tuple(v) if isinstance(v, tuple) else (v,)) for k, v in EXPECTED[name].items() if v is not None}
    assert {k: v for k, v in m.slots.items() if v} == {k: v for k, v in want.items() if v}
    # no left/right swap: every left slot is on the figure's left, judged from the geometry alone (up:
    # hips → head; forward: where the toes point, else where the knees bend), in the rest pose (in the
    # frames when the rest pose is flat, as Bandai-Namco's, or has no toes to tell forward)
    sk = clip.skeleton
    p = sk.world_positions()[None]
    y = {s: p[0, sk.index(m.joint(s)), 1] for s in ("hips", "head", "left_foot", "right_foot")}
    standing = min(y["hips"] - y["left_foot"], y["hips"] - y["right_foot"]) > 0.3 * abs(y["head"] - y["hips"])
    if not standing or not m.joint("left_toe"):
        p = clip.world_positions()

    def at(slot):
        return p[:, sk.index(m.joint(slot))]

    up = at("head") - at("hips")
    sides = ("left", "right")
    if m.joint("left_toe"):
        fwd = sum(at(f"{s}_toe") - at(f"{s}_foot") for s in sides)
    else:
        fwd = sum(at(f"{s}_lower_leg") - (at(f"{s}_upper_leg") + at(f"{s}_foot")) / 2 for s in sides)
    fwd = np.broadcast_to(fwd.mean(axis=0) * [1, 0, 1], up.shape)  # mean heading on the ground
    left = np.cross(up, fwd)  # up × forward points to the figure's left (right-handed, Y up)
    for slot in ("upper_leg", "upper_arm", "lower_arm"):
        d = np.sum((at(f"left_{slot}") - at(f"right_{slot}")) * left, axis=-1)
        assert np.median(d) > 0, (name, slot)


@pytest.mark.parametrize("name", sorted(NOT_HUMAN))
def test_non_human_corpus_skeletons_are_refused_with_a_reason(name):
    clip = _load(name)
    with pytest.raises(NotHumanoid, match=NOT_HUMAN[name]) as info:
        auto_slots(clip.skeleton, name=name)
    assert name in str(info.value) and "give a mapping" in str(info.value)
    if name == "Fox.glb":
        with pytest.raises(NotHumanoid, match="not a human skeleton: it has tail joints"):
            retarget(clip, humanoid())


def test_fox_posture_is_not_human_even_without_its_tail():
    clip = _load("Fox.glb")
    sk = clip.skeleton
    keep = [j for j, n in enumerate(sk.names) if "Tail" not in n]
    tailless = sk.replace(names=[sk.names[j] for j in keep], parents=[keep.index(sk.parents[j]) if sk.parents[j] >= 0
                                                                         else -1 for j in keep],
                          offsets=sk.offsets[keep], rest_rotations=sk.rest_rotations[keep],
                          end_sites=sk.end_sites[keep])  # fmt: skip
    with pytest.raises(NotHumanoid, match="spine .* lies horizontal and its 'hands' reach the ground"):
        auto_slots(tailless, name="tailless fox")


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_every_corpus_skeleton_retargets_onto_the_humanoid(name):
    clip = _load(name)
    if hasattr(clip, "rotations") and len(clip) > 60:
        clip = clip.frames(slice(0, 60))
    out = retarget(clip, humanoid(), verbose=False)
    assert np.all(np.isfinite(out.rotations))
    mapped = out.metadata["retarget"]["mapping"]
    assert mapped["LeftHand"] == EXPECTED[name]["left_hand"] and mapped["RightFoot"] == EXPECTED[name]["right_foot"]


#: Walks: (file, bound on target skating / (source skating × leg ratio), on the source's contact frames).
#: Measured 2026-12-17 (left/right ankle, humanoid and Mixamo-style alike), with the stance correction
#: (default): CMU 131_01 0.99/1.00, PyMO 1.00/1.00, GAMES-105 walk60 1.00/1.00, walk_forward 1.00/1.00,
#: CMU 01_01 1.02/0.99, Bandai-Namco walk_elderly 1.02/1.01, bvh-toolbox walk01 1.02/1.01.  Without it
#: (stance=False, the root placed by the scaled source alone) Bandai-Namco was 1.13 and walk01 1.11: their hip
#: widths differ most from the targets', and a planted foot then turns with the pelvis about another hip joint.
WALKS = [("bvh11_cmu_131_01.bvh", 1.10), ("pymo_AV_8Walk_Meredith_HVHA_Rep1.bvh", 1.10),
         ("games105_lab1_walk60.bvh", 1.10), ("games105_lab2_walk_forward_100fps.bvh", 1.10),
         ("fairmotion_cmu_01_01.bvh", 1.10), ("bandainamco_dataset-2_walk_elderly_004.bvh", 1.10),
         ("bvhtoolbox_walk01.bvh", 1.10)]  # fmt: skip


@pytest.mark.parametrize("name,bound,target", [w + ("humanoid",) for w in WALKS] + [WALKS[0] + ("mixamo",),
                                                                                     WALKS[4] + ("mixamo",)],
                         ids=[w[0][:24] for w in WALKS] + ["131_01 mixamo", "01_01 mixamo"])  # fmt: skip
def test_retargeted_walks_keep_their_feet(name, bound, target):
    clip = _load(name)
    tgt = humanoid() if target == "humanoid" else scheme_skeleton("mixamo", a_pose=45, units=100)
    out = retarget(clip, tgt, verbose=False)
    k = out.metadata["retarget"]["scale"]
    ss, ts = auto_slots(clip.skeleton), auto_slots(tgt)
    fs = tuple(ss.joint(f"{s}_foot") for s in ("left", "right"))
    ft = tuple(ts.joint(f"{s}_foot") for s in ("left", "right"))
    # thresholds from the legs (figure_height reads the rest pose, flat in Bandai-Namco files), scaled alike
    h = leg_length(clip.skeleton, ss) / 0.49
    cs = contacts(clip, fs, height=0.06 * h, speed=0.35 * h)
    src = skating(clip, cs) * k
    dst = skating(out, Contacts(ft, cs.times, cs.mask, cs.ground))
    assert np.all(dst <= bound * src), (dst / src).round(3)
    ct = contacts(out, ft, height=0.06 * h * k, speed=0.35 * h * k)  # steps, detected on each clip
    assert ct.count().tolist() == cs.count().tolist()


@pytest.mark.parametrize(("name", "hand", "fingers"), [("bvh11_cmu_131_01.bvh", "Wrist", "Fingers"),
                                                       ("fairmotion_cmu_01_01.bvh", "Hand", "Fingers")])  # fmt: skip
def test_cmu_hands_keep_their_bend(name, hand, fingers):
    """CMU's hands (finger and thumb joints at the wrist, the fingers' length one joint down; in 01_01 the
    bend in the finger joint): the target's hand bones point along the source's fingers, frame by frame."""
    clip = _load(name)
    src = clip.skeleton
    for tgt in (humanoid(), scheme_skeleton("mixamo")):
        out = retarget(clip, tgt, verbose=False)
        ps, pt = clip.world_positions(), out.world_positions()
        for side in ("Left", "Right"):
            th = next(n for n in tgt.names if n.endswith(f"{side}Hand"))
            bt = pt[:, tgt.index(th + "_End")] - pt[:, tgt.index(th)]
            bs = ps[:, src.index(f"{side[0]}{fingers}")] - ps[:, src.index(f"{side}{hand}")]
            cos = np.sum(bt * bs, axis=1) / np.linalg.norm(bt, axis=1) / np.linalg.norm(bs, axis=1)
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() <= 1e-4, (tgt.names[0], side)
