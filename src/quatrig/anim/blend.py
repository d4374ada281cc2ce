"""Blending and layers: pose blends, weighted sums, joint masks, crossfades, additive layers.

Quaternion order of additive layers (stated once, used everywhere here):

- the difference of a pose from a reference is per joint **delta = ref⁻¹ · pose**
  (so pose = ref · delta; delta acts in the joint's own, reference-rotated frame);
- applying it to a base with weight w gives **base · delta^w**, delta^w = slerp(1, delta, w);
  translations add: base + w (pose - ref).

Every produced rotation track is made sign-continuous (:func:`quatrig.quat.unroll`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import QuatrigError
from ..quat.interp import unroll
from ..skeleton import Pose, Skeleton
from .clip import Clip, FrameClip
from .easing import get_easing
from .interpolants import _qmul, _slerp_unit

__all__ = ["blend", "blend_many", "joint_mask", "upper_body_mask", "crossfade", "difference", "add_layer",
           "additive_clip", "layer"]  # fmt: skip

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _pose(p) -> Pose:
    if isinstance(p, Pose):
        return Pose(np.asarray(p.rotations, dtype=np.float64), np.asarray(p.translations, dtype=np.float64))
    if isinstance(p, tuple) and len(p) == 2:
        return Pose(np.asarray(p[0], dtype=np.float64), np.asarray(p[1], dtype=np.float64))
    raise QuatrigError(f"expected a Pose (rotations, translations), got {type(p).__name__}")


def _weights(weight, shape_j: tuple) -> np.ndarray:
    """Weight broadcast to the pose's (..., J)."""
    w = np.asarray(weight, dtype=np.float64)
    if not np.all(np.isfinite(w)):
        raise QuatrigError("blend weights must be finite")
    try:
        return np.broadcast_to(w, shape_j)
    except ValueError:
        raise QuatrigError(f"weight of shape {w.shape} does not broadcast to the poses' {shape_j}") from None


def blend(pose_a, pose_b, weight, mask=None) -> Pose:
    """Per joint slerp of rotations and lerp of translations from ``pose_a`` (0) to ``pose_b`` (1).

    Parameters
    ----------
    pose_a, pose_b : Pose, rotations (..., J, 4), translations (..., J, 3)
    weight : float or array broadcasting to (..., J)
    mask : (J,) array_like, optional
        Per-joint factor on the weight (see :func:`joint_mask`).

    Returns
    -------
    Pose
        Weight 0 gives ``pose_a`` and weight 1 ``pose_b`` exactly.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> rest = humanoid().rest_pose()
    >>> z = rest.rotations.copy(); z[:, :] = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    >>> blend(rest, Pose(z, rest.translations), 0.5).rotations[0].round(6)
    array([0.92388 , 0.      , 0.      , 0.382683])
    """
    a, b = _pose(pose_a), _pose(pose_b)
    if a.rotations.shape != b.rotations.shape or a.translations.shape != b.translations.shape:
        raise QuatrigError(f"poses differ in shape: {a.rotations.shape} and {b.rotations.shape}")
    w = _weights(weight, a.rotations.shape[:-1])
    if mask is not None:
        w = w * np.asarray(mask, dtype=np.float64)
    r = _slerp_unit(a.rotations, b.rotations, w)
    r = np.where((w == 0)[..., None], a.rotations, np.where((w == 1)[..., None], b.rotations, r))
    t = a.translations + (b.translations - a.translations) * w[..., None]
    t = np.where((w == 1)[..., None], b.translations, t)
    return Pose(r, t)


def blend_many(poses: Sequence, weights) -> Pose:
    """Normalized weighted sum of N poses, hemisphere-consistent.

    Each joint's quaternions are flipped into the hemisphere of the first pose's,
    summed with the weights and normalized (a good approximation of the weighted
    mean rotation for nearby rotations; exact for N = 1 and for equal rotations).

    Parameters
    ----------
    poses : sequence of N Pose, each rotations (..., J, 4), translations (..., J, 3)
    weights : (N,) or (N, J) array_like, ≥ 0, not all zero per joint (normalized here)

    Returns
    -------
    Pose
    """
    ps = [_pose(p) for p in poses]
    if not ps:
        raise QuatrigError("blend_many needs at least one pose")
    rot = np.stack([p.rotations for p in ps])
    tr = np.stack([p.translations for p in ps])
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim == 1:
        w = w.reshape((len(ps),) + (1,) * (rot.ndim - 2))
    if w.shape[0] != len(ps) or not np.all(np.isfinite(w)) or np.any(w < 0):
        raise QuatrigError(f"expected {len(ps)} finite weights ≥ 0 (or (N, J)), got shape {w.shape}")
    w = np.broadcast_to(w, rot.shape[:-1])
    total = w.sum(axis=0)
    if np.any(total == 0):
        raise QuatrigError("blend weights of some joint sum to zero")
    w = w / total
    ref = rot[0]
    sign = np.where(np.sum(rot * ref, axis=-1) < 0, -1.0, 1.0)
    q = np.sum(rot * (sign * w)[..., None], axis=0)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(n > 1e-12, q / np.where(n > 1e-12, n, 1.0), ref)
    t = np.sum(tr * w[..., None], axis=0)
    return Pose(q, t)


def joint_mask(skeleton: Skeleton, include: Sequence = (), exclude: Sequence = (), weight: float = 1.0) -> np.ndarray:
    """(J,) weights: ``weight`` on the subtrees of ``include`` joints, 0 on the subtrees of ``exclude``.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> m = joint_mask(sk, ["LeftShoulder"])
    >>> int(m.sum()), float(m[sk.index("LeftHand")]), float(m[sk.index("Hips")])
    (7, 1.0, 0.0)
    """
    m = np.zeros(len(skeleton))
    for j in include:
        m[skeleton.subtree(j)] = weight
    for j in exclude:
        m[skeleton.subtree(j)] = 0.0
    return m


def upper_body_mask(skeleton: Skeleton, joint: str = "Spine") -> np.ndarray:
    """(J,) 1 on ``joint``'s subtree (the upper body of the humanoid), 0 elsewhere."""
    return joint_mask(skeleton, [joint])


def _check_same(a: Clip, b: Clip) -> None:
    if a.skeleton.names != b.skeleton.names or not np.array_equal(a.skeleton.parents, b.skeleton.parents):
        raise QuatrigError(f"clips {a.name!r} and {b.name!r} have different skeletons")


def crossfade(clip_a: Clip, clip_b: Clip, duration: float, fps: float | None = None, easing="smoothstep",
              mask=None) -> FrameClip:  # fmt: skip
    """``clip_a``, then ``clip_b``, overlapping by ``duration`` seconds with a blend from a to b.

    B's start is placed ``duration`` before A's end; over the overlap the weight goes
    0 → 1 by ``easing``: pose(t) = blend(A(t), B(t - fade_start), ease((t - fade_start)/duration)),
    fade_start = A.duration - duration.  Length: A.duration + B.duration - duration.

    Parameters
    ----------
    clip_a, clip_b : Clip
        Same skeleton.
    duration : float
        Seconds of overlap, in [0, min(A.duration, B.duration)] (0 = a cut).
    fps : float, optional
        Frame rate (default A's, else 30); the last frame is B's pose at its end.
    easing : str or callable
        Weight curve over the overlap (:data:`quatrig.anim.easing.EASINGS`).
    mask : (J,) array_like, optional
        Per-joint factor on the weight (joints with 0 stay on A).

    Returns
    -------
    FrameClip
        rotations (F, J, 4), translations (F, J, 3), starting at A's start, sign-continuous.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> a = FrameClip(sk, np.tile(sk.rest_rotations, (31, 1, 1)), fps=30)
    >>> b = FrameClip(sk, np.tile(sk.rest_rotations, (31, 1, 1)), np.zeros((31, 31, 3)), fps=30)
    >>> x = crossfade(a, b, 0.5, easing="linear")
    >>> round(x.duration, 6), x.sample([[0.5, 0.75, 1.0]]).translations[..., 0, 1].round(3)  # hips height fades
    (1.5, array([[0.95 , 0.475, 0.   ]]))
    """
    _check_same(clip_a, clip_b)
    duration = float(duration)
    if not np.isfinite(duration) or duration < 0 or duration > min(clip_a.duration, clip_b.duration):
        longest = min(clip_a.duration, clip_b.duration)
        raise QuatrigError(f"crossfade duration must be in [0, {longest}], got {duration}")
    fps = float(fps or getattr(clip_a, "fps", None) or 30.0)
    total = clip_a.duration + clip_b.duration - duration
    n = int(np.ceil(total * fps - 1e-9)) + 1
    t = np.minimum(np.arange(n) / fps, total)  # the last frame is B's last pose
    fade_start = clip_a.duration - duration
    pa = clip_a.sample(clip_a.start + t)
    pb = clip_b.sample(clip_b.start + (t - fade_start))
    if duration > 0:
        w = get_easing(easing)(np.clip((t - fade_start) / duration, 0.0, 1.0))
    else:
        w = (t >= fade_start).astype(np.float64)
    out = blend(pa, pb, w[:, None], mask=mask)
    return FrameClip(clip_a.skeleton, unroll(out.rotations), out.translations, fps=fps, start=clip_a.start,
                     name=f"{clip_a.name}→{clip_b.name}", meshes=clip_a.meshes)  # fmt: skip


def difference(pose, reference) -> Pose:
    """Additive delta of ``pose`` from ``reference``: rotations ref⁻¹ · pose, translations pose - ref."""
    p, r = _pose(pose), _pose(reference)
    return Pose(_qmul(r.rotations * _CONJ, p.rotations), p.translations - r.translations)


def add_layer(base, delta, weight=1.0, mask=None) -> Pose:
    """Apply an additive ``delta`` (from :func:`difference`) to ``base``: base · delta^w, base + w·Δt.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> rest = humanoid().rest_pose()
    >>> d = difference(rest, rest)
    >>> bool(np.allclose(add_layer(rest, d, 0.7).rotations, rest.rotations))
    True
    """
    b, d = _pose(base), _pose(delta)
    w = _weights(weight, np.broadcast_shapes(b.rotations.shape[:-1], d.rotations.shape[:-1]))
    if mask is not None:
        w = w * np.asarray(mask, dtype=np.float64)
    ident = np.zeros(d.rotations.shape)
    ident[..., 0] = 1.0
    dw = _slerp_unit(ident, d.rotations, w)
    dw = np.where((w == 1)[..., None], d.rotations, dw)
    return Pose(_qmul(b.rotations, dw), b.translations + w[..., None] * d.translations)


def additive_clip(clip: Clip, reference=None) -> FrameClip:
    """A clip of deltas ref⁻¹ · pose at the clip's frames; ``reference`` a Pose (default: the first frame)."""
    fr = clip.to_frames() if not isinstance(clip, FrameClip) else clip
    ref = Pose(fr.rotations[0], fr.translations[0]) if reference is None else _pose(reference)
    d = difference(Pose(fr.rotations, fr.translations), ref)
    return FrameClip(fr.skeleton, unroll(d.rotations), d.translations, fps=fr.fps, start=fr.start,
                     name=f"{fr.name} (additive)", metadata={"additive": True})  # fmt: skip


def layer(base: Clip, additive: Clip, weight: float = 1.0, mask=None, loop: bool = True,
          fps: float | None = None) -> FrameClip:  # fmt: skip
    """``base`` with an additive clip (of deltas, :func:`additive_clip`) layered on with ``weight``.

    The additive clip is sampled at the base's times (from its own start; wrapping
    with ``loop``, only past its end so its last frame is kept).  Per joint:
    rotation base · delta^w, translation base + w·Δt (see the module notes on order).

    Parameters
    ----------
    base : Clip
    additive : Clip
        Of deltas (ref⁻¹ · pose, pose - ref), same skeleton.
    weight : float or (J,) array_like
        0 = the base, 1 = the full delta.
    mask : (J,) array_like, optional
        Per-joint factor on the weight.
    loop : bool
        Wrap the additive clip when it is shorter than the base.
    fps : float, optional
        Frame rate (default: the base's frames).

    Returns
    -------
    FrameClip
        The base's frames with the layer: rotations (F, J, 4), translations (F, J, 3).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> base = FrameClip(sk, np.tile(sk.rest_rotations, (4, 1, 1)), fps=30)
    >>> a = np.linspace(0, 0.4, 4)[:, None] + np.zeros(31)  # a turn about z growing to 0.4 rad, every joint
    >>> nod = FrameClip(sk, np.stack(np.broadcast_arrays(np.cos(a / 2), 0 * a, 0 * a, np.sin(a / 2)), -1), fps=30)
    >>> out = layer(base, additive_clip(nod), weight=0.5)
    >>> out.rotations[:, 0, 3].round(4)  # half the nod's angle: sin(θ/4)
    array([0.    , 0.0333, 0.0666, 0.0998])
    """
    _check_same(base, additive)
    fr = base.to_frames(fps) if (fps or not isinstance(base, FrameClip)) else base
    t = fr.frame_times - fr.start
    tt = additive.start + t
    if loop and additive.duration > 0:  # wrap only past the end, so the last frame is kept
        tt = np.where(tt > additive.end, additive.start + np.mod(t, additive.duration), tt)
    d = additive.sample(tt)
    out = add_layer(Pose(fr.rotations, fr.translations), d, weight, mask)
    return FrameClip(fr.skeleton, unroll(out.rotations), out.translations, fps=fr.fps, start=fr.start,
                     name=fr.name, metadata=dict(fr.metadata), meshes=fr.meshes)  # fmt: skip
