"""Interpolation of rotations: slerp, nlerp, squad, and sign continuity.

Quaternions are (..., 4) arrays, scalar first (w, x, y, z).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ._validate import as_float, as_quat

__all__ = ["slerp", "nlerp", "squad", "squad_control", "unroll"]


def _slerp_unit(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Kernel: slerp of unit quaternions on the shortest arc (trusts its input)."""
    out = _kernels.try_slerp(a, b, t, normalize=False)  # numba for large inputs
    if out is not None:
        return out
    return _kernels.slerp_np(a, b, t)


def slerp(a, b, t) -> np.ndarray:
    """Spherical linear interpolation on the shortest arc, at constant angular speed.

    slerp(a, b, t) = a (a⁻¹ b)^t, with b replaced by -b when a·b < 0.

    Parameters
    ----------
    a, b : (..., 4) array_like, (w, x, y, z), non-zero (normalized here)
        Start and end rotations.
    t : (...) array_like
        Fractions; 0 gives a, 1 gives b (or -b); broadcasts with a and b.

    Returns
    -------
    (..., 4) ndarray, unit quaternions

    Examples
    --------
    >>> z90 = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    >>> slerp([1, 0, 0, 0], z90, 0.5).round(6)
    array([0.92388 , 0.      , 0.      , 0.382683])
    >>> slerp([1, 0, 0, 0], z90, [0, 1]).round(6)
    array([[1.      , 0.      , 0.      , 0.      ],
           [0.707107, 0.      , 0.      , 0.707107]])
    """
    out = _kernels.try_slerp(a, b, t, normalize=True)  # large float arrays: validated and computed in one pass
    if out is not None:
        return out
    a = as_quat(a, "a", nonzero=True, rotation=True)
    b = as_quat(b, "b", nonzero=True, rotation=True)
    t = as_float(t, "t")
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return _kernels.slerp_np(a, b, t)


def nlerp(a, b, t) -> np.ndarray:
    """Normalized linear interpolation on the shortest arc (fast, not constant speed).

    Parameters
    ----------
    a, b : (..., 4) array_like, (w, x, y, z), non-zero
    t : (...) array_like, fractions

    Returns
    -------
    (..., 4) ndarray, unit quaternions

    Examples
    --------
    >>> nlerp([1, 0, 0, 0], [0, 0, 0, 1], 0.5).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    """
    a = as_quat(a, "a", nonzero=True, rotation=True)
    b = as_quat(b, "b", nonzero=True, rotation=True)
    t = as_float(t, "t")[..., None]
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    out = (1 - t) * a + t * b
    n = np.linalg.norm(out, axis=-1, keepdims=True)
    return out / n


def squad_control(prev, cur, nxt) -> np.ndarray:
    """Shoemake's inner control point s = q exp(-(log(q⁻¹ q₊) + log(q⁻¹ q₋)) / 4).

    Parameters
    ----------
    prev, cur, nxt : (..., 4) array_like, (w, x, y, z), unit
        Key before, at and after the control point.

    Returns
    -------
    (..., 4) ndarray
    """
    from .algebra import conj
    from .convert import exp, log

    cur = as_quat(cur, "cur", nonzero=True, rotation=True)
    prev = _hemisphere(as_quat(prev, "prev", nonzero=True, rotation=True), cur)
    nxt = _hemisphere(as_quat(nxt, "nxt", nonzero=True, rotation=True), cur)
    ci = conj(cur)
    s = -(log(_kernels.mul(ci, nxt)) + log(_kernels.mul(ci, prev))) / 4
    s[..., 0] = 0
    return _kernels.mul(cur, exp(s))


def _hemisphere(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.where(np.sum(q * ref, axis=-1, keepdims=True) < 0, -q, q)


def squad(q0, q1, q2, q3, t) -> np.ndarray:
    """Spherical cubic interpolation between q1 and q2, with neighbours q0 and q3 (C¹).

    squad = slerp(slerp(q1, q2, t), slerp(s1, s2, t), 2t(1-t)), where s1, s2 are
    :func:`squad_control` points.

    Parameters
    ----------
    q0, q1, q2, q3 : (..., 4) array_like, (w, x, y, z), unit
        The key before, the two keys interpolated, the key after.
    t : (...) array_like
        Fraction between q1 (t=0) and q2 (t=1).

    Returns
    -------
    (..., 4) ndarray, unit quaternions

    Examples
    --------
    >>> i = [1, 0, 0, 0]
    >>> squad(i, i, [0, 0, 0, 1], [0, 0, 0, 1], [0.0, 1.0]).round(12)
    array([[1., 0., 0., 0.],
           [0., 0., 0., 1.]])
    """
    q1 = as_quat(q1, "q1", nonzero=True, rotation=True)
    q2 = _hemisphere(as_quat(q2, "q2", nonzero=True, rotation=True), q1)
    q0 = as_quat(q0, "q0", nonzero=True, rotation=True)
    q3 = as_quat(q3, "q3", nonzero=True, rotation=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    q2 = q2 / np.linalg.norm(q2, axis=-1, keepdims=True)
    s1 = squad_control(q0, q1, q2)
    s2 = squad_control(q1, q2, q3)
    t = as_float(t, "t")
    return _slerp_unit(_slerp_unit(q1, q2, t), _slerp_unit(s1, s2, t), 2 * t * (1 - t))


def unroll(q, axis: int = 0) -> np.ndarray:
    """Flip signs so consecutive quaternions along ``axis`` stay in one hemisphere.

    Each q[i] is replaced by -q[i] where that makes q[i-1]·q[i] ≥ 0; the rotations
    are unchanged (q and -q are one rotation), curves become continuous.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)
    axis : int
        The sequence axis (time); not the last axis.

    Returns
    -------
    (..., 4) ndarray

    Examples
    --------
    >>> unroll([[1, 0, 0, 0], [-1, 0, 0, 0], [-1, 0, 0, 0]])
    array([[1., 0., 0., 0.],
           [1., 0., 0., 0.],
           [1., 0., 0., 0.]])
    """
    q = as_quat(q)
    ax = axis % q.ndim
    if ax == q.ndim - 1:
        from ..errors import QuatError

        raise QuatError("unroll axis must be a leading axis, not the component axis")
    if q.shape[ax] < 2:
        return q.copy()
    qm = np.moveaxis(q, ax, 0)
    d = np.sum(qm[1:] * qm[:-1], axis=-1)
    flips = np.concatenate([np.zeros((1,) + d.shape[1:], dtype=np.int64), np.cumsum(d < 0, axis=0)], axis=0)
    sign = np.where(flips % 2 == 1, -1.0, 1.0)[..., None]
    return np.moveaxis(qm * sign + 0.0, 0, ax)
