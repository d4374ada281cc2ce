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
ground level is the source's (scaled).
"""

from __future__ import annotations

import os

import numpy as np

from .. import _kernels
from ..errors import QuatrigError
from ..quat import conj, from_matrix, mul, rotate
from .mapping import Mapping, resolve_mapping
from .slots import NotHumanoid, SlotMap, auto_slots, joint_side

__all__ = ["retarget", "RetargetPlan", "leg_length"]

_FEET_SLOTS = ("left_foot", "right_foot", "left_toe", "right_toe")


def _as_skeleton(target, what: str = "target"):
    from ..anim.clip import Clip
    from ..skeleton import Skeleton

    if isinstance(target, Skeleton):
        return target, what
    if isinstance(target, Clip):
        return target.skeleton, target.name or what
    if isinstance(target, (str, os.PathLike)):
        from ..io import load

        obj = load(target)
        if isinstance(obj, (list, tuple)):
            obj = obj[0]
        return obj.skeleton, os.path.basename(os.fspath(target))
    raise QuatrigError(f"{what} must be a Skeleton, a Clip or a file quatrig loads, got {type(target).__name__}")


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
        self.align: dict[str, np.ndarray] = {}
        for j in np.flatnonzero(driven):
            c = self._primary_child(j, children, driven, t_slot)
            if c is not None:
                p_t, p_s = Xt[c] - Xt[j], src_point(c) - src_point(j)
            else:
                kids_t = children[j]
                s = self.b[j] if self.w[j] >= 0.5 else self.a[j]
                kids_s = src.children(int(s))
                if kids_t and kids_s:
                    p_t = Xt[kids_t].mean(axis=0) - Xt[j]
                    p_s = Xs[kids_s].mean(axis=0) - Xs[s]
                else:
                    p_t = p_s = np.zeros(3)
            axis = 0 if t_slot.get(tgt.names[j]) in _FEET_SLOTS else 2
            A = None
            for ax in (axis, 2 - axis if axis != 1 else 0, 1):
                ft, fs = _frame(p_t, fb_t[ax]), _frame(p_s, fb_s[ax])
                if ft is not None and fs is not None:
                    A = fs @ ft.T
                    break
            if A is None:  # no bone to align (or a degenerate one): align the body frames
                A = fb_s.T @ fb_t
            qa = from_matrix(A, orthogonalize=False)
            self.align[tgt.names[j]] = qa
            C = mul(qa, T0[j])
            Pa, Pb = conj(S0[self.a[j]]), conj(S0[self.b[j]])
            if self.mode[j] == 1:
                self.K[j] = mul(Pa, C)
            else:
                self.K[j], self.Pa[j], self.Pb[j] = C, Pa, Pb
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

    def apply(self, clip, *, ground: bool = True, root: str = "legs", name: str | None = None):
        """The clip (on the plan's source skeleton) retargeted: what :func:`retarget` returns, the plan reused.

        Retargeting many clips between the same two skeletons builds the plan (slots, alignment) once.
        """
        from ..anim.clip import FrameClip

        if clip.skeleton is not self.source and clip.skeleton != self.source:
            raise QuatrigError("apply: the clip is not on this plan's source skeleton")
        if not isinstance(clip, FrameClip):
            clip = clip.to_frames()
        src, tgt = self.source, self.target
        world = src.fk(clip.rotations, clip.translations)
        rot = self.target_rotations(world.rotations)
        trans = np.empty(rot.shape[:2] + (3,))
        trans[:] = tgt.offsets
        shift = 0.0
        if root not in ("legs", "hips"):
            raise QuatrigError(f"root must be 'legs' or 'hips', got {root!r}")
        if self.root is not None:
            j, par = self.root_index, self.parents[self.root_index]
            if root == "legs" and self.legs_anchor is not None:
                # the hips go where the target's hip joints (between the upper legs) land on the source's, scaled
                anchor = world.positions[:, self.legs_anchor].mean(axis=1)
                hips_world = rot[:, j] if par < 0 else mul(self.rest_world[par], rot[:, j])
                trans[:, j] = self.root_positions(anchor - rotate(hips_world, self.legs_offset) / self.scale)
            else:
                trans[:, j] = self.root_positions(world.positions[:, self.root_source])
            if ground:
                shift = _ground_shift(self, world.positions, rot, trans)
                if shift:
                    j, par = self.root_index, self.parents[self.root_index]
                    up = np.array([0.0, shift, 0.0])
                    trans[:, j] += up if par < 0 else rotate(conj(self.rest_world[par]), up)

        m = self.mapping
        meta = {
            "source": clip.name,
            "mapping": m.names(),
            "drives": {t: (d.a, d.b, d.w) for t, d in m.drives.items() if d.w},
            "scale": self.scale,
            "scale_from": self.scale_from,
            "ground_shift": shift,
            "root": self.root,
            "root_mode": root,
            "source_slots": dict(self.source_slots.slots) if self.source_slots else None,
            "target_slots": dict(self.target_slots.slots) if self.target_slots else None,
        }
        return FrameClip(tgt, rot, trans, fps=clip.fps, start=clip.start, name=name or clip.name,
                         metadata={"retarget": meta})  # fmt: skip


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


def _rotations_np(plan: RetargetPlan, S: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The numpy path: world rotations parents first into ``out``, then local rotations children first."""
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
    sign = np.array([1.0, -1.0, -1.0, -1.0])
    for j in range(nt - 1, -1, -1):
        p = plan.parents[j]
        if plan.mode[j] == 0:
            out[:, j] = plan.rest[j]
        elif p >= 0:
            mul_np(out[:, p] * sign, out[:, j].copy(), out[:, j])
    return out


def retarget(
    clip,
    target,
    mapping="auto",
    *,
    scale="legs",
    ground: bool = True,
    root: str = "legs",
    feet: str | None = None,
    verbose: bool | None = None,
    name: str | None = None,
):
    """The motion of ``clip`` on the ``target`` skeleton (world-space rest alignment; see the module docstring).

    Parameters
    ----------
    clip : Clip or path
        The source motion (a KeyframeClip is sampled at its keys' rate: 30 fps unless it has one).
    target : Skeleton, Clip or path
        The skeleton to play it on (a clip or file gives its skeleton).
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
    if verbose is None:
        verbose = isinstance(mapping, str) and mapping == "auto"
    m = resolve_mapping(src, tgt, mapping, source_name=clip.name or "source", target_name=tname, verbose=verbose)
    if not m.drives:
        raise QuatrigError("the mapping maps no joint: nothing to retarget (check the names, or give a mapping)")
    plan = RetargetPlan(src, tgt, m, scale=scale)
    out = plan.apply(clip, ground=ground, root=root, name=name)
    if feet == "lock":
        meta = out.metadata["retarget"]
        out = lock_feet(out)
        out.metadata.setdefault("retarget", meta)
    return out


def _ground_shift(plan: RetargetPlan, src_pos: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> float:
    """Root height change that puts the target feet's ground level at the source's (scaled), from ≤ 240 frames."""
    if not plan.source_feet or not plan.target_feet:
        return 0.0
    f = rot.shape[0]
    idx = np.unique(np.linspace(0, f - 1, min(f, 240)).round().astype(np.int64))
    g_s = float(np.percentile(src_pos[idx][:, plan.source_feet, 1].min(axis=1), 2.0))
    tp = plan.target.fk(rot[idx], trans[idx]).positions
    g_t = float(np.percentile(tp[:, plan.target_feet, 1].min(axis=1), 2.0))
    return plan.scale * g_s - g_t
