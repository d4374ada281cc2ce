"""Retargeting: a clip on one skeleton played by another, through world-space rest alignment.

Per mapped target joint j driven by source joint s, with rest world rotations S₀ (source) and T₀ (target)
and the source's world rotation S(t) at each frame::

    Δ(t) = S(t) · S₀⁻¹                      the world rotation change of the source bone from its rest
    T(t) = Δ(t) · A_j · T₀                  carried onto the target's rest, after the rest alignment A_j
    local_j(t) = T_parent(t)⁻¹ · T(t)

``A_j`` (computed once) turns the target's rest bone frame onto the source's: its first axis is the bone
(joint → its mapped child), its second the figure's forward (left for feet and toes), so an A-pose source
drives a T-pose target and the bones' local axes do not matter.  A mapped bone's world direction in the
target is then the source's at every frame.  Unmapped target joints keep their rest local rotation (they
follow their parent); distributed chains slerp Δ between two source joints.  The root (hips) follows the
source's hips position scaled by the ratio of leg lengths, and is moved up or down once so the feet's
ground level is the source's (scaled).  While the source plants an ankle, the root's horizontal path is
corrected so the target's ankle moves as the source's did, scaled (``stance=True``, the default).

Everything that depends only on the two skeletons and the mapping is a :class:`RetargetPlan`, built once
per pair and cached (:func:`plan`); a call then makes one pass over the frames (the fused kernel of
:mod:`quatrig.retarget._kernels`, or its numpy path) and a few whole-clip numpy steps (ground, stance).
"""

from __future__ import annotations

import io
import os
import sys
import threading
from collections import OrderedDict
from contextlib import redirect_stderr

import numpy as np

from .. import _kernels
from ..errors import QuatrigError
from ..quat import conj, from_matrix, mul, rotate
from ..quat.interp import unroll
from .mapping import Mapping, resolve_mapping
from .slots import NotHumanoid, SlotMap, auto_slots, joint_side

__all__ = ["retarget", "plan", "RetargetPlan", "leg_length", "clear_plans"]

_FEET_SLOTS = ("left_foot", "right_foot", "left_toe", "right_toe")


def _as_skeleton(target, what: str = "target"):
    from ..anim.clip import Clip
    from ..skeleton import Skeleton

    if isinstance(target, Skeleton):
        return target, what
    if isinstance(target, Clip):
        return target.skeleton, target.name or what
    if isinstance(target, str) and not os.path.exists(target):
        figure = figure_by_name(target)  # as `quatrig retarget --to` takes it
        if figure is not None:
            return figure, target
        if "." not in os.path.basename(target):
            from .figures import SCHEMES

            raise QuatrigError(f"{what} {target!r}: no such file, and not a built-in figure ({', '.join(SCHEMES)})")
    if isinstance(target, (str, os.PathLike)):
        from ..io import load

        obj = load(target)
        if isinstance(obj, (list, tuple)):
            obj = obj[0]
        return obj.skeleton, os.path.basename(os.fspath(target))
    raise QuatrigError(f"{what} must be a Skeleton, a Clip or a file quatrig loads, got {type(target).__name__}")


def figure_by_name(name: str):
    """The built-in figure called ``name`` ('humanoid': quatrig's own; 'mixamo', 'unreal', 'smpl', …: a figure
    named the scheme's way, :func:`~quatrig.retarget.figures.scheme_skeleton`), or None."""
    from .figures import SCHEMES, scheme_skeleton

    if name == "humanoid":
        from ..figures import humanoid

        return humanoid()
    return scheme_skeleton(name) if name in SCHEMES else None


def _as_clip(clip):
    from ..anim.clip import Clip

    if isinstance(clip, (str, os.PathLike)):
        from ..io import load

        obj = load(clip)
        if isinstance(obj, (list, tuple)):
            obj = obj[0]
        if not obj.name:
            obj.name = os.path.splitext(os.path.basename(os.fspath(clip)))[0]
        clip = obj
    if not isinstance(clip, Clip):
        raise QuatrigError(f"clip must be a Clip or a motion file path, got {type(clip).__name__}")
    return clip


def leg_length(skeleton, slots: SlotMap | None) -> float | None:
    """Mean length of the two legs (upper leg → foot, bone lengths summed along the path), or None."""
    if slots is None:
        return None
    out = []
    for s in ("left", "right"):
        up, foot = slots.joint(f"{s}_upper_leg"), slots.joint(f"{s}_foot")
        if up is None or foot is None:
            continue
        path = skeleton.chain(up, foot)[1:]
        out.append(float(np.sum(np.linalg.norm(skeleton.offsets[path], axis=1))))
    return float(np.mean(out)) if out else None


def _frame(primary, secondary) -> np.ndarray | None:
    """Orthonormal columns (primary, secondary ⟂ primary, primary × secondary), or None if degenerate."""
    p = np.asarray(primary, dtype=np.float64)
    n = np.linalg.norm(p)
    if n < 1e-12:
        return None
    e1 = p / n
    s = secondary - np.dot(secondary, e1) * e1
    ns = np.linalg.norm(s)
    if ns < 0.15:  # too close to the bone to fix its twist
        return None
    e2 = s / ns
    return np.stack([e1, e2, np.cross(e1, e2)], axis=1)


class RetargetPlan:
    """Everything computed once for a (source skeleton, target skeleton, mapping): apply it to many clips.

    Parameters
    ----------
    source, target : Skeleton
    mapping : Mapping
        A resolved mapping (see :func:`~quatrig.retarget.mapping.resolve_mapping`).
    scale : 'legs' or float
        Root translation factor: the ratio of leg lengths (target / source; the ratio of rest heights when
        a skeleton has no legs found), or a number (e.g. 0.01 for centimetres → metres with equal figures).

    Attributes
    ----------
    scale : float
    root : str or None
        The target joint that carries the root translation (the hips).
    align : dict target joint → (4,) rest alignment quaternion A_j (world)
    """

    def __init__(self, source, target, mapping: Mapping, scale="legs") -> None:
        self.source, self.target, self.mapping = source, target, mapping
        src, tgt = source, target
        ss, ts = mapping.source_slots, mapping.target_slots
        if ss is None:
            ss = _try_slots(src)
        if ts is None:
            ts = _try_slots(tgt)
        self.source_slots, self.target_slots = ss, ts
        s_rest = src.fk()
        t_rest = tgt.fk()
        S0, Xs = s_rest.rotations, s_rest.positions
        T0, Xt = t_rest.rotations, t_rest.positions
        nt = len(tgt)
        drives = mapping.drives
        self.mode = np.zeros(nt, dtype=np.int64)
        self.a = np.zeros(nt, dtype=np.int64)
        self.b = np.zeros(nt, dtype=np.int64)
        self.w = np.zeros(nt)
        self.K = np.zeros((nt, 4))  # direct: S·K; blend: C after the slerp
        self.Pa = np.zeros((nt, 4))
        self.Pb = np.zeros((nt, 4))
        self.K[:, 0] = self.Pa[:, 0] = self.Pb[:, 0] = 1.0
        driven = np.zeros(nt, dtype=bool)
        for t, d in drives.items():
            j = tgt.index(t)
            driven[j] = True
            self.a[j], self.b[j], self.w[j] = src.index(d.a), src.index(d.b), d.w
            self.mode[j] = 1 if (d.a == d.b or d.w == 0.0) else 2
        self.driven = driven
        fb_s = ss.body_frame if ss is not None else np.eye(3)
        fb_t = ts.body_frame if ts is not None else np.eye(3)
        t_slot = ts.slot_of() if ts is not None else {}

        def src_point(j):
            return (1.0 - self.w[j]) * Xs[self.a[j]] + self.w[j] * Xs[self.b[j]]

        children = [tgt.children(j) for j in range(nt)]
        # joints closer than this to their parent are looked through (CMU's hands: finger joints at the wrist)
        eps_s, eps_t = 1e-6 * max(_height(src), 1e-9), 1e-6 * max(_height(tgt), 1e-9)
        self.align: dict[str, np.ndarray] = {}
        mats = []
        for j in np.flatnonzero(driven):
            c = self._primary_child(j, children, driven, t_slot)
            if c is not None:
                p_t, p_s = Xt[c] - Xt[j], src_point(c) - src_point(j)
            else:
                s = int(self.b[j] if self.w[j] >= 0.5 else self.a[j])
                p_t, _ = _bone_direction(Xt, children.__getitem__, tgt.parents, j, eps_t)
                p_s, via = _bone_direction(Xs, src.children, src.parents, s, eps_s)
                if p_t is None or p_s is None:
                    p_t = p_s = np.zeros(3)
                elif via != s and self.mode[j] == 1:
                    # the bone is turned by a joint at s's place (CMU's LeftFingerBase at LeftHand): follow it
                    self.a[j] = self.b[j] = via
            axis = 0 if t_slot.get(tgt.names[j]) in _FEET_SLOTS else 2
            A = None
            for ax in (axis, 2 - axis if axis != 1 else 0, 1):
                ft, fs = _frame(p_t, fb_t[ax]), _frame(p_s, fb_s[ax])
                if ft is not None and fs is not None:
                    A = fs @ ft.T
                    break
            if A is None:  # no bone to align (or a degenerate one): align the body frames
                A = fb_s.T @ fb_t
            mats.append(A)
        js = np.flatnonzero(driven)
        if len(js):  # every joint's alignment at once: A_j, C = A_j·T0, K = S0⁻¹·C (direct) or the blend's parts
            qa = from_matrix(np.stack(mats), orthogonalize=False)
            C = mul(qa, T0[js])
            Pa, Pb = conj(S0[self.a[js]]), conj(S0[self.b[js]])
            direct = self.mode[js] == 1
            self.K[js] = np.where(direct[:, None], mul(Pa, C), C)
            self.Pa[js[~direct]], self.Pb[js[~direct]] = Pa[~direct], Pb[~direct]
            for k, j in enumerate(js):
                self.align[tgt.names[j]] = qa[k]
        # root motion: the target hips (else the topmost mapped joint) follows its source joint's position
        root = ts.joint("hips") if ts is not None else None
        if root is None or not driven[tgt.index(root)]:
            cand = np.flatnonzero(driven)
            root = tgt.names[int(cand[np.argmin(tgt.depth[cand])])] if len(cand) else None
        self.root = root
        self.root_index = tgt.index(root) if root is not None else -1
        self.root_source = int(self.a[self.root_index]) if root is not None else -1
        ls, lt = leg_length(src, ss), leg_length(tgt, ts)
        if isinstance(scale, str):
            if scale != "legs":
                raise QuatrigError(f"scale must be 'legs' or a number, got {scale!r}")
            if ls and lt:
                self.scale = lt / ls
                self.scale_from = "legs"
            else:
                hs, ht = _height(src), _height(tgt)
                self.scale = ht / hs if hs > 0 and ht > 0 else 1.0
                self.scale_from = "heights"
        else:
            self.scale = float(scale)
            self.scale_from = "given"
            if not np.isfinite(self.scale) or self.scale <= 0:
                raise QuatrigError(f"scale must be a positive number, got {scale!r}")
        self.parents = tgt.parents.astype(np.int64)
        self.rest = np.ascontiguousarray(tgt.rest_rotations)
        self.rest_world = T0
        self.rest_positions = Xt
        self.source_feet = _feet(src, ss)
        self.target_feet = _feet(tgt, ts)
        self.source_ankles = _feet(src, ss, ("left_foot", "right_foot"))
        # figure heights from the legs (rest poses may be flat, as Bandai-Namco's): legs are ~0.49 of the height
        self.source_height = ls / 0.49 if ls else _height(src)
        self.target_height = lt / 0.49 if lt else _height(tgt)
        # the legs' anchor: source upper legs (averaged) and the target's mean hip joint in its hips' frame
        self.legs_anchor, self.legs_offset = None, None
        if root is not None and ss is not None and ts is not None:
            sl = [ss.joint(f"{s}_upper_leg") for s in ("left", "right")]
            tl = [ts.joint(f"{s}_upper_leg") for s in ("left", "right")]
            if all(sl) and all(tl) and self.root_index == tgt.index(ts.joint("hips") or tgt.names[0]):
                self.legs_anchor = [src.index(x) for x in sl]
                mid = Xt[[tgt.index(x) for x in tl]].mean(axis=0) - Xt[self.root_index]
                self.legs_offset = rotate(conj(T0[self.root_index]), mid)
        self.target_ankles = _feet(tgt, ts, ("left_foot", "right_foot"))
        self._stance = None  # the ankles (left, right) as columns of the feet arrays, when both figures have them
        if ss is not None and ts is not None:
            sa = [ss.joint(f"{s}_foot") for s in ("left", "right")]
            ta = [ts.joint(f"{s}_foot") for s in ("left", "right")]
            if all(sa) and all(ta):
                sa, ta = [src.index(x) for x in sa], [tgt.index(x) for x in ta]
                if all(x in self.source_feet for x in sa) and all(x in self.target_feet for x in ta):
                    self._stance = ([self.source_feet.index(x) for x in sa], [self.target_feet.index(x) for x in ta])
        from ..anim.contacts import figure_height

        self._source_figure_height = figure_height(src)
        self._feet_chains = (_ancestors_of(src.parents, self.source_feet),
                             _ancestors_of(self.parents, self.target_feet))  # fmt: skip
        self._fused_cache: dict = {}
        m = mapping
        self._meta = {
            "source": "",
            "mapping": m.names(),
            "drives": {t: (d.a, d.b, d.w) for t, d in m.drives.items() if d.w},
            "scale": self.scale,
            "scale_from": self.scale_from,
            "ground_shift": 0.0,
            "root": self.root,
            "root_mode": "legs",
            "stance": False,
            "stance_shift": 0.0,
            "source_slots": dict(ss.slots) if ss else None,
            "target_slots": dict(ts.slots) if ts else None,
        }

    def _primary_child(self, j, children, driven, t_slot):
        """The nearest mapped descendant on the body's main line (centre joints first, then the biggest)."""
        found = []
        for c in children[j]:
            stack = [c]
            while stack:
                k = stack.pop()
                if driven[k]:
                    found.append(k)
                else:
                    stack.extend(children[k])
        if len(found) <= 1:
            return found[0] if found else None
        names = self.target.names

        def centre(k):
            slot = t_slot.get(names[k])
            if slot is not None:
                return not slot.startswith(("left_", "right_"))
            return joint_side(names[k]) is None

        pool = [k for k in found if centre(k)] or found
        return max(pool, key=lambda k: _count(k, children))

    # ------------------------------------------------------------------ applying
    def target_rotations(self, source_world: np.ndarray, *, use_numba: bool | None = None) -> np.ndarray:
        """(F, Jt, 4) target local rotations from (F, Js, 4) source world rotations."""
        S = np.ascontiguousarray(source_world, dtype=np.float64)
        f = S.shape[0]
        nt = len(self.target)
        if use_numba is None:
            use_numba = f * nt >= _kernels.NUMBA_THRESHOLD and _kernels.numba_enabled()
        out = np.empty((f, nt, 4))
        if use_numba:
            from ._kernels import retarget_rotations

            retarget_rotations(S, self.mode, self.a, self.b, self.w, self.K, self.Pa, self.Pb, self.parents,
                               self.rest, out)  # fmt: skip
            return out
        return _rotations_np(self, S, out)

    def root_positions(self, source_positions: np.ndarray) -> np.ndarray:
        """(F, 3) target root-joint local translations from the source root joint's world positions (F, 3)."""
        p = self.scale * source_positions
        j = self.root_index
        par = self.parents[j]
        if par < 0:
            return p
        return rotate(conj(self.rest_world[par]), p - self.rest_positions[par])

    def _fused(self, root: str):
        """Arrays of the one-pass path for a root mode: which source joints it reads (1: world rotation,
        2: world rotation and position), and the root's indices (ri) and numbers (rf)."""
        got = self._fused_cache.get(root)
        if got is not None:
            return got
        src = self.source
        sp = src.parents
        need = np.zeros(len(src), dtype=np.int64)

        def mark(j, level, arr=need):  # the joint and its ancestors, up to ``level``
            while j >= 0 and arr[j] < level:
                arr[j] = level
                j = sp[j]

        for j in np.flatnonzero(self.driven):
            mark(int(self.a[j]), 1)
            mark(int(self.b[j]), 1)
        ri = np.full(5, -1, dtype=np.int64)
        rf = np.zeros(11)
        rf[0] = self.scale
        if self.root is not None:
            j = self.root_index
            par = int(self.parents[j])
            ri[0], ri[1], ri[4] = j, par, self.root_source
            if root == "legs" and self.legs_anchor is not None:
                ri[2], ri[3] = self.legs_anchor
                rf[1:4] = self.legs_offset
                mark(self.legs_anchor[0], 2)
                mark(self.legs_anchor[1], 2)
            else:
                mark(self.root_source, 2)
            if par >= 0:
                rf[4:8] = conj(self.rest_world[par])
                rf[8:11] = self.rest_positions[par]
        for j in self.source_feet:  # the feet chains' positions (ground and stance)
            mark(j, 2)
        feet = tuple(np.asarray(x, dtype=np.int64) for x in (self.source_feet, self._feet_chains[1], self.target_feet))
        # the kernel's modes: −1 for an unmapped joint whose world rotation nothing reads (no mapped joint or
        # feet chain below it, not the root): it only gets its rest rotation
        mode = self.mode.copy()
        read = np.zeros(len(mode), dtype=bool)
        read[feet[1]] = True
        if self.root is not None:
            read[self.root_index] = True
        for j in range(len(mode) - 1, -1, -1):
            p = self.parents[j]
            if p >= 0 and (mode[j] != 0 or read[j]):
                read[p] = True  # a mapped child's local rotation, or a read child's world, reads the parent's
        mode[(mode == 0) & ~read] = -1
        got = self._fused_cache[root] = (need, ri, rf) + feet + (mode,)
        return got

    def apply(self, clip, *, ground: bool = True, root: str = "legs", stance: bool = True, name: str | None = None):
        """The clip (on the plan's source skeleton) retargeted: what :func:`retarget` returns, the plan reused.

        Retargeting many clips between the same two skeletons builds the plan (slots, alignment) once;
        ``plan(clip)`` is the same call.
        """
        sk = clip.skeleton
        if sk is not self.source and _skeleton_key(sk) != _skeleton_key(self.source) and sk != self.source:
            raise QuatrigError("apply: the clip is not on this plan's source skeleton")
        return self._apply(clip, self.target, ground=ground, root=root, stance=stance, name=name)

    __call__ = apply

    def _apply(self, clip, target, *, ground: bool, root: str, stance: bool = True, name: str | None,
               use_numba: bool | None = None):  # fmt: skip
        """One pass over the frames (source FK: world rotations, positions only on the root's and the feet's
        chains; the target's local rotations and translations; both figures' feet), then the root's ground
        height from ≤ 240 frames and its stance correction from the source's foot contacts."""
        from ..anim.clip import FrameClip

        if root not in ("legs", "hips"):
            raise QuatrigError(f"root must be 'legs' or 'hips', got {root!r}")
        if not isinstance(clip, FrameClip):
            clip = clip.to_frames()
        R = np.ascontiguousarray(clip.rotations, dtype=np.float64)
        Tr = np.ascontiguousarray(clip.translations, dtype=np.float64)
        f, nt = R.shape[0], len(self.target)
        need, ri, rf, sfeet, tchain, tfeet, kmode = self._fused(root)
        if use_numba is None:
            work = f * (nt + int(np.count_nonzero(need)))
            use_numba = _kernels.numba_worth(work, _kernels.NUMBA_THRESHOLD, _kernels.FIRST_USE["fk"], "retarget")
        rot, trans = np.empty((f, nt, 4)), np.empty((f, nt, 3))
        feet_s, feet_t = np.empty((f, len(sfeet), 3)), np.empty((f, len(tfeet), 3))
        if use_numba:
            from ._kernels import retarget_clip

            unit, continuous = retarget_clip(R, Tr, self.source.parents, need, kmode, self.a, self.b, self.w,
                                             self.K, self.Pa, self.Pb, self.parents, self.rest, self.target.offsets,
                                             ri, rf, sfeet, tchain, tfeet, rot, trans, feet_s, feet_t)  # fmt: skip
        else:
            unit, continuous = _clip_np(self, R, Tr, need, ri, rf, sfeet, tchain, tfeet, rot, trans, feet_s, feet_t)
        if not unit:
            rot /= np.sqrt(np.einsum("fji,fji->fj", rot, rot))[..., None]
        if not continuous:
            rot = np.ascontiguousarray(unroll(rot, axis=0))
        shift, moved = 0.0, None
        if self.root is not None:
            j, par = self.root_index, self.parents[self.root_index]
            if ground and len(sfeet) and len(tfeet):
                idx = _ground_frames(f)
                shift = _ground_level(self, feet_s[idx, :, 1], feet_t[idx, :, 1])
            if stance and self._stance is not None:
                moved = _stance_shift(self, feet_s, feet_t, clip.fps, use_numba)
            if (shift or moved is not None) and par < 0:  # in place on the root's column (no (F, 3) temporaries)
                tr = trans[:, j]
                tr[:, 1] += shift
                if moved is not None:
                    tr[:, 0] += moved[:, 0]
                    tr[:, 2] += moved[:, 1]
            elif shift or moved is not None:  # a root under a parent: the shift in the parent's rest frame
                d = np.zeros((f, 3)) if moved is not None else np.zeros((1, 3))
                d[:, 1] = shift
                if moved is not None:
                    d[:, [0, 2]] = moved
                trans[:, j] += rotate(conj(self.rest_world[par]), d)
        meta = dict(self._meta)
        meta.update(source=clip.name, mapping=dict(meta["mapping"]), drives=dict(meta["drives"]),
                    ground_shift=shift, root_mode=root, stance=moved is not None,
                    stance_shift=0.0 if moved is None else float(np.linalg.norm(moved[-1])))  # fmt: skip
        for k in ("source_slots", "target_slots"):
            if meta[k] is not None:
                meta[k] = dict(meta[k])
        return FrameClip._trusted(target, rot, trans, clip.fps, start=clip.start, name=name or clip.name,
                                  metadata={"retarget": meta})  # fmt: skip


def _bone_direction(X: np.ndarray, children, parents, j: int, eps: float) -> tuple[np.ndarray | None, int]:
    """Rest direction of an end joint's bone (one with no mapped descendant, e.g. a hand), and the joint that
    turns it: from ``X[j]`` to the first joint k of its longest chain, and k's parent; (None, j) when j has no
    descendant.

    ``X`` : (J, 3) rest positions; ``children(k)`` : k's children; ``parents`` : (J,).  A child within ``eps``
    of j is looked through (CMU's hands have their finger and thumb joints at the wrist, the fingers' length
    one joint further down; the finger joint's rotation then turns the hand).  Of several chains the one
    reaching farthest from j is taken (the fingers, not the thumb; a hand's middle finger): a mean of the
    chains would lean toward the thumb (24° in CMU's hands).
    """
    best, best_reach = None, -1.0
    stack = list(children(j))
    while stack:
        k = stack.pop()
        if np.linalg.norm(X[k] - X[j]) <= eps:
            stack.extend(children(k))
            continue
        sub, reach = [k], 0.0
        while sub:
            d = sub.pop()
            reach = max(reach, float(np.linalg.norm(X[d] - X[j])))
            sub.extend(children(d))
        if reach > best_reach + eps:
            best, best_reach = k, reach
    if best is None:
        return None, j
    return X[best] - X[j], int(parents[best])


def _count(k, children) -> int:
    n, stack = 0, [k]
    while stack:
        x = stack.pop()
        n += 1
        stack.extend(children[x])
    return n


def _height(sk) -> float:
    y = sk.world_positions()[:, 1]
    return float(y.max() - y.min())


def _try_slots(sk):
    try:
        return auto_slots(sk)
    except NotHumanoid:
        return None


def _feet(sk, slots, which=_FEET_SLOTS) -> list[int]:
    if slots is not None:
        js = [slots.joint(s) for s in which]
        js = [sk.index(j) for j in js if j]
        if js:
            return js
    from ..anim.contacts import foot_joints

    return [sk.index(j) for j in foot_joints(sk)]


# ---------------------------------------------------------------------- plans, cached per skeleton pair

#: Plans kept (least recently used dropped first): (source, target, mapping, scale) → plan.
PLAN_CACHE_SIZE = 32
_plans: OrderedDict = OrderedDict()
_plans_lock = threading.Lock()


def _skeleton_key(sk) -> tuple:
    """What a plan depends on in a skeleton (its content: equal skeletons loaded twice share a plan)."""
    return (sk.names, sk.parents.tobytes(), sk.offsets.tobytes(), sk.rest_rotations.tobytes(), sk.end_sites.tobytes())


def _freeze(x):
    if isinstance(x, dict):
        return ("dict", tuple(sorted((str(k), _freeze(v)) for k, v in x.items())))
    if isinstance(x, (list, tuple)):
        return tuple(_freeze(v) for v in x)
    hash(x)  # TypeError for what cannot be a key
    return x


def _mapping_key(mapping):
    """A hashable stand-in for ``mapping`` (a file by its path, size and modification time), or None."""
    if isinstance(mapping, Mapping):
        return ("mapping", id(mapping), tuple((t, d.a, d.b, d.w) for t, d in mapping.drives.items()))
    if isinstance(mapping, str) and mapping in ("auto", "names"):
        return ("str", mapping)
    if isinstance(mapping, dict):
        try:
            return ("dict", _freeze(mapping))
        except TypeError:
            return None
    if isinstance(mapping, (str, os.PathLike)):
        try:
            st = os.stat(mapping)
        except OSError:
            return None  # resolve_mapping says what is wrong
        return ("file", os.path.abspath(os.fspath(mapping)), st.st_mtime_ns, st.st_size)
    return None


def _cached_plan(src, tgt, mapping, scale, verbose, source_name, target_name) -> RetargetPlan:
    """The plan of (src, tgt, mapping, scale), built once: a second call on the same pair only looks it up
    (and prints again what the automatic mapper matched, when verbose)."""
    if verbose is None:
        verbose = isinstance(mapping, str) and mapping == "auto"
    mkey = _mapping_key(mapping)
    skey = scale if isinstance(scale, str) else ("num", float(scale)) if np.isscalar(scale) else None
    key = None if mkey is None or skey is None else (_skeleton_key(src), _skeleton_key(tgt), mkey, skey)
    hit = None
    if key is not None:
        with _plans_lock:
            hit = _plans.get(key)
            if hit is not None:
                _plans.move_to_end(key)
        if hit is not None and mkey[0] == "mapping" and hit[2] is not mapping:
            hit = None  # another Mapping object that got the same id
        # the text names the clip and the target: said again only for the same names, else resolved anew
        if hit is not None and (not verbose or (hit[1] is not None and hit[3] == (source_name, target_name))):
            if verbose:
                sys.stderr.write(hit[1])
            return hit[0]
    said = None
    if verbose:  # what it prints is kept, to say it again when the cached plan is used
        buf = io.StringIO()
        with redirect_stderr(buf):
            m = resolve_mapping(src, tgt, mapping, source_name=source_name, target_name=target_name, verbose=True)
        said = buf.getvalue()
        sys.stderr.write(said)
    else:
        m = resolve_mapping(src, tgt, mapping, source_name=source_name, target_name=target_name, verbose=False)
    if not m.drives:
        raise QuatrigError("the mapping maps no joint: nothing to retarget (check the names, or give a mapping)")
    rp = hit[0] if hit is not None else RetargetPlan(src, tgt, m, scale=scale)  # a hit only lacked its text
    if key is not None:
        with _plans_lock:
            _plans[key] = (rp, said, mapping if mkey[0] == "mapping" else None, (source_name, target_name))
            while len(_plans) > PLAN_CACHE_SIZE:
                _plans.popitem(last=False)
    return rp


def clear_plans() -> None:
    """Forget every cached plan (they are rebuilt on the next call; a mapping file edited in place within
    the same second and size is the one case where this matters)."""
    with _plans_lock:
        _plans.clear()


def plan(source, target, mapping="auto", *, scale="legs", verbose: bool | None = None) -> RetargetPlan:
    """The reusable plan of retargeting from ``source``'s skeleton onto ``target`` (ozz-style: build once,
    apply to many clips).

    Everything that depends only on the two skeletons and the mapping — the slots, the joint mapping, the
    rest alignments ``A_j``, the chain blends, the root scale, the feet chains — is computed here, once
    per (source, target, mapping, scale): :func:`retarget` keeps the same plans (the last
    :data:`PLAN_CACHE_SIZE`), so its second call on a pair pays only for the frames.

    Parameters
    ----------
    source, target : Skeleton, Clip or path
        The skeletons (a clip or a file gives its skeleton).
    mapping, scale, verbose
        As :func:`retarget`.

    Returns
    -------
    RetargetPlan
        ``plan(clip, ground=True, root='legs', stance=True, name=None)`` (or ``plan.apply``) retargets a
        clip on the source skeleton; the result is what :func:`retarget` gives.  Its arrays are shared
        with the cache: treat them as read only.

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> from quatrig.retarget.figures import scheme_skeleton
    >>> wave = demos.wave()
    >>> p = plan(wave.skeleton, scheme_skeleton("mixamo", a_pose=45, units=100), verbose=False)
    >>> out = p(wave)
    >>> out.skeleton.names[0], len(out) == len(wave), round(p.scale, 6)
    ('mixamorig:Hips', True, 100.0)
    >>> [len(p(c)) for c in (wave.frames(slice(0, 10)), wave)] == [10, len(wave)]   # many clips, one plan
    True
    """
    src, sname = _as_skeleton(source, "source")
    tgt, tname = _as_skeleton(target)
    rp = _cached_plan(src, tgt, mapping, scale, verbose, sname, tname)
    out = object.__new__(RetargetPlan)  # the cached plan's arrays (shared, read only), the caller's skeletons
    out.__dict__.update(rp.__dict__)
    out.source, out.target = src, tgt
    return out


def _world_np(plan: RetargetPlan, S: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Target world rotations into ``out`` (F, Jt, 4), parents first, from source world rotations S (F, Js, 4)."""
    mul_np, slerp_np = _kernels.mul_np, _kernels.slerp_np
    f, nt = S.shape[0], len(plan.target)
    tmp = np.empty((f, 4))
    for j in range(nt):
        p, m = plan.parents[j], plan.mode[j]
        if m == 0:
            if p < 0:
                out[:, j] = plan.rest[j]
            else:
                mul_np(out[:, p], plan.rest[j], out[:, j])
        elif m == 1:
            mul_np(S[:, plan.a[j]], plan.K[j], out[:, j])
        else:
            da = mul_np(S[:, plan.a[j]], plan.Pa[j], np.empty((f, 4)))
            db = mul_np(S[:, plan.b[j]], plan.Pb[j], tmp)
            mul_np(slerp_np(da, db, np.full(f, plan.w[j])), plan.K[j], out[:, j])
    return out


def _local_np(plan: RetargetPlan, out: np.ndarray) -> np.ndarray:
    """World rotations in ``out`` made local (parent world⁻¹ · world), children first, in place."""
    mul_np = _kernels.mul_np
    sign = np.array([1.0, -1.0, -1.0, -1.0])
    for j in range(len(plan.target) - 1, -1, -1):
        p = plan.parents[j]
        if plan.mode[j] == 0:
            out[:, j] = plan.rest[j]
        elif p >= 0:
            mul_np(out[:, p] * sign, out[:, j].copy(), out[:, j])
    return out


def _rotations_np(plan: RetargetPlan, S: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The numpy path of :meth:`RetargetPlan.target_rotations`."""
    return _local_np(plan, _world_np(plan, S, out))


def _source_fk_np(parents, need, R, Tr):
    """Joint-major world rotations (Js, F, 4) and positions (Js, F, 3) of the joints ``need`` marks (numpy)."""
    mul_np, rotate_np = _kernels.mul_np, _kernels.rotate_np
    ns, f = R.shape[1], R.shape[0]
    W, P = np.empty((ns, f, 4)), np.empty((ns, f, 3))
    for j in np.flatnonzero(need):
        p = parents[j]
        if p < 0:
            W[j] = R[:, j]
            if need[j] == 2:
                P[j] = Tr[:, j]
            continue
        mul_np(W[p], R[:, j], W[j])
        if need[j] == 2:
            rotate_np(W[p], Tr[:, j], P[j], unit=True)
            P[j] += P[p]
    return W, P


def _clip_np(plan: RetargetPlan, R, Tr, need, ri, rf, sfeet, tchain, tfeet, rot, trans, feet_s, feet_t):
    """The numpy path of the one-pass retargeting (same answers as the numba kernel, to rounding)."""
    W, P = _source_fk_np(plan.source.parents, need, R, Tr)
    _world_np(plan, W.swapaxes(0, 1), rot)
    trans[:] = plan.target.offsets
    j, par, an0, an1, rsrc = (int(x) for x in ri)
    if j >= 0:
        if an0 >= 0:
            off = _kernels.rotate_np(rot[:, j], rf[1:4], np.empty((len(R), 3)), unit=True)
            p = rf[0] * 0.5 * (P[an0] + P[an1]) - off
        else:
            p = rf[0] * P[rsrc]
        if par >= 0:
            p = _kernels.rotate_np(rf[4:8], p - rf[8:11], np.empty_like(p), unit=True)
        trans[:, j] = p
    _local_np(plan, rot)
    feet_s[:] = P[sfeet].swapaxes(0, 1)
    if len(tfeet):
        feet_t[:] = _chain_positions(plan.parents, tchain, tfeet, rot, trans)
    n2 = np.einsum("fji,fji->fj", rot, rot)
    unit = bool(np.abs(n2 - 1.0).max() <= 2e-12)
    return unit, not (len(rot) > 1 and np.any(np.einsum("fji,fji->fj", rot[1:], rot[:-1]) < 0))


def retarget(
    clip,
    target,
    mapping="auto",
    *,
    scale="legs",
    ground: bool = True,
    root: str = "legs",
    stance: bool = True,
    feet: str | None = None,
    verbose: bool | None = None,
    name: str | None = None,
):
    """The motion of ``clip`` on the ``target`` skeleton (world-space rest alignment; see the module docstring).

    Parameters
    ----------
    clip : Clip or path
        The source motion (a KeyframeClip is sampled at its keys' rate: 30 fps unless it has one).
    target : Skeleton, Clip, path or name
        The skeleton to play it on (a clip or file gives its skeleton; a name is a built-in figure, as
        ``quatrig retarget --to`` takes it: 'humanoid', 'mixamo', 'unreal', 'smpl', …).
    mapping : 'auto', 'names', dict, or path to a TOML file
        See :func:`~quatrig.retarget.mapping.resolve_mapping`: 'auto' maps through the canonical slots
        (CMU, Bandai-Namco, Mixamo, SMPL, LAFAN1, Unreal, Unity, quatrig's humanoid …); a dict maps
        target joint → source joint; a TOML file overrides or completes the automatic mapping.
    scale : 'legs' or float
        Root translation factor: target leg length / source leg length (default), or a number.
    ground : bool
        Move the root up or down once so the retargeted feet rest on the source's ground level (scaled).
    root : {'legs', 'hips'}
        What the scaled source position places: 'legs' (default) puts the point between the target's hip
        joints (upper legs) where the source's is, scaled, so pelvises of other shapes (CMU's hip joints sit
        low and forward of its hips) do not make the feet slide when the pelvis turns; 'hips': the hips
        joint follows the source's hips, scaled.
    stance : bool
        Correct the root's horizontal path while the source plants a foot, so the target's planted ankle
        moves as the source's did (scaled): the target's feet then slide no more than the source's, whatever
        its hip width or leg proportions (default).  False: the root is placed by the scaled source
        position alone (exactly invertible, A → B → A).
    feet : None or 'lock'
        'lock': clean foot sliding with :func:`quatrig.ik.lock_feet` (needs the IK module).
    verbose : bool, optional
        Print what the automatic mapping matched (default: True for ``mapping='auto'``).
    name : str, optional
        Name of the result (default: the source clip's).

    Returns
    -------
    FrameClip
        On ``target``, at the source's frame rate; ``metadata['retarget']`` holds ``mapping`` (target joint
        → source joint), ``scale``, ``root``, ``source`` and the slot tables.

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> from quatrig.figures import humanoid
    >>> out = retarget(demos.wave(), humanoid(), verbose=False)
    >>> out.metadata["retarget"]["mapping"]["LeftHand"], round(out.metadata["retarget"]["scale"], 6)
    ('LeftHand', 1.0)
    """
    clip = _as_clip(clip)
    tgt, tname = _as_skeleton(target)
    src = clip.skeleton
    if feet not in (None, "lock"):
        raise QuatrigError(f"feet must be None or 'lock', got {feet!r}")
    if feet == "lock":
        try:
            from ..ik import lock_feet
        except ImportError:
            raise QuatrigError("feet='lock' needs quatrig.ik (the IK module), which is not installed here") from None
    rp = _cached_plan(src, tgt, mapping, scale, verbose, clip.name or "source", tname)
    out = rp._apply(clip, tgt, ground=ground, root=root, stance=stance, name=name)
    if feet == "lock":
        meta = out.metadata["retarget"]
        out = lock_feet(out)
        out.metadata.setdefault("retarget", meta)
    return out


def _chain_positions(parents, chain, joints, R, Tr) -> np.ndarray:
    """(n, K, 3) world positions of ``joints`` from local rotations R (n, J, 4) and translations Tr (n, J, 3),
    computing only ``chain`` (the joints and their ancestors, parents first)."""
    mul_np, rotate_np = _kernels.mul_np, _kernels.rotate_np
    n = R.shape[0]
    W, P = {}, {}
    for j in chain:
        p = parents[j]
        if p < 0:
            W[j], P[j] = R[:, j], Tr[:, j]
        else:
            W[j] = mul_np(W[p], R[:, j], np.empty((n, 4)))
            P[j] = P[p] + rotate_np(W[p], Tr[:, j], np.empty((n, 3)), unit=True)
    return np.stack([P[j] for j in joints], axis=1)


def _ancestors_of(parents, joints) -> list[int]:
    keep = set()
    for j in joints:
        while j >= 0 and j not in keep:
            keep.add(int(j))
            j = parents[j]
    return sorted(keep)


def _ground_frames(f: int) -> np.ndarray:
    """The ≤ 240 frames (evenly spread, distinct) the ground level is estimated from."""
    if f <= 240:
        return np.arange(f, dtype=np.int64)
    return np.linspace(0, f - 1, 240).round().astype(np.int64)  # steps ≥ 1: distinct after rounding


def _percentile_2(x: np.ndarray) -> float:
    """``np.percentile(x, 2.0)`` (linear interpolation between the sorted values), without its overhead."""
    h = 0.02 * (len(x) - 1)
    lo = int(h)
    hi = min(lo + 1, len(x) - 1)
    v = np.partition(x, (lo, hi))
    a, b, t = v[lo], v[hi], h - lo
    return float(a + (b - a) * t if t < 0.5 else b - (b - a) * (1 - t))  # numpy's _lerp, to the last bit


def _ground_level(plan: RetargetPlan, ys: np.ndarray, yt: np.ndarray) -> float:
    """Root height change from the feet heights (S, K) of the source and the target on the subsample: the
    ground of each is the 2nd percentile of its lowest foot joint's height, the source's scaled."""
    return plan.scale * _percentile_2(ys.min(axis=1)) - _percentile_2(yt.min(axis=1))


def _stance_nb(plan: RetargetPlan, feet_s: np.ndarray, feet_t: np.ndarray, fps: float):
    """The numba kernel of :func:`_stance_shift`: (correction (F, 2), ankles' contacts (F, 2), planted pairs)."""
    from ._kernels import stance

    ks, kt = plan._stance
    f, h = len(feet_s), plan.source_height
    t = np.arange(f) / fps
    y = feet_s[:, ks, 1]
    ground = _percentile_2(y.min(axis=1))  # the ground and levels as contacts() finds them (np.percentile's)
    own = np.array([_percentile_2(y[:, k]) for k in range(y.shape[1])])
    level = np.where(own - ground <= 0.15 * plan._source_figure_height, np.maximum(own, ground), ground)
    diffx = np.diff(t)
    dx = float(diffx[0]) if (diffx == diffx[0]).all() else 0.0  # np.gradient's uniform spacing, else 0
    dt = dx if dx > 0 else float(np.median(diffx))  # as contacts(): 1/fps can round the other way on long clips
    min_frames = int(np.ceil(0.05 / dt - 1e-9)) if dt > 0 else 1
    out, mask = np.empty((f, 2)), np.empty((len(ks), f), dtype=bool)
    pairs = stance(feet_s, feet_t, np.asarray(ks, dtype=np.int64), np.asarray(kt, dtype=np.int64), t, dx, level,
                   0.06 * h, 0.35 * h, 0.5, min_frames, plan.scale, out, mask)  # fmt: skip
    return out, mask.T, pairs


def _stance_shift(plan: RetargetPlan, feet_s: np.ndarray, feet_t: np.ndarray, fps: float,
                  use_numba: bool = False) -> np.ndarray | None:  # fmt: skip
    """(F, 2) horizontal (x, z) root correction that makes each planted foot move as the source's, scaled.

    The source's ankles' contacts are detected as :func:`quatrig.anim.contacts.contacts` does (thresholds
    6 % and 35 %/s of the figure's height from its legs); between two frames where an ankle is planted in
    both, the target root moves by the difference between the source ankle's step (scaled) and the target
    ankle's (equal weights when both feet are planted).  The sum of these steps is the correction: it
    changes only during contacts and is carried through the swing.  None when the source never plants a
    foot (nothing to correct).  The numba kernel (``use_numba``) gives the same contacts and correction.
    """
    from ..anim.contacts import _detect

    ks, kt = plan._stance
    f = len(feet_s)
    if f < 3:
        return None
    h = plan.source_height
    if use_numba:
        out, _, pairs = _stance_nb(plan, feet_s, feet_t, fps)
        return out if pairs else None
    ps, pt = feet_s[:, ks], feet_t[:, kt]
    names = tuple(plan.source.names[plan.source_feet[k]] for k in ks)
    c = _detect(names, np.arange(f) / fps, ps, plan._source_figure_height, 0.06 * h, 0.35 * h, None, 0.5, 0.05)
    both = c.mask[1:] & c.mask[:-1]
    n = both.sum(axis=1)
    if not n.any():
        return None
    # in place, few temporaries (a process that keeps its results pays a page fault per fresh 4 kB)
    w = np.divide(both, n[:, None], out=np.zeros(both.shape), where=n[:, None] > 0)
    hs, ht = ps[..., ::2], pt[..., ::2]  # (x, z) views
    step = np.subtract(hs[1:], hs[:-1])
    step *= plan.scale
    step -= ht[1:]
    step += ht[:-1]
    step *= w[..., None]
    out = np.empty((f, 2))
    out[0] = 0.0
    step.sum(axis=1, out=out[1:])
    return np.cumsum(out, axis=0, out=out)
