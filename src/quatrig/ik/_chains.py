"""The joints an IK solve moves: the union of the paths from a base joint to each effector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError
from . import _math as m


@dataclass
class ChainSet:
    """Joints of the solve (stored order, parents first) and how they connect.

    ``joints[0]`` is the base (its position is fixed; its rotation is solved).  ``parent[i]`` is the
    position in ``joints`` of joint i's parent (-1 for the base), ``kids[i]`` its children inside the set,
    ``effectors`` the positions of the effector joints in ``joints``.
    """

    joints: np.ndarray
    parent: np.ndarray
    kids: list[list[int]]
    effectors: list[int]
    single: bool  # one effector, no branching: a plain chain

    @property
    def n(self) -> int:
        return len(self.joints)


def build(skeleton, root, effectors: list[int]) -> ChainSet:
    sk = skeleton
    if root is None:
        tops = {([e] + sk.ancestors(e))[-1] for e in effectors}
        if len(tops) > 1:
            raise QuatrigError("solve: the effectors are in different trees; name a root for each solve")
        base = tops.pop()
    else:
        base = sk.index(root)
    members = {base}
    for e in effectors:
        up = [e] + sk.ancestors(e)
        if base not in up:
            raise QuatrigError(f"solve: effector {sk.names[e]!r} is not below the root {sk.names[base]!r}")
        if e == base:
            raise QuatrigError(f"solve: effector {sk.names[e]!r} is the root itself; name a root above it")
        members.update(up[: up.index(base) + 1])
    joints = np.array(sorted(members), dtype=np.int64)
    pos = {int(j): i for i, j in enumerate(joints)}
    parent = np.array([pos.get(int(sk.parents[j]), -1) if j != base else -1 for j in joints], dtype=np.int64)
    kids: list[list[int]] = [[] for _ in joints]
    for i, p in enumerate(parent):
        if p >= 0:
            kids[p].append(i)
    effs = [pos[e] for e in effectors]
    single = len(effectors) == 1 and all(len(k) <= 1 for k in kids)
    return ChainSet(joints, parent, kids, effs, single)


def world_of(sk, rot, trans):
    """World rotations and positions (N, J, ·) of a pose batch (N, J, ·)."""
    return sk.fk(rot, trans)


def parent_world(sk, world_rot, j: int):
    p = int(sk.parents[j])
    if p < 0:
        return np.broadcast_to(m.IDENTITY, world_rot.shape[:-2] + (4,))
    return world_rot[..., p, :]
