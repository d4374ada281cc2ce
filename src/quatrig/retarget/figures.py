"""Humanoid skeletons named the way other tools name them (for tests, benchmarks and examples).

:func:`scheme_skeleton` builds quatrig's humanoid figure under another naming scheme — Mixamo, Unreal
Mannequin, SMPL, Unity Humanoid, LAFAN1, Bandai-Namco, 3ds Max Biped, Blender/Rigify — with that scheme's
spine length, optionally in an A-pose, in other units, with other proportions, and with rest rotations
on every joint (so local bone axes differ from the humanoid's while the rest figure stays the same).
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from ..quat import conj, from_axis_angle, random, rotate
from ..skeleton import Skeleton

__all__ = ["SCHEMES", "scheme_skeleton"]

# scheme → (root-above-hips or None, hips, spine chain, neck chain, head, side name pattern for each slot)
_SIDE = ("shoulder", "upper_arm", "lower_arm", "hand", "upper_leg", "lower_leg", "foot", "toe")
SCHEMES: dict[str, dict] = {
    "humanoid": dict(root=None, hips="Hips", spine=["Spine", "Spine1", "Chest"], neck=["Neck"], head="Head",
                     side=["{S}Shoulder", "{S}UpperArm", "{S}LowerArm", "{S}Hand", "{S}UpperLeg", "{S}LowerLeg",
                           "{S}Foot", "{S}Toe"]),
    "mixamo": dict(root=None, hips="mixamorig:Hips", spine=["mixamorig:Spine", "mixamorig:Spine1", "mixamorig:Spine2"],
                   neck=["mixamorig:Neck"], head="mixamorig:Head",
                   side=["mixamorig:{S}Shoulder", "mixamorig:{S}Arm", "mixamorig:{S}ForeArm", "mixamorig:{S}Hand",
                         "mixamorig:{S}UpLeg", "mixamorig:{S}Leg", "mixamorig:{S}Foot", "mixamorig:{S}ToeBase"]),
    "unreal": dict(root="root", hips="pelvis", spine=["spine_01", "spine_02", "spine_03"], neck=["neck_01"],
                   head="head", side=["clavicle_{s}", "upperarm_{s}", "lowerarm_{s}", "hand_{s}", "thigh_{s}",
                                      "calf_{s}", "foot_{s}", "ball_{s}"]),
    "smpl": dict(root=None, hips="pelvis", spine=["spine1", "spine2", "spine3"], neck=["neck"], head="head",
                 side=["{side}_collar", "{side}_shoulder", "{side}_elbow", "{side}_wrist", "{side}_hip",
                       "{side}_knee", "{side}_ankle", "{side}_foot"]),
    "smpl-caps": dict(root=None, hips="Pelvis", spine=["Spine1", "Spine2", "Spine3"], neck=["Neck"], head="Head",
                      side=["{L}_Collar", "{L}_Shoulder", "{L}_Elbow", "{L}_Wrist", "{L}_Hip", "{L}_Knee",
                            "{L}_Ankle", "{L}_Foot"]),
    "unity": dict(root=None, hips="Hips", spine=["Spine", "Chest", "UpperChest"], neck=["Neck"], head="Head",
                  side=["{S}Shoulder", "{S}UpperArm", "{S}LowerArm", "{S}Hand", "{S}UpperLeg", "{S}LowerLeg",
                        "{S}Foot", "{S}Toes"]),
    "lafan1": dict(root=None, hips="Hips", spine=["Spine", "Spine1", "Spine2"], neck=["Neck"], head="Head",
                   side=["{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand", "{S}UpLeg", "{S}Leg", "{S}Foot",
                         "{S}Toe"]),
    "bandai-namco": dict(root="joint_Root", hips="Hips", spine=["Spine", "Chest"], neck=["Neck"], head="Head",
                         side=["Shoulder_{L}", "UpperArm_{L}", "LowerArm_{L}", "Hand_{L}", "UpperLeg_{L}",
                               "LowerLeg_{L}", "Foot_{L}", "Toes_{L}"]),
    "biped": dict(root=None, hips="Bip01 Pelvis", spine=["Bip01 Spine", "Bip01 Spine1", "Bip01 Spine2"],
                  neck=["Bip01 Neck"], head="Bip01 Head",
                  side=["Bip01 {L} Clavicle", "Bip01 {L} UpperArm", "Bip01 {L} Forearm", "Bip01 {L} Hand",
                        "Bip01 {L} Thigh", "Bip01 {L} Calf", "Bip01 {L} Foot", "Bip01 {L} Toe0"]),
    "rigify": dict(root=None, hips="spine", spine=["spine.001", "spine.002", "spine.003"], neck=["spine.004"],
                   head="spine.006",
                   side=["shoulder.{L}", "upper_arm.{L}", "forearm.{L}", "hand.{L}", "thigh.{L}", "shin.{L}",
                         "foot.{L}", "toe.{L}"]),
}  # fmt: skip


def _side_name(pattern: str, side: str) -> str:
    return pattern.format(S=side.capitalize(), s=side[0], side=side, L=side[0].upper())


def scheme_skeleton(scheme: str = "mixamo", *, a_pose: float = 0.0, units: float = 1.0, proportions=None,
                    rest_rotations: bool = False, seed: int = 0) -> Skeleton:  # fmt: skip
    """quatrig's humanoid figure named and built as ``scheme`` names it.

    Parameters
    ----------
    scheme : str
        One of :data:`SCHEMES` ('mixamo', 'unreal', 'smpl', 'smpl-caps', 'unity', 'lafan1', 'bandai-namco',
        'biped', 'rigify', 'humanoid').
    a_pose : float
        Degrees the arms hang below the T-pose (45 for an A-pose), about the figure's forward axis.
    units : float
        Length of a metre (100 for centimetres, as Mixamo exports).
    proportions : dict slot → factor, optional
        Bone length factors ('upper_leg', 'lower_leg', 'upper_arm', 'lower_arm', 'spine', …; default 1).
    rest_rotations : bool
        Give every joint a random rest rotation (offsets compensated: the rest figure is unchanged, the
        local axes are not).
    seed : int
        Seed of those rotations.

    Examples
    --------
    >>> sk = scheme_skeleton("mixamo", a_pose=45, units=100)
    >>> sk.names[:3], round(float(sk.world_positions()[:, 1].max()), 1)
    (('mixamorig:Hips', 'mixamorig:Spine', 'mixamorig:Spine1'), 171.0)
    """
    if scheme not in SCHEMES:
        raise QuatrigError(f"unknown scheme {scheme!r}; known: {', '.join(SCHEMES)}")
    spec = SCHEMES[scheme]
    f = {"spine": 1.0, "neck": 1.0, "head": 1.0, "shoulder": 1.0, "upper_arm": 1.0, "lower_arm": 1.0, "hand": 1.0,
         "hip": 1.0, "upper_leg": 1.0, "lower_leg": 1.0, "foot": 1.0, "toe": 1.0}  # fmt: skip
    if proportions:
        unknown = set(proportions) - set(f)
        if unknown:
            raise QuatrigError(f"unknown proportion keys {sorted(unknown)}; known: {', '.join(f)}")
        f.update({k: float(v) for k, v in proportions.items()})
    joints: list[tuple[str, str | None, np.ndarray]] = []  # name, parent, world position
    leg_len = 0.42 * f["upper_leg"] + 0.41 * f["lower_leg"]
    hips_y = leg_len + 0.06 + 0.05 * f["hip"]
    if spec["root"]:
        joints.append((spec["root"], None, np.zeros(3)))
    hips = np.array([0.0, hips_y, 0.0])
    joints.append((spec["hips"], spec["root"], hips))
    n = len(spec["spine"])
    spine_len = 0.34 * f["spine"]
    prev, y = spec["hips"], hips_y
    for name in spec["spine"]:
        y += spine_len / n
        joints.append((name, prev, np.array([0.0, y, 0.0])))
        prev = name
    chest, chest_y = prev, y
    for name in spec["neck"]:
        y += 0.14 * f["neck"] / len(spec["neck"])
        joints.append((name, prev, np.array([0.0, y, 0.0])))
        prev = name
    head = np.array([0.0, y + 0.10 * f["neck"], 0.01])
    joints.append((spec["head"], prev, head))
    joints.append((spec["head"] + "_End", spec["head"], head + [0.0, 0.19 * f["head"], 0.0]))
    c, s_ = np.cos(np.radians(a_pose)), np.sin(np.radians(a_pose))
    for side, sx in (("left", 1.0), ("right", -1.0)):
        nm = [_side_name(p, side) for p in spec["side"]]
        sh = np.array([sx * 0.03, chest_y + 0.10, 0.0])
        ua = sh + [sx * 0.15 * f["shoulder"], 0.0, 0.0]
        arm_dir = np.array([sx * c, -s_, 0.0])
        la = ua + arm_dir * 0.28 * f["upper_arm"]
        hd = la + arm_dir * 0.25 * f["lower_arm"]
        joints += [(nm[0], chest, sh), (nm[1], nm[0], ua), (nm[2], nm[1], la), (nm[3], nm[2], hd),
                   (nm[3] + "_End", nm[3], hd + arm_dir * 0.09 * f["hand"])]  # fmt: skip
        ul = hips + [sx * 0.09, -0.05 * f["hip"], 0.0]
        ll = ul + [0.0, -0.42 * f["upper_leg"], 0.0]
        ft = ll + [0.0, -0.41 * f["lower_leg"], 0.0]
        toe = ft + [0.0, -0.06 * f["foot"], 0.12 * f["foot"]]
        joints += [(nm[4], spec["hips"], ul), (nm[5], nm[4], ll), (nm[6], nm[5], ft), (nm[7], nm[6], toe),
                   (nm[7] + "_End", nm[7], toe + [0.0, 0.0, 0.06 * f["toe"]])]  # fmt: skip
    names = [j[0] for j in joints]
    index = {nm: k for k, nm in enumerate(names)}
    parents = np.array([-1 if p is None else index[p] for _, p, _ in joints])
    world = np.array([x for _, _, x in joints]) * units
    ground = min(world[:, 1])  # feet on y = 0
    if spec["root"] is None:
        world[:, 1] -= ground
    else:
        world[1:, 1] -= ground
    ends = [nm.endswith("_End") for nm in names]
    rest = np.zeros((len(names), 4))
    rest[:, 0] = 1.0
    if rest_rotations:
        rest = random(len(names), np.random.default_rng(seed))
        rest[0] = from_axis_angle([0, 1, 0], 0.3)  # keep the root upright-ish but not identity
    # offsets so that the rest figure has these world positions whatever the rest rotations
    wrot = np.empty_like(rest)
    offsets = np.empty((len(names), 3))
    for j, p in enumerate(parents):
        if p < 0:
            wrot[j] = rest[j]
            offsets[j] = world[j]
        else:
            from ..quat import mul

            wrot[j] = mul(wrot[p], rest[j])
            offsets[j] = rotate(conj(wrot[p]), world[j] - world[p])
    return Skeleton(names, parents, offsets, rest_rotations=rest, end_sites=ends)
