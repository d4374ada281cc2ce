"""Which joints are the body: locator roots left out, and the body's size.

Many motion files put a *locator* above the figure: a root joint on the floor
at the origin (Bandai-Namco's ``joint_Root``, Unreal's ``root``) whose only
child is the hips, several metres away or a hip height above.  It is no part
of the body: a capsule on it would be a spike from the origin to the walker,
and counting it would make the figure look several metres big.

A root is a locator when it has exactly one child, that child's subtree is a
branching figure (at least two joints with several children, or one with
three), and the bone to it is long for that figure: longer than half the
subtree's largest rest extent, or longer than 1.5 × the subtree's longest
bone.  The test is repeated down a chain of locators.
"""

from __future__ import annotations

import numpy as np

__all__ = ["locator_joints", "body_joints", "body_extent"]

#: the bone root → child is a locator's when longer than this fraction of the child subtree's extent …
LOCATOR_EXTENT_FRACTION = 0.5
#: … or longer than this multiple of the subtree's longest bone
LOCATOR_BONE_RATIO = 1.5


def _is_figure(skeleton, joints: list[int]) -> bool:
    branching = [j for j in joints if len(skeleton.children(j)) >= 2]
    return len(branching) >= 2 or any(len(skeleton.children(j)) >= 3 for j in joints)


def locator_joints(skeleton) -> list[int]:
    """Root joints that only carry the figure (no body part), parents first.

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    list of int
        Stored joint indices; [] for most skeletons.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> locator_joints(sk)
    []
    >>> from quatrig import Skeleton
    >>> withroot = Skeleton(["root", *sk.names], [-1, *(sk.parents + 1)],
    ...                     [[0, 0, 0], sk.offsets[0] + [0, 0, -4.0], *sk.offsets[1:]])
    >>> locator_joints(withroot)
    [0]
    """
    world = skeleton.fk().positions
    parents = np.asarray(skeleton.parents)
    out: list[int] = []
    todo = list(skeleton.roots)
    while todo:
        r = todo.pop()
        kids = skeleton.children(r)
        if len(kids) != 1:
            continue
        c = kids[0]
        sub = skeleton.subtree(c)
        if len(sub) < 4 or not _is_figure(skeleton, sub):
            continue
        bone = float(np.linalg.norm(world[c] - world[r]))
        extent = float(np.max(np.ptp(world[sub], axis=0)))
        inner = [j for j in sub if j != c]
        longest = float(np.max(np.linalg.norm(world[inner] - world[parents[inner]], axis=1))) if inner else 0.0
        if bone > LOCATOR_EXTENT_FRACTION * extent or bone > LOCATOR_BONE_RATIO * longest:
            out.append(r)
            todo.append(c)
    return sorted(out)


def body_joints(skeleton) -> np.ndarray:
    """Stored indices of every joint except the locator roots (all joints when there are none).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> len(body_joints(humanoid())) == len(humanoid())
    True
    """
    skip = set(locator_joints(skeleton))
    return np.array([j for j in range(len(skeleton)) if j not in skip], dtype=np.int64)


def body_extent(skeleton) -> float:
    """Largest rest extent (max over x, y, z of max − min) of the body joints, in the skeleton's units.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> round(body_extent(humanoid()), 2)
    1.71
    """
    world = skeleton.fk().positions[body_joints(skeleton)]
    if len(world) < 2:
        return 0.0
    return float(np.max(np.ptp(world, axis=0)))
