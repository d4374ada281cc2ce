"""Foot locking: pin planted feet with two-bone IK, blending in and out of each contact."""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from . import _math as m
from .human import limb_roles
from .two_bone import solve_two_bone

__all__ = ["lock_feet", "lock_targets"]


def _default_feet(sk) -> list[int]:
    from ..anim.contacts import foot_joints

    roles = limb_roles(sk)
    ankles = [j for j, (r, _) in sorted(roles.items()) if r == "ankle"]
    if ankles:
        return ankles
    feet = [sk.index(n) for n in foot_joints(sk)]
    return [j for j in feet if int(sk.parents[j]) not in feet]


def _weights(mask: np.ndarray, times: np.ndarray, blend: float) -> tuple[np.ndarray, np.ndarray]:
    """(F,) lock weight (1 in contact, smoothstep ramps of ``blend`` seconds outside) and (F,) index of
    the contact interval each frame is pinned to (-1 for none)."""
    f = len(mask)
    m_ = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m_)
    starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    w = np.zeros(f)
    which = np.full(f, -1)
    for k, (s, e) in enumerate(zip(starts, stops, strict=True)):  # a loop over contacts, not frames
        if blend > 0:
            dt = np.where(times < times[s], times[s] - times, np.where(times > times[e], times - times[e], 0.0))
            x = np.clip(1.0 - dt / blend, 0.0, 1.0)
            wk = x * x * (3.0 - 2.0 * x)
        else:
            wk = np.zeros(f)
            wk[s : e + 1] = 1.0
        take = wk > w
        w = np.where(take, wk, w)
        which = np.where(take, k, which)
    return w, which


def lock_targets(positions: np.ndarray, mask: np.ndarray, times: np.ndarray, blend: float, vertical: bool = False):
    """Pinned positions of one joint: during each contact its mean horizontal (X, Z) position (and
    height when ``vertical``), blended in and out over ``blend`` seconds.

    Returns ``(targets (F, 3), weight (F,))``.
    """
    w, which = _weights(mask, times, blend)
    pins = []
    m_ = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m_)
    for s, e in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
        pins.append(positions[s:e].mean(axis=0))
    tgt = positions.copy()
    if pins:
        pin = np.asarray(pins)[np.maximum(which, 0)]
        cols = [0, 1, 2] if vertical else [0, 2]
        for c in cols:
            tgt[:, c] = positions[:, c] + w * (pin[:, c] - positions[:, c])
    return tgt, w


def lock_feet(
    clip,
    joints=None,
    *,
    contacts=None,
    blend: float = 0.1,
    vertical: bool = False,
    limits=None,
    keep_orientation: bool = True,
    toe_pin: bool = True,
):
    """Remove foot sliding: pin each foot during its ground contacts with two-bone IK (thigh and knee).

    Parameters
    ----------
    clip : Clip
        Keyframe clips are sampled at their frames (:meth:`Clip.to_frames`).
    joints : sequence of str or int, optional
        The joints to pin (ankles); default the ankles found by :func:`quatrig.ik.limb_roles`, else the
        topmost of :func:`quatrig.anim.foot_joints`.  Each is moved by its parent and grandparent.
    contacts : Contacts, optional
        Default ``quatrig.anim.contacts(clip, joints + their toes)`` at the clip's frames.  Must cover
        ``joints``; where it also covers a foot's toe (its first child), a planted toe with the heel up
        is pinned by moving the foot (its orientation kept).
    blend : float
        Seconds over which the pin fades in before a contact and out after it (smoothstep).
    vertical : bool
        Also pin the height (default: only the horizontal position; the heel may rise).
    limits : Limits, False or None
        As in :func:`quatrig.ik.two_bone` (None: the skeleton's own).
    keep_orientation : bool
        Keep each pinned foot's world orientation (the foot stays flat on the ground).
    toe_pin : bool
        Where the toe is planted too, turn the foot about the ankle so that the toe also stays on its pin
        (horizontally; the foot then leaves its original orientation by that turn).

    Returns
    -------
    FrameClip
        Same frames; only the pinned legs' joints change, and only at frames within ``blend`` of a
        contact (every other frame is identical, bit for bit).

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> locked = lock_feet(demos.wave())
    >>> len(locked) == len(demos.wave().to_frames())
    True
    """
    from ..anim.clip import FrameClip
    from ..anim.contacts import contacts as detect
    from ._pose import resolve_limits

    frames = clip if isinstance(clip, FrameClip) else clip.to_frames()
    sk = frames.skeleton
    js = (
        _default_feet(sk)
        if joints is None
        else [sk.index(j) for j in ([joints] if isinstance(joints, (str, int)) else joints)]
    )
    if not js:
        raise QuatrigError("lock_feet: no foot joints found; name them with joints=[...]")
    if blend < 0 or not np.isfinite(blend):
        raise QuatrigError(f"lock_feet: blend must be ≥ 0 seconds, got {blend}")
    names = [sk.names[j] for j in js]
    # the toe below each foot (pinned through the foot when only the toe is planted, heel up)
    toes = {}
    for j in js:
        kids = [c for c in sk.children(j) if not sk.end_sites[c]]
        if kids:
            toes[j] = kids[0]
    if contacts is None:
        contacts = detect(frames, names + [sk.names[t] for t in toes.values()])
    missing = [n for n in names if n not in contacts.joints]
    if missing:
        raise QuatrigError(f"lock_feet: contacts do not cover {missing}; detect them with these joints")
    if contacts.mask.shape[0] != len(frames):
        raise QuatrigError(f"lock_feet: contacts have {contacts.mask.shape[0]} frames, the clip {len(frames)}")
    lim = resolve_limits(sk, limits)
    rot = frames.rotations.copy()
    trans = frames.translations
    times = frames.frame_times
    for j, name in zip(js, names, strict=True):  # a loop over feet; frames are vectorized
        mj = int(sk.parents[j])
        rj = int(sk.parents[mj]) if mj >= 0 else -1
        if rj < 0:
            raise QuatrigError(f"lock_feet: {name!r} needs a parent and grandparent to bend")
        mask = contacts.mask[:, contacts.joints.index(name)]
        world_rot, world_pos = sk.fk(rot, trans)
        tgt, w = lock_targets(world_pos[:, j], mask, times, blend, vertical)
        toe = toes.get(j)
        toe_w = None
        if toe is not None and sk.names[toe] in contacts.joints:
            toe_mask = contacts.mask[:, contacts.joints.index(sk.names[toe])]
            toe_tgt, toe_w = lock_targets(world_pos[:, toe], toe_mask, times, blend, vertical)
            # the foot's own pin first; where it fades, the toe's pin moves the foot (continuous blend)
            tgt = tgt + (1.0 - w)[:, None] * (toe_tgt - world_pos[:, toe])
            w = np.maximum(w, toe_w)
        act = np.flatnonzero(w > 0)
        if not len(act):
            continue
        wr, wp = world_rot[act], world_pos[act]
        a, b, c = wp[:, rj], wp[:, mj], wp[:, j]
        pole = b + m.unit(b - 0.5 * (a + c), m.unit(b - a)) * m.norm(b - a)[..., None]
        new_root, new_mid = solve_two_bone(sk, rot[act], wr, wp, rj, mj, j, tgt[act], pole, lim, 0.0, 0.0)
        if lim is not None:
            both = lim.clamp_joints(np.stack([new_root, new_mid], axis=-2), np.array([rj, mj]))
            new_root, new_mid = both[:, 0], both[:, 1]
        rot[act, rj] = new_root
        rot[act, mj] = new_mid
        if keep_orientation:
            # the foot keeps its world rotation: local = (new parent world)⁻¹ · old world
            new_world = sk.fk(rot[act], trans[act]).rotations
            rot[act, j] = m.qmul(m.qconj(new_world[:, mj]), wr[:, j])
        if toe_w is not None and toe_pin:
            # a planted toe stays on its pin: the foot turns about the ankle (shortest arc) toward it
            on = np.flatnonzero(toe_w > 0)
            if len(on):
                nw, npos = sk.fk(rot[on], trans[on])
                ankle, cur = npos[:, j], npos[:, toe]
                want = cur + toe_w[on, None] * (toe_tgt[on] - cur)
                if not vertical:  # the toe's height is free: put it where the foot's length lands it on the pin
                    length2 = np.sum((cur - ankle) ** 2, axis=1)
                    dh2 = (want[:, 0] - ankle[:, 0]) ** 2 + (want[:, 2] - ankle[:, 2]) ** 2
                    side = np.where(cur[:, 1] >= ankle[:, 1], 1.0, -1.0)
                    want[:, 1] = np.where(dh2 <= length2, ankle[:, 1] + side * np.sqrt(np.maximum(length2 - dh2, 0.0)),
                                          cur[:, 1])  # fmt: skip
                q = m.between(cur - ankle, want - ankle)
                rot[on, j] = m.qnormalize(m.qmul(m.qconj(nw[:, mj]), m.qmul(q, nw[:, j])))
    return FrameClip(sk, rot, trans, fps=frames.fps, start=frames.start, name=frames.name,
                     metadata=dict(frames.metadata), interpolation=frames.interpolation)  # fmt: skip
