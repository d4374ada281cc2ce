"""Mapping files and names: TOML overrides, errors with key and line, name normalisation."""

from __future__ import annotations

import pytest

from quatrig.errors import FormatError
from quatrig.figures import humanoid
from quatrig.retarget import joint_side, loads_mapping, mirror_name, normalize_name, resolve_mapping
from quatrig.retarget.figures import scheme_skeleton


def test_file_overrides_and_completes_the_automatic_mapping():
    src, tgt = humanoid(), scheme_skeleton("unreal")
    text = 'auto = true\n[map]\nball_l = false\nhead = "Neck"\n'
    m = loads_mapping(text, src, tgt)
    assert "ball_l" not in m.drives and m.drives["head"].a == "Neck" and m.origin["head"] == "file"
    assert m.drives["thigh_l"].a == "LeftUpperLeg" and m.origin["thigh_l"] == "auto"
    only = loads_mapping('auto = false\n[map]\npelvis = "Hips"\n', src, tgt)
    assert list(only.drives) == ["pelvis"]


@pytest.mark.parametrize("text,where", [
    ('auto = "yes"\n', "<string>:1: auto: expected true or false"),
    ('[map]\npelvis = "Hips"\nhead = 3\n', "<string>:3: map.head: expected a source joint name"),
    ('[map]\n\npelvis = "Hipz"\n', "<string>:3: map.pelvis: no joint 'Hipz' in the source skeleton (similar: Hips)"),
    ('[map]\nPelvis = "Hips"\n', "<string>:2: map.Pelvis: no joint 'Pelvis' in the target skeleton"),
    ('[mapping]\n', "<string>:1: mapping: unknown key"),
    ('[map\n', "<string>:1"),
])  # fmt: skip
def test_file_errors_name_the_key_and_line(text, where):
    with pytest.raises(FormatError) as info:
        loads_mapping(text, humanoid(), scheme_skeleton("unreal"))
    assert str(info.value).startswith(where)


def test_names_mode_and_dict_mode():
    sk = humanoid()
    assert resolve_mapping(sk, sk, "names").names()["LeftHand"] == "LeftHand"
    m = resolve_mapping(sk, sk, {"Hips": "Hips", "Spine": None})
    assert m.names() == {"Hips": "Hips"}


@pytest.mark.parametrize("name,side,key", [
    ("mixamorig:LeftUpLeg", "left", "upleg"), ("LeftUpLeg", "left", "upleg"), ("UpperLeg_R", "right", "upperleg"),
    ("L_Hip", "left", "hip"), ("left_hip", "left", "hip"), ("thigh_r", "right", "thigh"),
    ("upperarm_l", "left", "upperarm"),
    ("LHipJoint", "left", "hipjoint"), ("lhand", "left", "hand"), ("rShoulder", "right", "shoulder"),
    ("lowerback", None, "lowerback"), ("pelvis", None, "pelvis"), ("Bip01 L Thigh", "left", "thigh"),
    ("thigh.L", "left", "thigh"), ("DEF-forearm.R", "right", "forearm"), ("joint_Root", None, "root"),
    ("Skeleton_arm_joint_L__4_", "left", "armjoint"), ("LeftToe_End", "left", "toeend"),
])  # fmt: skip
def test_name_normalisation(name, side, key):
    assert joint_side(name) == side
    assert normalize_name(name) == key


def test_mirror_names():
    names = ["mixamorig:LeftHand", "mixamorig:RightHand", "Bip01 L Calf", "Bip01 R Calf", "lowerback", "LHipJoint",
             "RHipJoint"]  # fmt: skip
    assert mirror_name("mixamorig:LeftHand", names) == "mixamorig:RightHand"
    assert mirror_name("Bip01 R Calf", names) == "Bip01 L Calf"
    assert mirror_name("LHipJoint", names) == "RHipJoint"
    assert mirror_name("lowerback", names) is None


def test_structural_fallback_without_side_words():
    from quatrig.retarget import auto_slots

    sk = scheme_skeleton("humanoid", a_pose=30)
    names = [f"bone{k:02d}" for k in range(len(sk))]
    m = auto_slots(sk.replace(names=names))
    back = dict(zip(names, sk.names, strict=True))
    assert m.scheme == "structural" and "sides from the rest pose" in m.notes[0]
    found = {s: tuple(back[j] for j in js) for s, js in m.slots.items()}
    assert found == {s: js for s, js in auto_slots(sk).slots.items()}


def test_unreal_twist_ik_and_finger_bones_do_not_confuse_the_slots():
    import numpy as np

    from quatrig.retarget import auto_slots
    from quatrig.skeleton import Skeleton

    sk = scheme_skeleton("unreal", a_pose=40)
    names, parents, offsets = list(sk.names), list(sk.parents), list(sk.offsets)

    def add(name, parent, off):
        names.append(name)
        parents.append(names.index(parent))
        offsets.append(off)

    for s in ("l", "r"):
        add(f"upperarm_twist_01_{s}", f"upperarm_{s}", [0.1, 0, 0])
        add(f"thigh_twist_01_{s}", f"thigh_{s}", [0, -0.2, 0])
        for k, finger in enumerate(("thumb", "index", "middle", "ring", "pinky")):
            add(f"{finger}_01_{s}", f"hand_{s}", [0.03, 0, 0.01 * (k - 2)])
            add(f"{finger}_02_{s}", f"{finger}_01_{s}", [0.03, 0, 0])
    add("ik_foot_root", "root", [0, 0, 0])
    for s in ("l", "r"):
        add(f"ik_foot_{s}", "ik_foot_root", [0.1 if s == "l" else -0.1, 0.05, 0])
    add("ik_hand_root", "root", [0, 0, 0])
    add("ik_hand_gun", "ik_hand_root", [0.5, 1.2, 0])
    full = Skeleton(names, parents, np.array(offsets))
    assert auto_slots(full).slots == auto_slots(sk).slots


def test_python_dict_can_complete_the_automatic_mapping_like_a_file():
    src, tgt = humanoid(), scheme_skeleton("unreal")
    m = resolve_mapping(src, tgt, {"auto": True, "map": {"ball_l": "", "head": "Neck"}})
    assert "ball_l" not in m.drives and m.drives["head"].a == "Neck" and m.origin["head"] == "dict"
    assert m.drives["thigh_l"].a == "LeftUpperLeg"
    with pytest.raises(Exception, match="mapping map.head: no joint 'Nek'"):
        resolve_mapping(src, tgt, {"map": {"head": "Nek"}})
