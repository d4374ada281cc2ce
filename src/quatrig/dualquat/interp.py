"""Interpolating and blending rigid transforms as dual quaternions: ScLERP and DLB.

ScLERP (screw linear interpolation) moves along the screw from one transform to
the other at constant speed; DLB (dual-quaternion linear blending, Kavan et al.
2008) is the normalized weighted sum, the fast approximation skinning uses.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatError
from ..quat._validate import as_array
from . import _kernels
from .algebra import _qconj, _qmul, mul, normalize

__all__ = ["power", "sclerp", "blend", "PIVOT"]

#: How :func:`blend` resolves antipodality (q̂ and −q̂ are the same transform): every influence is
#: flipped into the hemisphere of the largest-weight one (the first of equal largest weights).
PIVOT = "largest-weight"

_SMALL = 1e-9  # below this |sin(θ/2)| a screw is treated as a pure translation (error O(this))


def power(dq, t) -> np.ndarray:
    """q̂^t for unit dual quaternions: the screw motion scaled by t (angle t θ, slide t s, same axis).

    Parameters
    ----------
    dq : (..., 8) array_like
        Normalized first; the real part's sign picks the short way (w ≥ 0).
    t : float or (...) array_like
        Exponent; broadcasts against ``dq``'s leading axes.

    Returns
    -------
    (..., 8) ndarray, unit

    Examples
    --------
    >>> from quatrig.dualquat import from_rotation_translation, to_rotation_translation
    >>> q, t = to_rotation_translation(power(from_rotation_translation([0, 0, 0, 1], [0, 0, 2]), 0.5))
    >>> q.round(12), t.round(12)   # half of 180° about z while sliding 2 along z
    (array([0.70710678, 0.        , 0.        , 0.70710678]), array([0., 0., 1.]))
    """
    dq = normalize(dq)
    t = np.asarray(t, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise QuatError("t contains NaN or infinity")
    dq = np.where(dq[..., :1] < 0, -dq, dq)
    lead = np.broadcast_shapes(dq.shape[:-1], t.shape)
    dq, t = np.broadcast_to(dq, lead + (8,)), np.broadcast_to(t, lead)
    r, d = dq[..., :4], dq[..., 4:]
    w, v = r[..., 0], r[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    screw = s > _SMALL
    s_safe = np.where(screw, s, 1.0)
    half = np.arctan2(s, w)  # θ/2
    axis = v / s_safe[..., None]
    pitch = -2.0 * d[..., 0] / s_safe  # slide along the axis
    moment = (d[..., 1:] - axis * (0.5 * pitch * w)[..., None]) / s_safe[..., None]
    h2 = t * half
    p2 = t * pitch
    c, sn = np.cos(h2), np.sin(h2)
    r_out = np.concatenate([c[..., None], sn[..., None] * axis], axis=-1)
    d_out = np.concatenate([(-0.5 * p2 * sn)[..., None], (0.5 * p2 * c)[..., None] * axis + sn[..., None] * moment],
                           axis=-1)  # fmt: skip
    # (near-)pure translation: r^t by the angle formula, d = ½ (t · trans) r^t
    trans = 2.0 * _qmul(d, _qconj(r))[..., 1:]
    tt = np.concatenate([np.zeros(t.shape + (1,)), t[..., None] * trans], axis=-1)
    r_small = np.concatenate([np.cos(h2)[..., None], np.sin(h2)[..., None] * axis], axis=-1)
    r_small = np.where(screw[..., None], r_small, np.array([1.0, 0.0, 0.0, 0.0]))
    d_small = 0.5 * _qmul(tt, r_small)
    out = np.where(screw[..., None], np.concatenate([r_out, d_out], axis=-1),
                   np.concatenate([r_small, d_small], axis=-1))  # fmt: skip
    return out


def sclerp(a, b, t) -> np.ndarray:
    """Screw linear interpolation a (a⁻¹ b)^t: constant-speed rigid motion from a (t = 0) to b (t = 1).

    Takes the short way: b is negated when a_r · b_r < 0 (q̂ and −q̂ are the same transform).

    Parameters
    ----------
    a, b : (..., 8) array_like
        Rigid transforms (normalized first).
    t : float or (...) array_like
        Interpolation parameter; broadcasts with the leading axes of ``a`` and ``b``.

    Returns
    -------
    (..., 8) ndarray, unit

    Examples
    --------
    >>> from quatrig.dualquat import from_translation, from_rotation_translation, transform_points
    >>> sclerp(from_translation([0, 0, 0]), from_translation([2, 0, 0]), 0.25)[5:].round(12)
    array([0.25, 0.  , 0.  ])
    >>> a = from_rotation_translation([1, 0, 0, 0], [1, 0, 0])
    >>> b = from_rotation_translation([0, 0, 0, 1], [-1, 0, 0])   # half a turn about z
    >>> transform_points(sclerp(a, b, 0.5), [0, 0, 0]).round(12)  # a screw about the z axis: the arc
    array([0., 1., 0.])
    >>> sclerp(a, b, [0.0, 0.5, 1.0]).shape
    (3, 8)
    """
    a = normalize(a)
    b = normalize(b)
    sign = np.where(np.einsum("...i,...i->...", a[..., :4], b[..., :4]) < 0, -1.0, 1.0)[..., None]
    rel = mul(a * np.array([1.0, -1, -1, -1, 1, -1, -1, -1]), b * sign)
    return normalize(mul(a, power(rel, t)))


def blend(dq, weights, pivot=None) -> np.ndarray:
    """Dual-quaternion linear blending: normalize(Σ sᵢ wᵢ q̂ᵢ), sᵢ = ±1 aligning q̂ᵢ with the pivot.

    Antipodality: q̂ and −q̂ are the same transform, but summing both cancels.  Each influence
    is flipped into the hemisphere of the pivot's real part (sᵢ = sign(r_pivot · rᵢ), +1 on 0);
    the pivot is the largest-weight influence (:data:`PIVOT`), as Kavan et al. 2008 suggest and
    Blender's "Preserve Volume" does.

    Parameters
    ----------
    dq : (..., N, 8) array_like
        N transforms per blend (each should be unit).
    weights : (..., N) array_like
        Non-negative weights (they need not sum to 1: the result is normalized).
    pivot : (...) int array_like, optional
        Index of the influence to align to (default: the largest weight's).

    Returns
    -------
    (..., 8) ndarray, unit

    Raises
    ------
    QuatError
        When the blended real part is zero (e.g. all weights zero).

    Examples
    --------
    >>> from quatrig.dualquat import from_rotation_translation, to_rotation_translation
    >>> c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    >>> two = from_rotation_translation([[1, 0, 0, 0], [c, 0, 0, s]], [0, 0, 0])
    >>> q, _ = to_rotation_translation(blend(two, [0.5, 0.5]))
    >>> q.round(6)   # 45° about z
    array([0.92388 , 0.      , 0.      , 0.382683])
    >>> q, _ = to_rotation_translation(blend(two * [[1], [-1]], [0.5, 0.5]))  # −q̂: same answer
    >>> q.round(6)
    array([0.92388 , 0.      , 0.      , 0.382683])
    >>> blend(np.stack([two] * 3), np.ones((3, 2))).shape
    (3, 8)
    """
    dq = as_array(dq, 8, "dq")
    if dq.ndim < 2:
        raise QuatError(f"expected dq of shape (..., N, 8), got {dq.shape}")
    w = as_array(weights, dq.shape[-2], "weights") if np.ndim(weights) else None
    if w is None:
        raise QuatError(f"expected weights of shape (..., {dq.shape[-2]}), got a scalar")
    lead = np.broadcast_shapes(dq.shape[:-2], w.shape[:-1])
    dq, w = np.broadcast_to(dq, lead + dq.shape[-2:]), np.broadcast_to(w, lead + w.shape[-1:])
    if pivot is None:
        pivot = np.argmax(w, axis=-1)
    pivot = np.asarray(pivot, dtype=np.int64)
    if np.any((pivot < 0) | (pivot >= dq.shape[-2])):
        raise QuatError(f"pivot must lie in 0..{dq.shape[-2] - 1}")
    pivot = np.broadcast_to(pivot, dq.shape[:-2])
    out = _kernels.blend(dq, w, pivot)
    n2 = np.einsum("...i,...i->...", out[..., :4], out[..., :4])
    if np.any(~(n2 > 0)):
        raise QuatError("the blended dual quaternion has a zero real part (all weights zero?)")
    return normalize(out)
