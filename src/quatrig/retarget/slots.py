"""Canonical slots of a humanoid, joint-name normalisation, and the automatic slot finder.

A **slot** is a named place of the human body that every humanoid skeleton has, whatever its joints
are called: ``hips``, the ``spine`` chain (hips excluded, up to the chest where the arms attach), the
``neck`` chain, ``head``, and per side ``shoulder`` (clavicle), ``upper_arm``, ``lower_arm``, ``hand``,
``upper_leg``, ``lower_leg``, ``foot``, ``toe`` — the slots of Unity's Humanoid avatar and of
MotionBuilder's HumanIK characterisation, without fingers.

:func:`auto_slots` finds them from names and structure together:

1. **Names** give each joint a side and a body-part word after normalisation: namespaces and rig
   prefixes go (``mixamorig:``, ``Bip01``, ``b_``, ``joint_``, ``DEF-``), camel case and separators
   split words, and ``Left``/``L``/``_l``/``.L``/``l`` (glued: ``lHip``, ``lhand``) give the side.  So CMU
   (``LeftUpLeg``, ``LHipJoint``, ``lhand``), Bandai-Namco (``UpperLeg_L``), Mixamo (``mixamorig:LeftArm``,
   with or without the prefix), SMPL/SMPL-H/SMPL-X (``L_Hip``, ``left_hip``, ``pelvis``), LAFAN1/Ubisoft
   (``LeftUpLeg``), Unreal (``thigh_l``, ``upperarm_r``), Unity Humanoid (``LeftUpperLeg``) and
   quatrig's humanoid read alike.
2. **Structure** gives the roles: the joints of one side whose parent is not of that side start a
   *limb*; a side's leg is the limb with leg words (or attached nearer the root), its arm the other;
   ``hips`` is where the two legs meet, the chest (top of ``spine``) where the two arms meet, ``head``
   the joint named so above the chest (else the top of the centre line).  Along a limb the hand
   (first ``hand``/``wrist``) or the foot (first ``foot``/``ankle``) is found by name, else by counting
   from the end, and the others by counting back from it (so CMU's ``LeftShoulder`` — an upper arm —
   and Mixamo's ``LeftShoulder`` — a clavicle — both land right).
3. **Structural fallback**: a skeleton with no side words at all gets its sides from the rest pose
   (the figure's left, from its up direction and the way its toes point).

Skeletons that are not human say so (:class:`NotHumanoid`): a figure whose spine lies horizontal and
whose "hands" reach the ground (a quadruped such as Khronos' Fox), one with a tail, or one without two
arms and two legs.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import QuatrigError

__all__ = [
    "SLOTS",
    "SIDE_SLOTS",
    "CHAIN_SLOTS",
    "SlotMap",
    "NotHumanoid",
    "auto_slots",
    "normalize_name",
    "joint_side",
    "mirror_name",
]

#: Slots of each side (prefixed ``left_`` / ``right_``), from the torso outwards.
SIDE_SLOTS: tuple[str, ...] = ("shoulder", "upper_arm", "lower_arm", "hand", "upper_leg", "lower_leg", "foot", "toe")
#: Slots that hold a chain of joints (any length, possibly empty).
CHAIN_SLOTS: tuple[str, ...] = ("spine", "neck")
#: Every slot, in the order tables list them.
SLOTS: tuple[str, ...] = (
    ("hips", "spine", "neck", "head") + tuple(f"left_{s}" for s in SIDE_SLOTS) + tuple(f"right_{s}" for s in SIDE_SLOTS)
)


class NotHumanoid(QuatrigError):
    """The skeleton is not a human figure (or its human slots cannot be found); ``reason`` says why."""

    def __init__(self, message: str, reason: str = "") -> None:
        super().__init__(message)
        self.reason = reason or message


# --------------------------------------------------------------------------- names

_PREFIXES = re.compile(
    r"^(mixamorig\d*|bip\d*|bip\d+\s|biped|def|org|mch|drv|b|j|jnt|joint|bn|bone|skel|skeleton|cc_base|rig|"
    r"armature|char|ctrl|sk|smplx?|smplh)[\s_.\-]+",
    re.IGNORECASE,
)
_CAMEL = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_LEFT = {"l", "left", "lft", "lt"}
_RIGHT = {"r", "right", "rgt", "rt"}

#: Words that mark a joint of the leg / the arm (after normalisation).
_LEG_WORDS = {"leg", "upleg", "thigh", "hip", "knee", "shin", "calf", "foot", "ankle", "toe", "toes", "ball",
              "heel", "hipjoint", "femur", "tibia", "uplegjoint"}  # fmt: skip
_ARM_WORDS = {"arm", "shoulder", "clavicle", "collar", "elbow", "hand", "wrist", "finger", "fingers", "thumb",
              "index", "middle", "ring", "pinky", "humerus", "radius", "forearm", "upperarm", "lowerarm",
              "scapula", "palm"}  # fmt: skip
#: Joints that are not part of the body's main chains (ignored when looking for limbs and chains).
_IGNORE_WORDS = {"eye", "eyes", "ear", "jaw", "tongue", "twist", "roll", "ik", "pole", "target", "helper",
                 "prop", "weapon", "end", "nub", "tip", "site", "top", "headtop", "dummy", "null", "socket",
                 "attach", "breast", "hair", "cloth", "skirt", "cape", "tail", "wing"}  # fmt: skip
_FOOT_WORDS = {"foot", "ankle"}
_TOE_WORDS = {"toe", "toes", "ball", "toebase", "toejoint"}
_HAND_WORDS = {"hand", "wrist"}
_HEAD_WORDS = {"head"}
_NECK_WORDS = {"neck"}
_HIPS_WORDS = {"hips", "pelvis", "hip"}
_NONHUMAN_WORDS = {"tail", "wing", "tentacle", "antenna", "paw", "hoof", "fin"}

_GLUED = sorted(_LEG_WORDS | _ARM_WORDS | {"shin", "shldr", "up", "low", "humerus"}, key=len, reverse=True)


def _strip_prefix(name: str) -> str:
    name = re.split(r"[:|]", name)[-1]  # namespaces: mixamorig:Hips, rig|Hips
    for _ in range(2):
        m = _PREFIXES.match(name)
        if not m or m.end() >= len(name):
            break
        name = name[m.end() :]
    return name


def _words(name: str) -> list[str]:
    """Lowercase words of a joint name: namespace/prefix dropped, separators and camel case split."""
    base = _strip_prefix(name)
    out: list[str] = []
    for part in re.split(r"[\s_.\-:|]+", base):
        if not part:
            continue
        out.extend(w.lower() for w in _CAMEL.findall(part))
    return out


def _split_glued(word: str) -> tuple[str | None, str]:
    """'lhand' → ('left', 'hand'); 'rhip' → ('right', 'hip'); 'lowerback' stays (no known word after 'l')."""
    if len(word) > 2 and word[0] in "lr":
        rest = word[1:]
        for w in _GLUED:
            if rest == w or (rest.startswith(w) and rest[len(w) :].isdigit()):
                return ("left" if word[0] == "l" else "right"), rest
    return None, word


def joint_side(name: str) -> str | None:
    """'left', 'right' or None for a joint name, from its words (``LeftArm``, ``L_Hip``, ``thigh_l``, ``lhand``).

    Examples
    --------
    >>> [joint_side(n) for n in ["mixamorig:LeftArm", "UpperLeg_R", "thigh_l", "lHip", "lhand", "lowerback"]]
    ['left', 'right', 'left', 'left', 'left', None]
    """
    return _analyse(name)[0]


def normalize_name(name: str) -> str:
    """Side-free, prefix-free, lowercase body-part key of a joint name (what the schemes share).

    Examples
    --------
    >>> [normalize_name(n) for n in ["mixamorig:LeftUpLeg", "UpperLeg_L", "L_Hip", "thigh_l", "b_LeftLeg01_015"]]
    ['upleg', 'upperleg', 'hip', 'thigh', 'leg']
    """
    return _analyse(name)[1]


def _analyse(name: str) -> tuple[str | None, str, list[str]]:
    words = _words(name)
    side = None
    rest: list[str] = []
    for w in words:
        if w in _LEFT and side is None:
            side = "left"
            continue
        if w in _RIGHT and side is None:
            side = "right"
            continue
        if w.startswith("left") and len(w) > 4:
            side, w = side or "left", w[4:]
        elif w.startswith("right") and len(w) > 5:
            side, w = side or "right", w[5:]
        else:
            s, w2 = _split_glued(w)
            if s is not None and side is None:
                side, w = s, w2
        rest.append(w)
    core = [w for w in rest if not w.isdigit()]
    return side, "".join(core), core


_SWAP = [("Left", "Right"), ("left", "right"), ("LEFT", "RIGHT")]


def mirror_name(name: str, names) -> str | None:
    """The joint of ``names`` on the other side of ``name`` (None when the joint is central or has no twin).

    Tries the usual spellings in place (``Left``↔``Right``, ``_L``↔``_R``, ``.l``↔``.r``, ``L_``↔``R_``,
    a leading ``l``/``r``) and keeps the first one that exists.

    Examples
    --------
    >>> names = ["Hips", "LeftArm", "RightArm", "UpperLeg_L", "UpperLeg_R", "lHip", "rHip", "thigh_l", "thigh_r"]
    >>> [mirror_name(n, names) for n in ["LeftArm", "UpperLeg_R", "lHip", "thigh_l", "Hips"]]
    ['RightArm', 'UpperLeg_L', 'rHip', 'thigh_r', None]
    """
    names = set(names)
    side = joint_side(name)
    if side is None:
        return None
    candidates = []
    for a, b in _SWAP:
        if a in name:
            candidates.append(name.replace(a, b))
        if b in name:
            candidates.append(name.replace(b, a))
    pairs = [("L", "R"), ("l", "r")]
    for a, b in pairs:
        for x, y in ((a, b), (b, a)):
            # as a separate token: _L, .L, L_, L. at either end or between separators
            pat = re.compile(rf"(?<![A-Za-z]){x}(?![a-z])")
            if pat.search(name):
                candidates.append(pat.sub(y, name))
            pat2 = re.compile(rf"(?<=[:|]){x}(?=[A-Z])|^{x}(?=[A-Z])")
            if pat2.search(name):
                candidates.append(pat2.sub(y, name))
    for c in candidates:
        if c != name and c in names and joint_side(c) not in (None, side):
            return c
    return None


# --------------------------------------------------------------------------- slot maps


@dataclass
class SlotMap:
    """Where each canonical slot is in one skeleton.

    Attributes
    ----------
    slots : dict slot → tuple of joint names
        One joint for a single slot; the joints in order (root first) for the chain slots ``spine``
        and ``neck`` (possibly empty).  Missing slots are absent.
    scheme : str
        The naming scheme recognised ('cmu', 'mixamo', 'bandai-namco', 'smpl', 'unreal', 'humanoid',
        'games105', 'generic', 'structural').
    body_frame : (3, 3) ndarray
        Rows: the figure's left, up and forward directions in the rest pose (world).
    notes : list of str
        What was decided and why (printed by ``--show-map``).
    """

    slots: dict[str, tuple[str, ...]]
    scheme: str = "generic"
    body_frame: np.ndarray = field(default_factory=lambda: np.eye(3)[[0, 1, 2]])
    notes: list[str] = field(default_factory=list)

    def joint(self, slot: str) -> str | None:
        """The joint of a single slot (the top of a chain), or None."""
        js = self.slots.get(slot, ())
        return js[-1] if js else None

    def found(self) -> list[str]:
        """Slots with at least one joint, in :data:`SLOTS` order."""
        return [s for s in SLOTS if self.slots.get(s)]

    def slot_of(self) -> dict[str, str]:
        """joint name → slot (chain joints as ``spine[0]``, ``spine[1]`` …)."""
        out = {}
        for s, js in self.slots.items():
            if s in CHAIN_SLOTS:
                for k, j in enumerate(js):
                    out[j] = f"{s}[{k}]"
            elif js:
                out[js[0]] = s
        return out

    def table(self) -> str:
        """One line per slot: ``slot  joint(s)``."""
        lines = []
        for s in SLOTS:
            js = self.slots.get(s)
            if js is None:
                lines.append(f"  {s:16s} -")
            else:
                lines.append(f"  {s:16s} {', '.join(js) if js else '(none)'}")
        return "\n".join(lines)


def _scheme(names: list[str]) -> str:
    """The naming scheme a skeleton's names look like (a label for messages; roles never depend on it)."""
    low = {n.lower() for n in names}
    if any(n.startswith("mixamorig") for n in low):
        return "mixamo"
    if "lhipjoint" in low or "lowerback" in low or "lcollar" in low:
        return "cmu"
    if "joint_root" in low or "upperleg_l" in low:
        return "bandai-namco"
    if "pelvis" in low and ({"l_hip", "left_hip"} & low):
        return "smpl"
    if "thigh_l" in low or "upperarm_l" in low:
        return "unreal"
    if {"leftupperleg", "leftlowerarm", "lefttoe", "chest"} <= low and "hips" in low:
        return "humanoid"
    if {"leftupperleg", "leftlowerleg"} <= low:
        return "unity"
    if "rootjoint" in low and "lhip" in low:
        return "games105"
    if "leftupleg" in low and "leftforearm" in low:
        return "lafan1" if "spine2" in low or "lefttoe" in low else "cmu"
    if any(n.startswith("bip01") for n in low):
        return "biped"
    if "thigh.l" in low or "upper_arm.l" in low:
        return "rigify"
    return "generic"


def _rest_positions(skeleton) -> np.ndarray:
    return skeleton.world_positions()


def auto_slots(skeleton, *, name: str = "skeleton", positions=None) -> SlotMap:
    """Find the canonical slots of a humanoid skeleton (names first, structure to decide the roles).

    Parameters
    ----------
    skeleton : Skeleton
    name : str
        What to call the skeleton in messages (e.g. its file name).
    positions : (J, 3) array_like, optional
        World joint positions of a pose to judge the figure by (default the rest pose; a clip's first
        frame is better when the rest pose is degenerate, as in Bandai-Namco files).

    Returns
    -------
    SlotMap

    Raises
    ------
    NotHumanoid
        When the figure is not human (a quadruped, a tail, no two arms and two legs), with the reason.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> m = auto_slots(humanoid())
    >>> m.slots["spine"], m.joint("left_hand"), m.scheme
    (('Spine', 'Spine1', 'Chest'), 'LeftHand', 'humanoid')
    """
    sk = skeleton
    names = list(sk.names)
    n = len(names)
    parents = sk.parents
    pos = _rest_positions(sk) if positions is None else np.asarray(positions, dtype=np.float64)
    info = [_analyse(x) for x in names]
    side = [i[0] for i in info]
    words = [set(i[2]) | {i[1]} for i in info]
    ends = np.asarray(sk.end_sites, dtype=bool)
    ignore = np.array([ends[j] or bool(words[j] & _IGNORE_WORDS) or names[j].lower().endswith("_end")
                       for j in range(n)])  # fmt: skip
    notes: list[str] = []
    children = [sk.children(j) for j in range(n)]

    nonhuman = sorted({w for j in range(n) for w in words[j] & _NONHUMAN_WORDS})
    if nonhuman:
        raise NotHumanoid(
            f"{name} is not a human skeleton: it has {'/'.join(nonhuman)} joints "
            f"({', '.join(names[j] for j in range(n) if words[j] & _NONHUMAN_WORDS)[:80]}); "
            "give a mapping (a dict or a TOML file) to retarget it anyway",
            reason=f"{'/'.join(nonhuman)} joints",
        )
    if not any(s is not None for j, s in enumerate(side) if not ignore[j]):
        side = _sides_from_structure(sk, pos, ignore, notes)
        scheme = "structural"
    else:
        scheme = _scheme(names)

    # limbs: maximal same-side subtrees whose root's parent is not of that side
    limbs: dict[str, list[list[int]]] = {"left": [], "right": []}
    for j in range(n):
        if ignore[j] or side[j] is None:
            continue
        p = parents[j]
        if p < 0 or side[p] != side[j]:
            limbs[side[j]].append(j)
    legs: dict[str, int] = {}
    arms: dict[str, int] = {}
    depth = sk.depth
    for s in ("left", "right"):
        cands = [r for r in limbs[s] if _limb_size(r, children, side, ignore) >= 2 or _is_leg(r, words, children)]
        if len(cands) < 2:
            found = ", ".join(names[r] for r in limbs[s]) or "none"
            raise NotHumanoid(
                f"{name}: expected two {s} limbs (an arm and a leg), found {found}; "
                "give a mapping (a dict or a TOML file) to retarget it",
                reason=f"no {s} arm and leg",
            )
        leg_score = [_score(r, children, words, ignore, side, _LEG_WORDS) for r in cands]
        arm_score = [_score(r, children, words, ignore, side, _ARM_WORDS) for r in cands]
        # the leg: most leg words, then attached nearest the root; the arm: most arm words among the rest
        leg = max(range(len(cands)), key=lambda k: (leg_score[k] - arm_score[k], -depth[cands[k]]))
        rest = [k for k in range(len(cands)) if k != leg]
        arm = max(rest, key=lambda k: (arm_score[k] - leg_score[k], _limb_size(cands[k], children, side, ignore)))
        legs[s], arms[s] = cands[leg], cands[arm]

    hips = _lca(sk, legs["left"], legs["right"])
    chest = _lca(sk, arms["left"], arms["right"])
    if hips is None or chest is None:
        raise NotHumanoid(f"{name}: the two legs (or arms) are in different trees; not a single figure")
    if hips in sk.ancestors(chest) or hips == chest:
        spine = _path_down(sk, hips, chest)[1:]
    else:
        raise NotHumanoid(f"{name}: the arms ({names[chest]}) do not hang above the legs ({names[hips]})")
    if hips == chest:
        spine = []
    # hips named as such may sit below the legs' meeting point (Bandai: joint_Root → Hips); keep the LCA
    slots: dict[str, tuple[str, ...]] = {"hips": (names[hips],)}
    # head: a 'head' joint on the centre line above the chest, else the centre line's top
    centre = _centre_line(chest, children, side, ignore, words)
    head_k = next((k for k, j in enumerate(centre) if words[j] & _HEAD_WORDS), None)
    if head_k is None and centre:
        head_k = len(centre) - 1
        notes.append(f"no joint named head: took {names[centre[head_k]]}, the top of the centre line")
    if head_k is None:
        raise NotHumanoid(f"{name}: nothing above the chest ({names[chest]}); no neck or head")
    # the chest is where the arms meet; spine joints above it that carry the neck too are rare
    slots["spine"] = tuple(names[j] for j in spine)
    slots["neck"] = tuple(names[j] for j in centre[:head_k])
    slots["head"] = (names[centre[head_k]],)
    for s in ("left", "right"):
        leg = _main_line(legs[s], children, side, ignore, words, _FOOT_WORDS | _TOE_WORDS)
        arm = _main_line(arms[s], children, side, ignore, words, _HAND_WORDS)
        _assign_leg(leg, s, names, words, slots)
        _assign_arm(arm, s, names, words, slots)
    frame = body_frame(sk, slots, pos)
    _check_human(name, sk, slots, pos, frame)
    return SlotMap(slots, scheme, frame, notes)


def _limb_size(r, children, side, ignore) -> int:
    count, stack = 0, [r]
    while stack:
        j = stack.pop()
        if ignore[j]:
            continue
        count += 1
        stack.extend(c for c in children[j] if side[c] == side[r])
    return count


def _is_leg(r, words, children) -> bool:
    return bool(words[r] & _LEG_WORDS)


def _score(r, children, words, ignore, side, vocab) -> int:
    score, stack = 0, [r]
    while stack:
        j = stack.pop()
        if ignore[j]:
            continue
        score += bool(words[j] & vocab)
        stack.extend(c for c in children[j] if side[c] == side[r])
    return score


def _lca(sk, a: int, b: int) -> int | None:
    up_a = [a] + sk.ancestors(a)
    up_b = set([b] + sk.ancestors(b))
    for j in up_a[1:] if a != b else up_a:
        if j in up_b:
            return j
    return None


def _path_down(sk, top: int, bottom: int) -> list[int]:
    path = [bottom]
    while path[-1] != top:
        path.append(int(sk.parents[path[-1]]))
    return path[::-1]


def _subtree_size(j, children, ignore) -> int:
    count, stack = 0, [j]
    while stack:
        k = stack.pop()
        if not ignore[k]:
            count += 1
        stack.extend(children[k])
    return count


def _centre_line(chest, children, side, ignore, words) -> list[int]:
    """Unsided joints above the chest, following the child with a neck/head word, else the biggest subtree."""
    line, j = [], chest
    while True:
        kids = [c for c in children[j] if side[c] is None and not ignore[c]]
        if not kids:
            return line
        named = [c for c in kids if words[c] & (_NECK_WORDS | _HEAD_WORDS)]
        j = named[0] if named else max(kids, key=lambda c: _subtree_size(c, children, ignore))
        line.append(j)


def _main_line(root, children, side, ignore, words, stop_words) -> list[int]:
    """A limb's joints from its root outwards: at a branch, the child whose subtree has the stop word
    (hand, foot), else the biggest; stops at a joint whose children all branch off (a hand's fingers)."""
    line, j = [root], root
    while True:
        kids = [c for c in children[j] if side[c] == side[root] and not ignore[c]]
        if not kids:
            return line
        if len(kids) > 1:
            if words[j] & stop_words:  # a hand or foot with several digits: stop here
                return line
            with_stop = [c for c in kids if _has_word(c, children, words, stop_words)]
            if len(with_stop) == 1:
                j = with_stop[0]
            else:  # fingers/toes: the hand or foot is this joint
                return line
        else:
            j = kids[0]
        line.append(j)


def _has_word(j, children, words, vocab) -> bool:
    stack = [j]
    while stack:
        k = stack.pop()
        if words[k] & vocab:
            return True
        stack.extend(children[k])
    return False


def _assign_leg(line, s, names, words, slots) -> None:
    foot = next((k for k, j in enumerate(line) if words[j] & _FOOT_WORDS), None)
    if foot is None:
        toe_named = next((k for k, j in enumerate(line) if words[j] & _TOE_WORDS), None)
        if toe_named is not None and toe_named > 0:
            foot = toe_named - 1
        else:
            foot = len(line) - 2 if len(line) >= 4 else len(line) - 1
    if foot + 1 < len(line):
        slots[f"{s}_toe"] = (names[line[foot + 1]],)
    slots[f"{s}_foot"] = (names[line[foot]],)
    if foot >= 1:
        slots[f"{s}_lower_leg"] = (names[line[foot - 1]],)
    if foot >= 2:
        slots[f"{s}_upper_leg"] = (names[line[foot - 2]],)


def _assign_arm(line, s, names, words, slots) -> None:
    hand = next((k for k, j in enumerate(line) if words[j] & _HAND_WORDS), None)
    if hand is None:
        hand = len(line) - 1
    slots[f"{s}_hand"] = (names[line[hand]],)
    if hand >= 1:
        slots[f"{s}_lower_arm"] = (names[line[hand - 1]],)
    if hand >= 2:
        slots[f"{s}_upper_arm"] = (names[line[hand - 2]],)
    if hand >= 3:
        slots[f"{s}_shoulder"] = (names[line[hand - 3]],)


def _unit(v, fallback=None) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    nv = np.linalg.norm(v)
    if nv < 1e-12:
        return np.asarray(fallback, dtype=np.float64) if fallback is not None else v
    return v / nv


def body_frame(skeleton, slots: dict, positions=None) -> np.ndarray:
    """(3, 3) rows left, up, forward of the figure in a pose (default: rest), from its slots.

    up: hips → chest (top of the spine, else the head); left: right → left upper legs (else upper arms,
    shoulders), made perpendicular to up; forward = left × up (right-handed: the humanoid's left +X, up +Y,
    forward +Z).
    """
    sk = skeleton
    pos = sk.world_positions() if positions is None else np.asarray(positions, dtype=np.float64)

    def at(slot):
        js = slots.get(slot)
        return pos[sk.index(js[-1])] if js else None

    hips = at("hips")
    top = at("spine") if slots.get("spine") else at("head")
    if top is None:
        top = at("neck")
    up = _unit(top - hips, [0.0, 1.0, 0.0]) if top is not None else np.array([0.0, 1.0, 0.0])
    left = None
    for a in ("upper_leg", "upper_arm", "shoulder", "foot", "hand"):
        pl, pr = at(f"left_{a}"), at(f"right_{a}")
        if pl is not None and pr is not None:
            d = pl - pr
            d = d - np.dot(d, up) * up
            if np.linalg.norm(d) > 1e-9 * max(1.0, np.linalg.norm(pl)):
                left = _unit(d)
                break
    if left is None:
        left = _unit(np.cross(up, [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0])
    fwd = _unit(np.cross(left, up))
    left = np.cross(up, fwd)
    return np.stack([left, up, fwd])


def _check_human(name, sk, slots, pos, frame) -> None:
    """Posture checks on a pose whose geometry is usable: an upright spine, hands above the knees."""
    y = pos[:, 1]
    ext = np.ptp(pos, axis=0)
    if not ext.max() > 0 or ext[1] < 0.35 * ext.max():
        return  # a degenerate (flat) rest pose tells nothing about posture
    hips = pos[sk.index(slots["hips"][0])]
    head = pos[sk.index(slots["head"][0])]
    spine = head - hips
    reasons = []
    if abs(spine[1]) < 0.5 * np.linalg.norm(spine):
        reasons.append("its spine (hips → head) lies horizontal")
    knees = [pos[sk.index(slots[f"{s}_lower_leg"][0])][1] for s in ("left", "right") if slots.get(f"{s}_lower_leg")]
    hands = [pos[sk.index(slots[f"{s}_hand"][0])][1] for s in ("left", "right") if slots.get(f"{s}_hand")]
    if knees and hands and max(hands) < min(knees):
        reasons.append("its 'hands' reach the ground below its knees")
    if spine[1] < 0 and abs(spine[1]) >= 0.5 * np.linalg.norm(spine) and y.max() > hips[1]:
        reasons.append("its head hangs below its hips")
    if len(reasons) >= 2:  # one sign alone may be a degenerate rest pose (Bandai-Namco: every bone along X)
        raise NotHumanoid(
            f"{name} is not a human figure: {' and '.join(reasons)} (a quadruped?); "
            "give a mapping (a dict or a TOML file) to retarget it anyway",
            reason=" and ".join(reasons),
        )


def _sides_from_structure(sk, pos, ignore, notes) -> list[str | None]:
    """Sides without side words: branches of the root side by side across the figure's rest pose.

    The root's descendants branch into the legs (down) and the spine (up); the chest's into the arms and the
    neck.  A branch is sided by the sign of its first joint's offset along the figure's left (X for a figure
    facing +Z, the convention of BVH and glTF characters).
    """
    n = len(sk)
    side: list[str | None] = [None] * n
    children = [sk.children(j) for j in range(n)]
    left_axis = np.array([1.0, 0.0, 0.0])
    for j in range(n):
        kids = [c for c in children[j] if not ignore[c]]
        if len(kids) < 3:
            continue
        xs = [float(np.dot(pos[c] - pos[j], left_axis)) for c in kids]
        span = max(abs(x) for x in xs)
        if span <= 0:
            continue
        for c, x in zip(kids, xs, strict=True):
            if abs(x) > 0.2 * span:
                s = "left" if x > 0 else "right"
                for k in sk.subtree(c):
                    side[k] = s
    notes.append("no side words in the joint names: sides from the rest pose (left = +X)")
    return side
