"""Which bone of a skeleton is which body part: pelvis, spine, neck, head, arms, hands, legs, feet.

The generated body (:func:`quatrig.mesh.body_mesh`) gives each part a human shape, so it needs the parts.
They are found from the rest pose alone (no joint names: rigs name them in every way), Y up:

- the **pelvis** is the first joint (roots first) with at least two children whose subtrees reach well below
  it (legs, ≥ 0.25 H down) and one whose subtree reaches well above it (the spine, ≥ 0.2 H up), H the body's
  extent (:func:`quatrig.mesh.body_extent`);
- the **spine** runs from the pelvis into the child reaching highest, and on into the highest child again,
  up to a leaf; the top of the head is the lowest of the end markers ending it (end sites, and joints named
  "…End", like Mixamo's ``HeadTop_End`` with its own end site above it), the head joint the one below it (no
  marker: the leaf is the head joint);
- the **arms** are the other subtrees leaving the spine above the pelvis that reach ≥ 0.2 H away; along each,
  the upper arm and the forearm are the two consecutive bones among the first four whose length minus the
  chain after them is largest (bones before them are the clavicle), the joint after them the wrist;
- the **legs** are the pelvis's downward subtrees, their thigh and shin found the same way (a short bone
  before them is a hip offset, CMU's ``LHipJoint``), the joint after them the ankle; the ankle's subtree is
  the foot.

A skeleton where this finds no pelvis, or not two legs, is not a biped (a fox, a tube, a hand): its bones keep
the plain capsule body.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Limb", "BodyPlan", "body_plan"]

UP = np.array([0.0, 1.0, 0.0])


@dataclass
class Limb:
    """One arm or leg: joint indices along it.

    ``root`` bones (clavicle, hip offset) come before the two long bones ``upper`` → ``lower`` → ``end``
    (shoulder → elbow → wrist, hip → knee → ankle); ``extremity`` is the subtree below ``end`` (the hand or
    the foot, ``end`` included).
    """

    root: list[int]
    upper: int
    lower: int
    end: int
    extremity: list[int] = field(default_factory=list)


@dataclass
class BodyPlan:
    """The parts of a biped skeleton (stored joint indices), its size ``height`` and its ``lateral`` axis."""

    pelvis: int
    spine: list[int]
    head: int
    head_top: int | None
    arms: list[Limb]
    legs: list[Limb]
    height: float
    lateral: np.ndarray


def _subtree_lists(parents: np.ndarray) -> list[list[int]]:
    sub = [[j] for j in range(len(parents))]
    for j in range(len(parents) - 1, -1, -1):  # parents come first in storage order
        p = int(parents[j])
        if p >= 0:
            sub[p].extend(sub[j])
    return sub


def _limb(children: list[list[int]], world: np.ndarray, start: int, first: int, sub: list[list[int]]) -> Limb | None:
    """The limb from joint ``start`` into its child ``first``: follow the child whose subtree is largest."""
    chain = [start, first]
    while children[chain[-1]]:
        chain.append(max(children[chain[-1]], key=lambda c: (len(sub[c]), -c)))
    lengths = np.linalg.norm(np.diff(world[chain], axis=0), axis=1)  # bone k: chain[k] → chain[k + 1]
    if len(lengths) < 2:
        return None
    # the upper and lower bone: long, and followed by a short extremity (a long clavicle + upper arm is
    # followed by the forearm and the hand)
    after = np.concatenate([np.cumsum(lengths[::-1])[::-1][1:], [0.0]])  # chain length after bone k
    pairs = [(lengths[k] + lengths[k + 1] - after[k + 1], -k) for k in range(min(3, len(lengths) - 1))]
    _, k = max(pairs)
    k = -k
    if min(lengths[k], lengths[k + 1]) <= 0:
        return None
    end = chain[k + 2]
    return Limb(root=chain[:k], upper=chain[k], lower=chain[k + 1], end=end, extremity=list(sub[end]))


def body_plan(skeleton, skip=(), world=None) -> BodyPlan | None:
    """The body parts of ``skeleton`` in its rest pose, or None when it is not a biped standing up Y.

    Parameters
    ----------
    skeleton : Skeleton
    skip : iterable of int
        Joints that are no body part (the locator roots).
    world : (J, 3) array_like, optional
        Joint world positions of another pose to read the parts in (default: the rest pose).

    Returns
    -------
    BodyPlan or None

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> plan = body_plan(sk)
    >>> sk.names[plan.pelvis], sk.names[plan.head], [sk.names[a.end] for a in plan.arms]
    ('Hips', 'Head', ['LeftHand', 'RightHand'])
    >>> [(sk.names[g.upper], sk.names[g.end]) for g in plan.legs]
    [('LeftUpperLeg', 'LeftFoot'), ('RightUpperLeg', 'RightFoot')]
    """
    world = skeleton.fk().positions if world is None else np.asarray(world, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    nj = len(parents)
    skip = set(skip)
    body = [j for j in range(nj) if j not in skip]
    if len(body) < 8:
        return None
    height = float(np.max(np.ptp(world[body], axis=0)))
    if not height > 0:
        return None
    children: list[list[int]] = [[] for _ in range(nj)]
    for j in body:
        if parents[j] >= 0 and parents[j] not in skip:
            children[int(parents[j])].append(j)
    sub = _subtree_lists(np.where(np.isin(parents, list(skip)), -1, parents))
    y = world @ UP
    lo = np.array([y[s].min() for s in sub])
    hi = np.array([y[s].max() for s in sub])
    pelvis = None
    for j in body:  # storage order: parents first
        legs = [c for c in children[j] if lo[c] < y[j] - 0.25 * height]
        ups = [c for c in children[j] if hi[c] > y[j] + 0.2 * height]
        if len(legs) >= 2 and ups:
            pelvis = j
            break
    if pelvis is None:
        return None
    up_child = max(ups, key=lambda c: (hi[c], -c))
    spine = [pelvis, up_child]
    while children[spine[-1]]:
        spine.append(max(children[spine[-1]], key=lambda c: (hi[c], -c)))
    if np.any(np.diff(y[spine]) < -0.02 * height):  # a spine that goes down is no upright figure
        return None
    on_spine = set(spine)
    arms = []
    for s in spine[1:]:
        for c in children[s]:
            if c in on_spine:
                continue
            if np.max(np.linalg.norm(world[sub[c]] - world[s], axis=1)) > 0.2 * height:
                arm = _limb(children, world, s, c, sub)
                if arm is not None:
                    arms.append(arm)
    legs = [g for g in (_limb(children, world, pelvis, c, sub) for c in legs) if g is not None]
    if len(legs) < 2:
        return None
    ends = np.asarray(getattr(skeleton, "end_sites", np.zeros(nj, bool)), dtype=bool)
    # the top of the head: the lowest of the end markers at the top of the spine (end sites, and joints named
    # "…End", like Mixamo's HeadTop_End, whose own end site repeats its offset); the head joint is below it
    names = [str(n).lower() for n in skeleton.names]
    marker = [bool(ends[j]) or names[j].endswith("end") for j in spine]
    k = len(spine) - 1
    while k > 1 and marker[k - 1]:
        k -= 1
    head, head_top = (spine[k - 1], spine[k]) if marker[k] and k >= 2 else (spine[-1], None)
    if head_top is not None:
        spine = spine[: k + 1]
        keep = [j for j in body if j not in set(sub[head_top]) - {head_top}]
        height = float(np.max(np.ptp(world[keep], axis=0)))
    lateral = world[legs[0].upper] - world[legs[1].upper]
    if len(arms) >= 2 and np.linalg.norm(lateral - (lateral @ UP) * UP) < 0.02 * height:
        lateral = world[arms[0].upper] - world[arms[1].upper]
    lateral = lateral - (lateral @ UP) * UP
    n = np.linalg.norm(lateral)
    lateral = lateral / n if n > 1e-9 * height else np.array([1.0, 0.0, 0.0])
    return BodyPlan(pelvis=pelvis, spine=spine, head=head, head_top=head_top, arms=arms, legs=legs, height=height,
                    lateral=lateral)  # fmt: skip
