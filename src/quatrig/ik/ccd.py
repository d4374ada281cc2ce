"""Cyclic coordinate descent (CCD): one sweep per iteration from the effector's parent back to the base,
each joint turned (shortest arc) so that the effector points at the target, its local rotation clamped by
its limit — the sweep of three.js's CCDIKSolver.  Several effectors are swept one after the other.
Vectorized over frames.
"""

from __future__ import annotations

from . import _math as m


def sweep(cs, local, world, pos, targets, parent_of_base, lim, lim_mask, subtree):
    """One CCD iteration in place: ``local``/``world`` (N, n, 4), ``pos`` (N, n, 3), targets (N, K, 3)."""
    for k, e in enumerate(cs.effectors):
        i = cs.parent[e]
        while i >= 0:
            p = cs.parent[i]
            pw = parent_of_base if p < 0 else world[:, p]
            q = m.between(pos[:, e] - pos[:, i], targets[:, k] - pos[:, i])
            li = m.qnormalize(m.qmul(m.qconj(pw), m.qmul(q, world[:, i])))
            if lim_mask[i]:
                li = lim.clamp_joints(li[:, None, :], cs.joints[i : i + 1])[:, 0]
            new_w = m.qmul(pw, li)
            dq = m.qmul(new_w, m.qconj(world[:, i]))  # the turn actually made
            local[:, i] = li
            below = subtree[i]
            centre = pos[:, i : i + 1]
            pos[:, below] = centre + m.rot(dq[:, None, :], pos[:, below] - centre)
            world[:, below] = m.qnormalize(m.qmul(dq[:, None, :], world[:, below]))
            world[:, i] = new_w
            i = p
