"""Timeline constraints solved by IK on the whole batch of sampled times: reach for a point, look at one.

:class:`Reach` and :class:`LookAt` are post-passes of a :class:`quatrig.anim.Timeline` (its
``constraints``): after the per-bone moves are sampled, each one moves its bone toward a world target
with a weight that eases in over ``duration`` (and out over ``release``), within the skeleton's limits.
They are also the ``reach = [x, y, z]`` and ``look_at = [x, y, z]`` moves of timeline files, and the
``[limits]`` table there; importing :mod:`quatrig.ik` registers them with the file schema.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import QuatrigError
from . import _math as m

__all__ = ["Reach", "LookAt", "limits_from_spec"]


class _Eased:
    """The weight of a constraint in time: 0 before ``start``, eases to 1 over ``duration``, holds for
    ``hold`` seconds (forever by default), then eases back to 0 over ``release``."""

    def __repr__(self) -> str:
        tgt = "moving" if callable(self.target) else np.round(self.target, 4).tolist()
        return f"{type(self).__name__}({self.bone!r}, {tgt}, start={self.start:g}, duration={self.duration:g})"

    def _init_time(self, start, duration, easing, hold, release):
        from ..anim.easing import get_easing

        self.start, self.duration = float(start), float(duration)
        self.hold = float("inf") if hold is None else float(hold)
        self.release = float(release)
        for k in ("start", "duration", "release"):
            v = getattr(self, k)
            if not math.isfinite(v) or (k != "start" and v < 0):
                raise QuatrigError(f"{type(self).__name__} of {self.bone!r}: {k} must be a finite number ≥ 0")
        if not (self.hold >= 0):
            raise QuatrigError(f"{type(self).__name__} of {self.bone!r}: hold must be ≥ 0 seconds")
        self.easing = easing
        self._ease = get_easing(easing)

    @property
    def end(self) -> float:
        """When the constraint stops changing (the end of its ease-in, or of its release)."""
        tail = self.hold + self.release if math.isfinite(self.hold) else 0.0
        return self.start + self.duration + tail

    def weight(self, t: np.ndarray) -> np.ndarray:
        """(T,) weight in [0, 1] at times t."""
        t = np.asarray(t, dtype=np.float64)
        if self.duration > 0:
            u = np.clip((t - self.start) / self.duration, 0.0, 1.0)
            w = np.asarray(self._ease(u), dtype=np.float64)
        else:
            w = (t >= self.start).astype(np.float64)
        if math.isfinite(self.hold):
            off = self.start + self.duration + self.hold
            if self.release > 0:
                v = np.clip((t - off) / self.release, 0.0, 1.0)
                w = w * (1.0 - np.asarray(self._ease(v), dtype=np.float64))
            else:
                w = np.where(t >= off, 0.0, w)
        return w

    def _target_at(self, t: np.ndarray) -> np.ndarray:
        if callable(self.target):
            out = np.asarray(self.target(t), dtype=np.float64)
            if out.shape != t.shape + (3,) or not np.all(np.isfinite(out)):
                raise QuatrigError(f"{type(self).__name__} of {self.bone!r}: target(t) must give finite (T, 3)")
            return out
        return np.broadcast_to(self.target, t.shape + (3,))


def _point(x, what: str):
    if callable(x):
        return x
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise QuatrigError(f"{what}: expected a world position [x, y, z] (or a function of time), got {x!r}")
    return a


class Reach(_Eased):
    """Reach for a world position with ``bone`` (a hand, a foot), by two-bone IK or a FABRIK chain.

    Parameters
    ----------
    bone : str
        The effector.
    target : (3,) array_like or callable
        World position, or a function of times (T,) → (T, 3) (a moving target).
    start, duration : float
        Seconds; the weight eases in from 0 at ``start`` to 1 at ``start + duration``.
    easing : str
        As for moves (``quatrig.anim.EASINGS``).
    hold, release : float, optional
        Hold the reach for ``hold`` seconds (default forever), then let go over ``release`` seconds.
    root : str, optional
        Solve the chain from this joint with FABRIK (default: two-bone IK on the bone's parent and
        grandparent).
    pole : (3,) array_like, optional
        World position the middle joint bends toward (two-bone).
    limits : Limits, False or None
        None: the skeleton's own limits; False: none.

    Examples
    --------
    >>> from quatrig.anim import Timeline
    >>> from quatrig.figures import humanoid
    >>> tl = Timeline(humanoid(), duration=1.0).constrain(Reach("LeftHand", [0.5, 1.5, 0.3], 0.0, 1.0))
    >>> clip = tl.to_clip(10)
    >>> clip.world_positions()[-1, clip.skeleton.index("LeftHand")].round(3).tolist()
    [0.5, 1.5, 0.3]
    """

    def __init__(self, bone: str, target, start: float = 0.0, duration: float = 1.0, *, easing="smoothstep",
                 hold=None, release: float = 0.0, root=None, pole=None, limits=None) -> None:  # fmt: skip
        self.bone = str(bone)
        self.target = _point(target, f"reach of {bone!r}")
        self.root = root
        self.pole = None if pole is None else _point(pole, f"pole of {bone!r}")
        self.limits = limits
        self._init_time(start, duration, easing, hold, release)

    def apply(self, skeleton, times, rotations, translations) -> np.ndarray:
        """Rotations (T, J, 4) with the reach solved at every time where its weight is > 0."""
        from .solve import solve
        from .two_bone import two_bone

        t = np.asarray(times, dtype=np.float64).reshape(-1)
        w = self.weight(t)
        act = np.flatnonzero(w > 0)
        if not len(act):
            return rotations
        rot = np.array(rotations, copy=True)
        e = skeleton.index(self.bone)
        tr = translations[act]
        p0 = skeleton.world_positions(rot[act], tr)[:, e]
        goal = p0 + w[act, None] * (self._target_at(t[act]) - p0)
        if self.root is None:
            pole = None if self.pole is None else (self.pole(t[act]) if callable(self.pole) else self.pole)
            rot[act] = two_bone(skeleton, rot[act], e, goal, pole, translations=tr, limits=self.limits)
        else:
            res = solve(skeleton, rot[act], {self.bone: goal}, root=self.root, translations=tr, limits=self.limits)
            rot[act] = res.rotations
        return rot


class LookAt(_Eased):
    """Turn ``bone`` (the head) so that its forward axis points at a world position, within its limit.

    ``axis`` is the forward direction in the bone's rest frame (default: the figure's forward, +Z for
    the built-in humanoid).  The turn is the shortest arc, weighted (slerp) by the eased weight, then
    clamped by the bone's limit.

    Examples
    --------
    >>> from quatrig.anim import Timeline
    >>> from quatrig.figures import humanoid
    >>> tl = Timeline(humanoid(), duration=1.0).constrain(LookAt("Head", [0.4, 1.6, 1.0], 0.0, 1.0))
    >>> len(tl.to_clip(10))
    11
    """

    def __init__(self, bone: str, target, start: float = 0.0, duration: float = 1.0, *, easing="smoothstep",
                 hold=None, release: float = 0.0, axis=None, limits=None) -> None:  # fmt: skip
        self.bone = str(bone)
        self.target = _point(target, f"look_at of {bone!r}")
        self.axis = None if axis is None else m.unit(np.asarray(axis, dtype=np.float64))
        self.limits = limits
        self._init_time(start, duration, easing, hold, release)

    def apply(self, skeleton, times, rotations, translations) -> np.ndarray:
        from ._pose import resolve_limits
        from .human import _frame, limb_roles

        t = np.asarray(times, dtype=np.float64).reshape(-1)
        w = self.weight(t)
        act = np.flatnonzero(w > 0)
        if not len(act):
            return rotations
        j = skeleton.index(self.bone)
        axis = self.axis
        if axis is None:
            fwd = _frame(skeleton, limb_roles(skeleton))[2]
            rest_world = skeleton.fk(None).rotations[j]
            axis = m.rot(m.qconj(rest_world), fwd)
        rot = np.array(rotations, copy=True)
        wr, wp = skeleton.fk(rot[act], translations[act])
        wj = wr[:, j]
        q = m.between(m.rot(wj, np.broadcast_to(axis, wj.shape[:-1] + (3,))), self._target_at(t[act]) - wp[:, j])
        q = m.slerp(np.broadcast_to(m.IDENTITY, q.shape), q, w[act])
        p = int(skeleton.parents[j])
        pw = wr[:, p] if p >= 0 else np.broadcast_to(m.IDENTITY, wj.shape)
        local = m.qnormalize(m.qmul(m.qconj(pw), m.qmul(q, wj)))
        lim = resolve_limits(skeleton, self.limits)
        if lim is not None and lim.kind[j] != 0:
            local = lim.clamp_joints(local[:, None, :], np.array([j]))[:, 0]
        rot[act, j] = local
        return rot


# ----------------------------------------------------------------------------- the file schema
_REACH_KEYS = {"bone", "reach", "start", "duration", "easing", "hold", "release", "root", "pole", "limits"}
_LOOK_KEYS = {"bone", "look_at", "start", "duration", "easing", "hold", "release", "axis", "limits"}


def _from_move(d: dict, keys: tuple, sk, degrees: bool, kind: str):
    from ..anim.timeline import TimelineSpecError, _number, _vector

    if "bone" not in d:
        raise TimelineSpecError("missing key 'bone'", keys)
    bone = d["bone"]
    if not isinstance(bone, str) or bone not in sk.names:
        raise TimelineSpecError(f"expected a bone of the skeleton, found {bone!r}", keys + ("bone",))
    target = _vector(d, kind, 3, keys)
    start = _number(d, "start", keys, default=0.0)
    dur = _number(d, "duration", keys, minimum=0.0)
    hold = _number(d, "hold", keys, minimum=0.0) if "hold" in d else None
    release = _number(d, "release", keys, default=0.0, minimum=0.0)
    lim = d.get("limits", True)
    if not isinstance(lim, bool):
        raise TimelineSpecError(f"expected true or false, found {lim!r}", keys + ("limits",))
    opts = {"easing": d.get("easing", "smoothstep"), "hold": hold, "release": release,
            "limits": None if lim else False}  # fmt: skip
    try:
        if kind == "reach":
            root = d.get("root")
            if root is not None and (not isinstance(root, str) or root not in sk.names):
                raise TimelineSpecError(f"expected a bone of the skeleton, found {root!r}", keys + ("root",))
            pole = _vector(d, "pole", 3, keys) if "pole" in d else None
            return Reach(bone, target, start, dur, root=root, pole=pole, **opts)
        axis = _vector(d, "axis", 3, keys) if "axis" in d else None
        if axis is not None and not any(axis):
            raise TimelineSpecError("expected a non-zero axis", keys + ("axis",))
        return LookAt(bone, target, start, dur, axis=axis, **opts)
    except TimelineSpecError:
        raise
    except QuatrigError as e:
        raise TimelineSpecError(str(e), keys) from None


def limits_from_spec(d, keys: tuple, sk, degrees: bool = True):
    """The skeleton with the limits of a ``[limits]`` table: ``preset = "human" | "none"`` (default: keep
    the skeleton's own) and ``Joint = {hinge = [x, y, z], range = [lo, hi]}`` /
    ``{cone = half_angle or [a, b], twist = [lo, hi], axis, ref, center}`` / ``{fixed = true}`` entries
    (degrees unless ``degrees = false``)."""
    from ..anim.timeline import TimelineSpecError
    from .human import human_limits
    from .limits import Limits, limit_from_dict

    if not isinstance(d, dict):
        raise TimelineSpecError("expected a table of joint limits", keys)
    preset = d.get("preset")
    if preset is None:
        base = dict(sk.limits.specs) if sk.limits is not None else {}
    elif preset == "human":
        base = dict(human_limits(sk).specs)
    elif preset == "none":
        base = {}
    else:
        raise TimelineSpecError(f"expected preset = 'human' or 'none', found {preset!r}", keys + ("preset",))
    for name, spec in d.items():
        if name == "preset":
            continue
        if name not in sk.names:
            raise TimelineSpecError(f"expected a joint of the skeleton, found {name!r}", keys + (name,))
        if not isinstance(spec, dict):
            raise TimelineSpecError("expected a table such as {hinge = [1, 0, 0], range = [0, 150]}", keys + (name,))
        spec = dict(spec)
        spec.setdefault("degrees", degrees)
        try:
            base[name] = limit_from_dict(spec, f"limit of {name!r}")
        except QuatrigError as e:
            raise TimelineSpecError(str(e).replace(f"limit of {name!r}: ", ""), keys + (name,)) from None
    return sk.replace(limits=Limits(sk, base) if base else None)


def _register() -> None:
    from ..anim import timeline as tl

    tl.MOVE_KINDS.setdefault("reach", (_REACH_KEYS, lambda d, k, s, deg: _from_move(d, k, s, deg, "reach")))
    tl.MOVE_KINDS.setdefault("look_at", (_LOOK_KEYS, lambda d, k, s, deg: _from_move(d, k, s, deg, "look_at")))
    tl.SECTIONS.setdefault("limits", limits_from_spec)


_register()
