"""Human joint limits: ranges of motion from the biomechanics literature, placed on a skeleton by its names.

:func:`human_limits` finds the limbs of a humanoid skeleton (the built-in one, CMU, Bandai-Namco, Mixamo,
LAFAN1 and similar BVH rigs) from joint names and the tree: the knee (``knee``, ``LowerLeg``, ``Leg``,
``shin``, ``calf``) and elbow (``elbow``, ``ForeArm``, ``LowerArm``) by name, then thigh, ankle and toe,
upper arm, wrist and clavicle by their place around them; the spine is the path from the root to the
clavicles, the neck and head by name.  Knees, elbows and toes become hinges, the other joints elliptical
cones with twist ranges, laid out with the figure's own directions (up = +Y; left from the right limb to
the left one; forward = left × up), so the same ranges fit any rest orientation of the bones.

Ranges (degrees, active motion of healthy adults; the spine's and neck's ranges are shared among their
joints).  Sources: American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and
Recording* (1965; the "AAOS" averages); C. C. Norkin & D. J. White, *Measurement of Joint Motion: A Guide
to Goniometry* (5th ed., 2016); J. M. Soucie et al., "Range of motion measurements: reference values and
a database for comparison studies", *Haemophilia* 17 (2011) 500–507.

=================  ===========================================================================
joint              range (from a T-pose rest, limb straight)
=================  ===========================================================================
hip (thigh)        flexion 120, extension 30, abduction 45, adduction 30, rotation ±45
knee               hinge, flexion 0–135 (5 of hyperextension allowed)
ankle              dorsiflexion 20, plantarflexion 50, forefoot ab/adduction ±15,
                   inversion 35, eversion 15
toe (MTP)          hinge, extension 70, flexion 40
clavicle           elevation 40, depression 10, protraction / retraction 20, rotation ±20
shoulder           flexion to 180 (arm overhead), to the side (adduction), horizontal flexion 130,
                   horizontal extension 45, external rotation 90, internal rotation 70
elbow              hinge, flexion 0–150 (5 of hyperextension allowed)
wrist              flexion 80, extension 70, radial deviation 20, ulnar deviation 30,
                   pronation / supination ±80 (the forearm's, carried by the wrist)
spine (total)      flexion 80, extension 25, lateral bending ±35, rotation ±45
neck + head        flexion 50, extension 60, lateral bending ±45, rotation ±70
=================  ===========================================================================

Fingers, the root and joints not recognised stay free.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..errors import QuatrigError
from .limits import JointLimit, Limits, cone, hinge

__all__ = ["human_limits", "limb_roles"]

_KNEE = re.compile(r"knee|lower_?leg|shin|calf|^leg$|^leg\d$", re.IGNORECASE)
_ELBOW = re.compile(r"elbow|fore_?arm|lower_?arm", re.IGNORECASE)
_WRIST = re.compile(r"hand|wrist", re.IGNORECASE)
_ANKLE = re.compile(r"foot|ankle", re.IGNORECASE)
_CLAVICLE = re.compile(r"shoulder|clavicle|collar", re.IGNORECASE)
_NECK = re.compile(r"neck", re.IGNORECASE)
_HEAD = re.compile(r"head", re.IGNORECASE)
_FINGER = re.compile(r"thumb|index|middle|ring|pinky|finger", re.IGNORECASE)
_END = re.compile(r"(_?end(site)?\d*|_nub|nub|tip|top)$", re.IGNORECASE)
_LEFT = re.compile(r"left|(^|[_.\s:])l($|[_.\s\d])|^l(?=[A-Z])", re.IGNORECASE)
_RIGHT = re.compile(r"right|(^|[_.\s:])r($|[_.\s\d])|^r(?=[A-Z])", re.IGNORECASE)


def _bare(name: str) -> str:
    """The name without a namespace (``mixamorig:``) and side words (Left, _L, l-prefix)."""
    n = name.split(":")[-1]
    n = re.sub(r"left|right", "", n, flags=re.IGNORECASE)
    n = re.sub(r"(^|[_.\s])[lLrR]($|[_.\s])", r"\1\2", n)
    n = re.sub(r"^[lr](?=[A-Z])", "", n)
    return n.strip("_. ")


def _side(name: str) -> int:
    """+1 left, -1 right, 0 unknown (from the name)."""
    n = name.split(":")[-1]
    left = bool(re.search(r"left", n, re.IGNORECASE) or re.search(r"(^|[_.\s])[lL]($|[_.\s\d])", n)
                or re.match(r"^[lL](?=[A-Z])", n))  # fmt: skip
    right = bool(re.search(r"right", n, re.IGNORECASE) or re.search(r"(^|[_.\s])[rR]($|[_.\s\d])", n)
                 or re.match(r"^[rR](?=[A-Z])", n))  # fmt: skip
    return 1 if left and not right else (-1 if right and not left else 0)


def _real_children(sk, j: int) -> list[int]:
    return [c for c in sk.children(j) if not sk.end_sites[c]]


def limb_roles(skeleton) -> dict[int, tuple[str, int]]:
    """Joint index → (role, side) for the recognised joints of a humanoid skeleton.

    Roles: ``hip``, ``knee``, ``ankle``, ``toe``, ``pelvis``, ``clavicle``, ``shoulder``, ``elbow``,
    ``wrist``, ``spine``, ``neck``, ``head``; side +1 left, -1 right, 0 centre.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> roles = limb_roles(sk)
    >>> roles[sk.index("LeftLowerLeg")], roles[sk.index("RightUpperArm")]
    (('knee', 1), ('shoulder', -1))
    """
    sk = skeleton
    roles: dict[int, tuple[str, int]] = {}
    ends = sk.end_sites
    names = sk.names
    bare = [_bare(n) for n in names]
    real = [j for j in range(len(sk)) if not ends[j] and sk.parents[j] >= 0]

    knees = [j for j in real if _KNEE.search(bare[j]) and not _FINGER.search(bare[j])]
    if not knees:  # a foot's parent
        knees = [int(sk.parents[j]) for j in real if _ANKLE.search(bare[j]) and sk.parents[j] >= 0]
    elbows = [j for j in real if _ELBOW.search(bare[j])]
    if not elbows:
        elbows = [int(sk.parents[j]) for j in real if _WRIST.search(bare[j]) and not _FINGER.search(bare[j])]
    # knees and elbows whose parent is itself a knee/elbow candidate are not (e.g. "LeftLeg" under "LeftUpLeg")
    knees = [j for j in dict.fromkeys(knees) if int(sk.parents[j]) not in knees]
    elbows = [j for j in dict.fromkeys(elbows) if int(sk.parents[j]) not in elbows]
    spine_stop: set[int] = set()
    for k in knees:
        side = _side(names[k])
        roles[k] = ("knee", side)
        thigh = int(sk.parents[k])
        if thigh >= 0 and sk.parents[thigh] >= 0:
            roles[thigh] = ("hip", side)
            pelvis = int(sk.parents[thigh])
            if sk.parents[pelvis] >= 0 and len(_real_children(sk, pelvis)) == 1:
                roles[pelvis] = ("pelvis", side)  # CMU LHipJoint: a bone from the hips to the thigh
        kids = _real_children(sk, k)
        if kids:
            ankle = kids[0]
            roles[ankle] = ("ankle", side)
            toes = _real_children(sk, ankle)
            if toes:
                roles[toes[0]] = ("toe", side)
    for e in elbows:
        side = _side(names[e])
        roles[e] = ("elbow", side)
        upper = int(sk.parents[e])
        if upper >= 0 and sk.parents[upper] >= 0:
            roles[upper] = ("shoulder", side)
            clav = int(sk.parents[upper])
            if sk.parents[clav] >= 0 and _CLAVICLE.search(bare[clav]) and clav not in roles:
                roles[clav] = ("clavicle", side)
                spine_stop.add(int(sk.parents[clav]))
            else:
                spine_stop.add(clav)
        kids = [c for c in _real_children(sk, e) if not _FINGER.search(bare[c])]
        if kids:
            roles[kids[0]] = ("wrist", side)
    # spine: from the arms' attachment down to the root (the root itself stays free), stopping at the
    # joints that carry the legs (a pelvis under a root joint, as in Bandai-Namco's joint_Root → Hips)
    legs = {int(sk.parents[j]) for j, (r, _) in roles.items() if r in ("hip", "pelvis")}
    below_legs: set[int] = set()
    for j in legs:
        below_legs.update([j] + sk.ancestors(j))
    for top in spine_stop:
        j = top
        while j >= 0 and sk.parents[j] >= 0 and j not in below_legs:
            if j not in roles:
                roles[j] = ("spine", 0)
            j = int(sk.parents[j])
    for j in real:
        if j in roles or _FINGER.search(bare[j]) or _END.search(bare[j]):
            continue
        if _NECK.search(bare[j]):
            roles[j] = ("neck", 0)
        elif _HEAD.search(bare[j]):
            roles[j] = ("head", 0)
    return roles


def _frame(sk, roles, pose=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(up, left, forward) world directions of the figure at rest (or in ``pose``)."""
    up = np.array([0.0, 1.0, 0.0])
    pos = sk.world_positions(pose)
    left = None
    for role in ("hip", "shoulder", "knee", "elbow"):
        ls = [j for j, (r, s) in roles.items() if r == role and s > 0]
        rs = [j for j, (r, s) in roles.items() if r == role and s < 0]
        if ls and rs:
            d = pos[ls[0]] - pos[rs[0]]
            d = d - d.dot(up) * up
            if np.linalg.norm(d) > 1e-9:
                left = d / np.linalg.norm(d)
                break
    if left is None:
        left = np.array([1.0, 0.0, 0.0])
    return up, left, np.cross(left, up)


def _bone_dir(sk, wr, pos, j: int) -> np.ndarray:
    kids = sk.children(j)
    kids = [c for c in kids if not _FINGER.search(_bare(sk.names[c]))] or kids
    if kids:
        d = np.sum(pos[kids], axis=0) / len(kids) - pos[j]
    else:
        d = pos[j] - pos[max(int(sk.parents[j]), 0)]
    n = np.linalg.norm(d)
    return d / n if n > 1e-12 else np.array([0.0, 1.0, 0.0])


def _to_local(wr_j: np.ndarray, v: np.ndarray) -> np.ndarray:
    from ._math import qconj, rot

    return rot(qconj(wr_j), v)


def _perp(v: np.ndarray, a: np.ndarray) -> np.ndarray:
    p = v - np.dot(v, a) * a
    n = np.linalg.norm(p)
    if n < 1e-9:
        from ._math import perpendicular

        return perpendicular(a)
    return p / n


def _directional_cone(a, wr_j, d1, ext1, d2, ext2, twist) -> JointLimit:
    """A cone from extents toward world directions: ``ext1 = (toward d1, toward −d1)``, the same for d2
    (degrees); ``twist = (lo, hi)`` degrees about the bone."""
    u = _perp(d2, a)  # positive swing about v moves the bone toward u = d2
    v = np.cross(a, u)
    d1p = _perp(d1, a)
    # positive swing about u moves the bone toward -v
    if np.dot(d1p, -v) >= 0:
        lo_u, hi_u = -ext1[1], ext1[0]
    else:
        lo_u, hi_u = -ext1[0], ext1[1]
    lo_v, hi_v = -ext2[1], ext2[0]
    rad = math.radians
    half = (rad(hi_u - lo_u) / 2, rad(hi_v - lo_v) / 2)
    center = (rad(hi_u + lo_u) / 2, rad(hi_v + lo_v) / 2)
    return cone(
        half,
        twist=(rad(twist[0]), rad(twist[1])),
        axis=_to_local(wr_j, a),
        ref=_to_local(wr_j, u),
        center=center,
    )


def _signed_twist(a, ref_from, ref_to, positive_name_ext, negative_ext):
    """(lo, hi) of a twist whose motion "positive_name" turns ``ref_from`` toward ``ref_to``."""
    s = np.dot(np.cross(a, ref_from), ref_to)
    return (-negative_ext, positive_name_ext) if s >= 0 else (-positive_name_ext, negative_ext)


def human_limits(skeleton, pose=None, motion=None) -> Limits:
    """Human ranges of motion on a humanoid skeleton, found from its joint names (see the module text).

    Parameters
    ----------
    skeleton : Skeleton
    pose : (J, 4) array_like, optional
        Local rotations of a standing pose (T-pose or A-pose) the ranges are measured from (the limits'
        ``reference``); default the skeleton's rest.  Needed when the rest pose is not standing (Bandai-Namco
        BVH rigs put every bone along +X): pass e.g. a frame where the figure stands.
    motion : Clip or (F, J, 4) array_like, optional
        Recorded local rotations to fit the hinges' axes to (knees, elbows, toes): each hinge turns about
        the principal axis of that joint's recorded rotations (frames bent by more than 10°), when it lies
        within 60° of the anatomical guess (CMU's elbows, for one, flex about an axis tilted ~30° from the
        frontal-plane normal).  The ranges stay the anatomical ones.

    Raises
    ------
    QuatrigError
        When the reference pose is not standing (thighs not pointing down, or the spine not up, within 45°).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> lim = human_limits(humanoid())
    >>> lim["LeftLowerLeg"].kind, [round(math.degrees(x)) for x in lim["LeftLowerLeg"].twist]
    ('hinge', [-5, 135])
    """
    sk = skeleton
    roles = limb_roles(sk)
    if pose is not None:
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (len(sk), 4):
            raise QuatrigError(f"human_limits: expected pose of shape ({len(sk)}, 4), got {pose.shape}")
        pose = pose / np.linalg.norm(pose, axis=1, keepdims=True)
    up, left, fwd = _frame(sk, roles, pose)
    wp = sk.fk(pose)
    wr, pos = wp.rotations, wp.positions
    _check_standing(sk, roles, pos, up, pose is None)
    recorded = None
    if motion is not None:
        recorded = np.asarray(getattr(motion, "rotations", motion), dtype=np.float64)
        if recorded.ndim != 3 or recorded.shape[1:] != (len(sk), 4):
            raise QuatrigError(
                f"human_limits: expected motion rotations of shape (F, {len(sk)}, 4), got {recorded.shape}"
            )
    ref = sk.rest_rotations if pose is None else pose
    n_spine = max(1, sum(1 for r, _ in roles.values() if r == "spine"))
    n_neck = max(1, sum(1 for r, _ in roles.values() if r in ("neck", "head")))
    out: dict[int, JointLimit] = {}

    def hinge_axis(j, guess_world):
        guess = _to_local(wr[j], guess_world)
        return guess if recorded is None else _fit_axis(recorded[:, j], ref[j], guess)

    for j, (role, side) in roles.items():
        a = _bone_dir(sk, wr, pos, j)
        out_dir = left * (side if side else 1)
        w = wr[j]
        if role == "knee":
            h = np.cross(a, -fwd)  # positive flexion moves the shin backward
            out[j] = hinge(hinge_axis(j, _perp(h, a)), math.radians(-5), math.radians(135))
        elif role == "elbow":
            h = np.cross(a, fwd)  # positive flexion moves the forearm forward
            out[j] = hinge(hinge_axis(j, _perp(h, a)), math.radians(-5), math.radians(150))
        elif role == "toe":
            h = np.cross(a, up)  # positive: toes up (extension)
            out[j] = hinge(hinge_axis(j, _perp(h, a)), math.radians(-40), math.radians(70))
        elif role == "hip":
            tw = _signed_twist(a, fwd, out_dir, 45, 45)
            out[j] = _directional_cone(a, w, fwd, (120, 30), out_dir, (45, 30), tw)
        elif role == "ankle":
            # eversion turns the sole (−up) toward the outside
            tw = _signed_twist(a, -up, out_dir, 15, 35)
            out[j] = _directional_cone(a, w, out_dir, (15, 15), up, (20, 50), tw)
        elif role == "pelvis":
            out[j] = cone(math.radians(10), twist=(math.radians(-10), math.radians(10)), axis=_to_local(w, a))
        elif role == "clavicle":
            out[j] = _directional_cone(a, w, fwd, (20, 20), up, (40, 10), (-20, 20))
        elif role == "shoulder":
            elev = math.degrees(math.asin(float(np.clip(np.dot(a, up), -1, 1))))
            tw = _signed_twist(a, fwd, up, 90, 70)  # external rotation turns the forearm up
            out[j] = _directional_cone(a, w, fwd, (130, 45), up, (90 - elev, 90 + elev), tw)
        elif role == "wrist":
            out[j] = _directional_cone(a, w, fwd, (20, 30), up, (70, 80), (-80, 80))
        elif role == "spine":
            k = n_spine
            out[j] = _directional_cone(a, w, fwd, (80 / k, 25 / k), left, (35 / k, 35 / k), (-45 / k, 45 / k))
        elif role in ("neck", "head"):
            k = n_neck
            out[j] = _directional_cone(a, w, fwd, (50 / k, 60 / k), left, (45 / k, 45 / k), (-70 / k, 70 / k))
    return Limits(sk, {sk.names[j]: lim for j, lim in sorted(out.items())}, reference=pose)


def _fit_axis(rot: np.ndarray, ref: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """The principal rotation axis of one joint's recorded rotations (F, 4) relative to ``ref``, signed like
    ``guess`` (joint frame); ``guess`` itself when too few frames bend or the fit is far from it."""
    from ._math import logmap, qconj, qmul

    rv = logmap(qmul(qconj(ref), rot))
    ang = np.linalg.norm(rv, axis=1)
    big = ang > math.radians(10)
    if big.sum() < 20:
        return guess
    _, _, vt = np.linalg.svd(rv[big], full_matrices=False)
    axis = vt[0] / np.linalg.norm(vt[0])
    axis = axis if np.dot(axis, guess) >= 0 else -axis
    return axis if np.dot(axis, guess) >= math.cos(math.radians(60)) else guess


def _check_standing(sk, roles, pos, up, at_rest: bool) -> None:
    cos45 = math.cos(math.radians(45))
    for j, (role, _) in roles.items():
        if role not in ("hip", "spine"):
            continue
        d = _bone_dir(sk, None, pos, j)
        want = -up if role == "hip" else up
        if float(np.dot(d, want)) < cos45:
            where = "rest pose" if at_rest else "pose given"
            raise QuatrigError(
                f"human_limits: the {where} is not standing ({sk.names[j]!r} points {np.round(d, 2).tolist()}, "
                f"not {'down' if role == 'hip' else 'up'}); pass pose= the local rotations of a standing frame "
                "(e.g. clip.rotations[0])"
            )
