"""Dual-quaternion algebra on arrays of shape (..., 8): real part (w, x, y, z), then dual part.

A rigid transform x ↦ R x + t is the unit dual quaternion q̂ = r + ε d with r the
rotation's unit quaternion and d = ½ t r (t as a pure quaternion (0, t)).  Every
function broadcasts over leading axes; ``mul(a, b)`` applies ``b`` first, like
:func:`quatrig.quat.mul`.
"""

from __future__ import annotations

import numpy as np

from .. import quat
from .._kernels import mul_np
from ..errors import QuatError
from ..quat._validate import as_array

__all__ = [
    "identity", "from_rotation_translation", "to_rotation_translation", "from_translation",
    "from_matrix", "to_matrix", "mul", "conj", "dual_conj", "full_conj", "inv", "norm", "normalize",
    "is_unit", "transform_points", "transform_directions", "as_dualquat",
]  # fmt: skip


def as_dualquat(dq, name: str = "dq") -> np.ndarray:
    """``dq`` as a float64 (..., 8) array, checked finite (raises QuatError naming ``name``)."""
    return as_array(dq, 8, name)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) arrays, broadcasting (numpy, no validation: ``_kernels.mul_np``)."""
    return mul_np(a, b, np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b)))


def _qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def identity(shape: int | tuple[int, ...] = ()) -> np.ndarray:
    """Identity transforms ``(1, 0, 0, 0, 0, 0, 0, 0)`` of shape ``shape + (8,)``.

    Examples
    --------
    >>> identity()
    array([1., 0., 0., 0., 0., 0., 0., 0.])
    >>> identity((2, 3)).shape
    (2, 3, 8)
    """
    if isinstance(shape, int):
        shape = (shape,)
    dq = np.zeros(tuple(shape) + (8,))
    dq[..., 0] = 1.0
    return dq


def from_rotation_translation(q, t) -> np.ndarray:
    """Unit dual quaternions of the rigid transforms x ↦ rotate(q, x) + t.

    r = q / |q|,  d = ½ (0, t) r.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero
        Rotations (normalized first).
    t : (..., 3) array_like
        Translations; broadcasts against ``q``.

    Returns
    -------
    (..., 8) ndarray
        Real part (w, x, y, z), then dual part.

    Examples
    --------
    >>> from_rotation_translation([1, 0, 0, 0], [2, 0, 0])
    array([1., 0., 0., 0., 0., 1., 0., 0.])
    >>> from_rotation_translation([[1, 0, 0, 0], [0, 0, 0, 1]], [0, 0, 4]).shape
    (2, 8)
    """
    q = quat.normalize(q)
    t = as_array(t, 3, "t")
    lead = np.broadcast_shapes(q.shape[:-1], t.shape[:-1])
    q, t = np.broadcast_to(q, lead + (4,)), np.broadcast_to(t, lead + (3,))
    t4 = np.concatenate([np.zeros(t.shape[:-1] + (1,)), t], axis=-1)
    d = 0.5 * _qmul(t4, q)
    return np.concatenate([q, d], axis=-1)


def from_translation(t) -> np.ndarray:
    """Pure translations: (1, 0, 0, 0) + ε (0, ½ t).

    Examples
    --------
    >>> from_translation([0, 2, 0])
    array([1., 0., 0., 0., 0., 0., 1., 0.])
    """
    t = as_array(t, 3, "t")
    dq = np.zeros(t.shape[:-1] + (8,))
    dq[..., 0] = 1.0
    dq[..., 5:] = 0.5 * t
    return dq


def to_rotation_translation(dq) -> tuple[np.ndarray, np.ndarray]:
    """Rotation quaternion and translation of dual quaternions (normalized first).

    t = 2 d r* (vector part), for r + ε d unit.

    Parameters
    ----------
    dq : (..., 8) array_like, non-zero real part

    Returns
    -------
    q : (..., 4) ndarray, (w, x, y, z), unit
    t : (..., 3) ndarray

    Examples
    --------
    >>> q, t = to_rotation_translation(from_rotation_translation([0, 0, 1, 0], [1, 2, 3]))
    >>> q.round(12), t.round(12)
    (array([0., 0., 1., 0.]), array([1., 2., 3.]))
    """
    dq = normalize(dq)
    r, d = dq[..., :4], dq[..., 4:]
    t = 2.0 * _qmul(d, _qconj(r))[..., 1:]
    return r, t


def from_matrix(m) -> np.ndarray:
    """Unit dual quaternions of 4×4 rigid matrices [R t; 0 1] (R is fitted to the nearest rotation).

    Parameters
    ----------
    m : (..., 4, 4) array_like
        Rigid transforms acting on column vectors; the last row must be (0, 0, 0, 1).

    Returns
    -------
    (..., 8) ndarray, real part with w ≥ 0

    Examples
    --------
    >>> m = np.eye(4); m[:3, 3] = [1, 2, 3]
    >>> from_matrix(m)
    array([1. , 0. , 0. , 0. , 0. , 0.5, 1. , 1.5])
    >>> from_matrix(np.stack([m, np.eye(4)])).shape
    (2, 8)
    """
    try:
        m = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatError(f"expected m as an array of numbers, got {type(m).__name__}") from None
    if m.ndim < 2 or m.shape[-2:] != (4, 4):
        raise QuatError(f"expected m of shape (..., 4, 4), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise QuatError("m contains NaN or infinity")
    if not np.allclose(m[..., 3, :], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise QuatError("m is not affine: its last row must be (0, 0, 0, 1)")
    return from_rotation_translation(quat.from_matrix(m[..., :3, :3]), m[..., :3, 3])


def to_matrix(dq) -> np.ndarray:
    """4×4 rigid matrices [R t; 0 1] of dual quaternions (normalized first).

    Examples
    --------
    >>> to_matrix(from_translation([1, 2, 3]))[:3, 3]
    array([1., 2., 3.])
    >>> to_matrix(identity(5)).shape
    (5, 4, 4)
    """
    q, t = to_rotation_translation(dq)
    out = np.zeros(q.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat.to_matrix(q)
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def mul(a, b) -> np.ndarray:
    """Dual-quaternion product a b (applies ``b`` first): (a_r b_r, a_r b_d + a_d b_r).

    Parameters
    ----------
    a, b : (..., 8) array_like
        Leading axes broadcast.

    Returns
    -------
    (..., 8) ndarray

    Examples
    --------
    >>> a = from_translation([1, 0, 0])
    >>> b = from_rotation_translation([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], [0, 0, 0])
    >>> transform_points(mul(a, b), [1, 0, 0]).round(12)  # rotate 90° about z, then move +x
    array([1., 1., 0.])
    >>> mul(identity(3), a).shape
    (3, 8)
    """
    from . import _kernels

    return _kernels.mul(as_dualquat(a, "a"), as_dualquat(b, "b"))


def conj(dq) -> np.ndarray:
    """Quaternion conjugate (r*, d*): the inverse of a unit dual quaternion.

    Examples
    --------
    >>> conj([1, 2, 3, 4, 5, 6, 7, 8])
    array([ 1., -2., -3., -4.,  5., -6., -7., -8.])
    """
    return as_dualquat(dq) * np.array([1.0, -1, -1, -1, 1, -1, -1, -1])


def dual_conj(dq) -> np.ndarray:
    """Dual-number conjugate (r, −d).

    Examples
    --------
    >>> dual_conj([1, 2, 3, 4, 5, 6, 7, 8])
    array([ 1.,  2.,  3.,  4., -5., -6., -7., -8.])
    """
    return as_dualquat(dq) * np.array([1.0, 1, 1, 1, -1, -1, -1, -1])


def full_conj(dq) -> np.ndarray:
    """Both conjugates (r*, −d*): q̂ (0, x) ε q̂ applied this way transforms points (x ↦ q̂ (1 + ε x) q̂**).

    Examples
    --------
    >>> full_conj([1, 2, 3, 4, 5, 6, 7, 8])
    array([ 1., -2., -3., -4., -5.,  6.,  7.,  8.])
    """
    return as_dualquat(dq) * np.array([1.0, -1, -1, -1, -1, 1, 1, 1])


def norm(dq) -> np.ndarray:
    """Dual-number norm ‖q̂‖ = |r| + ε (r·d)/|r|, as (..., 2): (real, dual).

    Examples
    --------
    >>> norm([2, 0, 0, 0, 0, 0, 0, 0])
    array([2., 0.])
    >>> norm(from_translation([[1, 2, 3]])).round(12)  # unit: (1, 0)
    array([[1., 0.]])
    """
    dq = as_dualquat(dq)
    nr = np.linalg.norm(dq[..., :4], axis=-1)
    rd = np.einsum("...i,...i->...", dq[..., :4], dq[..., 4:])
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([nr, np.where(nr > 0, rd / np.where(nr > 0, nr, 1.0), 0.0)], axis=-1)


def normalize(dq) -> np.ndarray:
    """Unit dual quaternions: q̂ / ‖q̂‖, i.e. r/|r| and d/|r| − r (r·d)/|r|³ (so r·d = 0 after).

    Parameters
    ----------
    dq : (..., 8) array_like, non-zero real part

    Examples
    --------
    >>> normalize([2, 0, 0, 0, 0, 1, 0, 0])  # the translation (1, 0, 0)
    array([1. , 0. , 0. , 0. , 0. , 0.5, 0. , 0. ])
    >>> bool(is_unit(normalize([[1, 2, 3, 4, 5, 6, 7, 8]]))[0])
    True
    """
    dq = as_dualquat(dq)
    r, d = dq[..., :4], dq[..., 4:]
    n2 = np.einsum("...i,...i->...", r, r)
    if np.any(n2 == 0):
        raise QuatError("dq contains a dual quaternion with a zero real part, which is not a rigid transform")
    n = np.sqrt(n2)[..., None]
    rd = np.einsum("...i,...i->...", r, d)[..., None]
    return np.concatenate([r / n, d / n - r * (rd / (n2[..., None] * n))], axis=-1)


def is_unit(dq, atol: float = 1e-9) -> np.ndarray:
    """|r| = 1 and r·d = 0 within ``atol`` ((...,) bool).

    Examples
    --------
    >>> is_unit([[1, 0, 0, 0, 0, 1, 0, 0], [1, 0, 0, 0, 1, 0, 0, 0]])
    array([ True, False])
    """
    dq = as_dualquat(dq)
    r, d = dq[..., :4], dq[..., 4:]
    return (np.abs(np.einsum("...i,...i->...", r, r) - 1.0) <= atol) & (
        np.abs(np.einsum("...i,...i->...", r, d)) <= atol
    )


def inv(dq) -> np.ndarray:
    """Inverse q̂⁻¹ with q̂ q̂⁻¹ = 1: the conjugate of the normalized dual quaternion.

    Examples
    --------
    >>> a = from_rotation_translation([0, 1, 0, 0], [1, 2, 3])
    >>> np.allclose(mul(a, inv(a)), identity())
    True
    """
    return conj(normalize(dq))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def transform_points(dq, p) -> np.ndarray:
    """Apply the rigid transforms to points: R p + t (``dq`` normalized first).

    p' = p + 2 r⃗ × (r⃗ × p + r_w p) + 2 (r_w d⃗ − d_w r⃗ + r⃗ × d⃗)   (Kavan et al. 2008).

    Parameters
    ----------
    dq : (..., 8) array_like
    p : (..., 3) array_like
        Points; broadcasts against ``dq``.

    Returns
    -------
    (..., 3) ndarray

    Examples
    --------
    >>> dq = from_rotation_translation([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], [0, 0, 1])
    >>> transform_points(dq, [1, 0, 0]).round(12)
    array([0., 1., 1.])
    >>> transform_points(dq, [[1, 0, 0], [0, 1, 0]]).round(12)
    array([[ 0.,  1.,  1.],
           [-1.,  0.,  1.]])
    """
    from . import _kernels

    return _kernels.transform_points(normalize(dq), as_array(p, 3, "p"))


def transform_directions(dq, v) -> np.ndarray:
    """Rotate directions (normals, axes) by the rotation part only: R v.

    Examples
    --------
    >>> dq = from_rotation_translation([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], [5, 5, 5])
    >>> transform_directions(dq, [1, 0, 0]).round(12)
    array([0., 1., 0.])
    """
    dq = normalize(dq)
    v = as_array(v, 3, "v")
    rw, rv = dq[..., :1], dq[..., 1:4]
    return v + 2.0 * _cross(rv, _cross(rv, v) + rw * v)
