"""Mirroring a clip left ⇄ right: reflect the motion across a plane and swap the twin joints by name.

With the reflection M = I − 2nnᵀ (plane through the origin, unit normal n), every joint j takes the
reflected motion of its twin j' (``LeftArm`` ↔ ``RightArm``; a central joint is its own twin)::

    Δⱼ(t) = Wⱼ(t) · W₀ⱼ⁻¹                 world rotation change from the rest pose
    Δ'ⱼ = M Δⱼ' M   ⇔   q ↦ (w, 2(v·n)n − v) for q = (w, v)
    W'ⱼ = Δ'ⱼ · W₀ⱼ,    p'ⱼ = M pⱼ'           world rotation and position of the mirrored joint

then back to local rotations and translations.  Working on rest deltas makes the result independent of
each bone's local axes (glTF rigs whose left and right axes are not mirror images), and on a symmetric
skeleton mirrored world positions are exactly the reflected ones; mirroring twice gives the original.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from ..quat import conj, mul
from .slots import NotHumanoid, auto_slots, body_frame, mirror_name

__all__ = ["mirror", "twins", "reflect_rotations"]


def twins(skeleton) -> np.ndarray:
    """(J,) index of each joint's twin on the other side (itself for central joints and joints without one)."""
    names = skeleton.names
    out = np.arange(len(names))
    for j, n in enumerate(names):
        m = mirror_name(n, names)
        if m is not None:
            out[j] = skeleton.index(m)
    bad = [names[j] for j in range(len(names)) if out[out[j]] != j]
    if bad:
        raise QuatrigError(f"mirror: left/right twins of {bad[:3]} are not one-to-one; rename the joints")
    return out


def reflect_rotations(q, normal) -> np.ndarray:
    """Rotations reflected across the plane of unit normal ``normal``: M R M as (w, 2(v·n)n − v).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)
    normal : (3,) array_like, unit

    Examples
    --------
    >>> reflect_rotations([0.6, 0.8, 0, 0], [1, 0, 0]).tolist()   # a turn about X stays one
    [0.6, 0.8, 0.0, 0.0]
    >>> reflect_rotations([[0.6, 0, 0.8, 0]], [1, 0, 0]).tolist()  # about Y: turns the other way
    [[0.6, 0.0, -0.8, 0.0]]
    """
    q = np.asarray(q, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    v = q[..., 1:]
    out = np.empty_like(q)
    out[..., 0] = q[..., 0]
    out[..., 1:] = 2.0 * (v @ n)[..., None] * n - v
    return out


def _plane_normal(skeleton, plane, positions=None) -> np.ndarray:
    if isinstance(plane, str):
        axes = {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}
        if plane.lower() in axes:
            return np.array(axes[plane.lower()])
        if plane == "auto":
            try:  # the figure's left in its first frame (rest poses may be degenerate), kept horizontal
                slots = auto_slots(skeleton)
            except NotHumanoid:
                return np.array([1.0, 0.0, 0.0])
            left = body_frame(skeleton, slots.slots, positions)[0] * [1.0, 0.0, 1.0]
            if np.linalg.norm(left) < 1e-9:
                return np.array([1.0, 0.0, 0.0])
            left = left / np.linalg.norm(left)
            k = int(np.argmax(np.abs(left)))
            if abs(left[k]) > np.cos(np.radians(10)):  # snap to the axis it nearly is
                n = np.zeros(3)
                n[k] = 1.0
                return n
            return left / np.linalg.norm(left)
        raise QuatrigError(f"plane must be 'x', 'y', 'z', 'auto' or a normal vector, got {plane!r}")
    n = np.asarray(plane, dtype=np.float64)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
        raise QuatrigError(f"plane normal must be 3 finite numbers, not all zero, got {plane!r}")
    return n / np.linalg.norm(n)


def mirror(clip, plane="x", *, name: str | None = None):
    """The clip mirrored left ⇄ right (see the module docstring).

    Parameters
    ----------
    clip : Clip
    plane : 'x', 'z', 'auto' or (3,) normal
        The mirror plane, through the origin: 'x' is the YZ plane (x ↦ −x, the figure's left for the
        humanoid and most BVH/glTF characters); 'auto' takes the figure's left axis in its rest pose
        in the first frame, made horizontal (snapped to X or Z within 10°).
    name : str, optional
        Name of the result (default: the clip's, with ``_mirror``).

    Returns
    -------
    FrameClip
        At the clip's frames; ``metadata['mirror']`` has the plane normal and the twin pairs.

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> clip = demos.wave(10)
    >>> back = mirror(mirror(clip))
    >>> bool(np.allclose(back.world_positions(), clip.world_positions(), atol=1e-12))
    True
    """
    from ..anim.clip import FrameClip

    sk = clip.skeleton
    if not isinstance(clip, FrameClip):
        clip = clip.to_frames()
    tw = twins(sk)
    world = sk.fk(clip.rotations, clip.translations)
    n = _plane_normal(sk, plane, world.positions[0])
    rest = sk.fk()
    w0 = rest.rotations
    delta = mul(world.rotations, conj(w0))  # (F, J, 4)
    delta_m = reflect_rotations(delta[:, tw], n)
    wr = mul(delta_m, w0)
    pos = world.positions[:, tw]
    pos = pos - 2.0 * (pos @ n)[..., None] * n
    local = sk.inverse_fk(wr, pos)
    meta = dict(clip.metadata)
    meta["mirror"] = {"normal": n.tolist(), "pairs": {sk.names[j]: sk.names[tw[j]] for j in range(len(sk))
                                                      if tw[j] > j}}  # fmt: skip
    return FrameClip(sk, local.rotations, local.translations, fps=clip.fps, start=clip.start,
                     name=name or (f"{clip.name}_mirror" if clip.name else "mirror"), metadata=meta,
                     interpolation=clip.interpolation)  # fmt: skip
