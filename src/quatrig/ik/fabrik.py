"""FABRIK (Aristidou & Lasenby 2011) on a skeleton, with sub-bases for several effectors and joint limits
applied inside every iteration.

Each iteration has the paper's two passes over the joints of the solve: backward, from the effectors
(placed on their targets) toward the base, each joint moved onto the line to its child at the bone's
length (a sub-base — a joint with several children in the solve — goes to the centroid of the positions
its branches ask for); forward, from the fixed base outward, done on rotations: each joint turns its
bone(s) toward the positions of the backward pass (the shortest arc for one child, the best rotation of
several bones, as in Kabsch, at a sub-base), its new local rotation is clamped by its limit, and its
children are placed by forward kinematics.  Without limits the forward pass is exactly the paper's.
Vectorized over frames (the loops are over iterations and joints).
"""

from __future__ import annotations

import numpy as np

from . import _math as m


def _best_rotation(cur: np.ndarray, want: np.ndarray) -> np.ndarray:
    """(N, 4) rotation R minimising Σ |R curᵢ − wantᵢ|² over k bone vectors (N, k, 3) (Kabsch, via SVD)."""
    h = np.einsum("nki,nkj->nij", cur, want)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", vt.transpose(0, 2, 1), u.transpose(0, 2, 1))))
    d = np.where(d == 0, 1.0, d)
    diag = np.ones((len(h), 3))
    diag[:, 2] = d
    r = np.einsum("nji,nj,nkj->nik", vt, diag, u)
    from ..quat import from_matrix

    return from_matrix(r)


def chain_fk(cs, local, offs, base_pos, base_pw):
    """World rotations (N, n, 4) and positions (N, n, 3) of the solve's joints from their local pose."""
    world = np.empty(local.shape)
    pos = np.empty(offs.shape[:1] + (cs.n, 3))
    for i in range(cs.n):
        p = cs.parent[i]
        pw = base_pw if p < 0 else world[:, p]
        pos[:, i] = base_pos if p < 0 else pos[:, p] + m.rot(pw, offs[:, i])
        world[:, i] = m.qmul(pw, local[:, i])
    return world, pos


def forward_pass(cs, want, local, offs, base_pos, base_pw, lim, lim_mask):
    """Turn the joints of the solve toward the positions ``want`` (N, n, 3), base first.

    ``local`` (N, n, 4) local rotations of the solve's joints (updated in place), ``offs`` (N, n, 3) their
    local translations, ``base_pos`` (N, 3) and ``base_pw`` (N, 4) the base's world position and its
    parent's world rotation.  Returns world rotations (N, n, 4) and positions (N, n, 3).
    """
    n = cs.n
    world = np.empty(local.shape)
    pos = np.empty(local.shape[:-1] + (3,))
    for i in range(n):
        p = cs.parent[i]
        pw = base_pw if p < 0 else world[:, p]
        pos[:, i] = base_pos if p < 0 else pos[:, p] + m.rot(pw, offs[:, i])
        wi = m.qmul(pw, local[:, i])
        kids = cs.kids[i]
        if kids:
            if len(kids) == 1:
                c = kids[0]
                q = m.between(m.rot(wi, offs[:, c]), want[:, c] - pos[:, i])
            else:
                cur = np.stack([m.rot(wi, offs[:, c]) for c in kids], axis=1)
                tgt = np.stack([want[:, c] - pos[:, i] for c in kids], axis=1)
                tgt = m.unit(tgt) * m.norm(cur)[..., None]
                q = _best_rotation(cur, tgt)
            li = m.qnormalize(m.qmul(m.qconj(pw), m.qmul(q, wi)))
            if lim_mask[i]:
                li = lim.clamp_joints(li[:, None, :], cs.joints[i : i + 1])[:, 0]
            local[:, i] = li
            wi = m.qmul(pw, li)
        world[:, i] = wi
    return world, pos


def backward_pass(cs, pos, offs, targets, limited=None):
    """Positions (N, n, 3) the backward pass asks for: effectors on ``targets`` (N, K, 3), each other joint
    on the line to its child(ren) at the bone length (centroid over a sub-base's branches).

    ``limited`` = (world, base_pw, lim, lim_mask): joint limits inside the pass (constrained FABRIK,
    Aristidou & Lasenby 2011, §5).  A limited joint with one child in the solve is placed so that its bone
    points where its limit lets it: the rotation that would aim the bone at the direction FABRIK asks for
    is built on the joint's current world rotation ``world`` (N, n, 4), expressed in its parent's current
    frame (``base_pw`` (N, 4) for the base), clamped by the limit (cone or hinge swing and twist), and the
    joint is put at the bone's length along the direction that clamped rotation gives.
    """
    want = pos.copy()
    lengths = m.norm(offs)
    eff = {e: k for k, e in enumerate(cs.effectors)}
    if limited is not None:
        world, base_pw, lim, lim_mask = limited
    for i in range(cs.n - 1, 0, -1):
        if i in eff:
            want[:, i] = targets[:, eff[i]]
            continue
        kids = cs.kids[i]
        if not kids:
            continue
        if limited is not None and lim_mask[i] and len(kids) == 1:
            c = kids[0]
            p = cs.parent[i]
            pw = base_pw if p < 0 else world[:, p]
            wi = world[:, i]
            # unconstrained, the bone would point from the joint's current position to its child's new one
            aim = m.between(m.rot(wi, offs[:, c]), want[:, c] - pos[:, i])
            li = m.qnormalize(m.qmul(m.qconj(pw), m.qmul(aim, wi)))
            li = lim.clamp_joints(li[:, None, :], cs.joints[i : i + 1])[:, 0]
            bone = m.unit(m.rot(m.qmul(pw, li), offs[:, c]))
            want[:, i] = want[:, c] - lengths[:, c, None] * bone
            continue
        acc = np.zeros_like(pos[:, i])
        for c in kids:
            acc += want[:, c] + lengths[:, c, None] * m.unit(pos[:, i] - want[:, c])
        want[:, i] = acc / len(kids)
    return want


def straight(cs, base_pos, offs, target):
    """Positions of a single chain laid straight from the base toward ``target`` (N, 3)."""
    lengths = m.norm(offs)[:, 1:]
    u = m.unit(target - base_pos)
    acc = np.concatenate([np.zeros((len(base_pos), 1)), np.cumsum(lengths, axis=1)], axis=1)
    return base_pos[:, None, :] + u[:, None, :] * acc[:, :, None]
