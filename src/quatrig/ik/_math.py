"""Small quaternion and vector helpers for the IK hot paths: no validation, total (never NaN).

Inputs are trusted float64 arrays (validated once at the public boundary); every function broadcasts
over leading axes.  Quaternions are (..., 4), scalar first (w, x, y, z), Hamilton product, and
``rot(q, v)`` = q v q⁻¹ for unit q.  Degenerate input (a zero vector, opposite vectors) gives a defined
answer: the identity rotation, or a half turn about a fixed perpendicular axis.
"""

from __future__ import annotations

import numpy as np

from .._kernels import mul_np

_EPS = 1e-12
_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a·b (b applied first), broadcasting; numpy, no validation (``_kernels.mul_np``)."""
    return mul_np(a, b, np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b)))


def qconj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return q * _CONJ


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def rot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q v q⁻¹ for unit q: v + 2w (u×v) + 2 u×(u×v)."""
    u = q[..., 1:]
    c = 2.0 * cross(u, v)
    return v + q[..., :1] * c + cross(u, c)


def norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.sum(v * v, axis=-1))


def unit(v: np.ndarray, fallback=None) -> np.ndarray:
    """v / |v|; where |v| < 1e-12 the ``fallback`` vector (default: zero)."""
    n = norm(v)
    small = n < _EPS
    out = v / np.where(small, 1.0, n)[..., None]
    if fallback is None:
        return np.where(small[..., None], 0.0, out)
    return np.where(small[..., None], fallback, out)


def qnormalize(q: np.ndarray) -> np.ndarray:
    n = norm(q)
    small = n < _EPS
    return np.where(small[..., None], IDENTITY, q / np.where(small, 1.0, n)[..., None])


def perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to u (a fixed choice: u × the basis axis least aligned with u)."""
    basis = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
    return unit(cross(u, basis), np.array([1.0, 0.0, 0.0]))


def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking direction u to direction v; identity if either is ~zero; a half turn
    about a perpendicular axis for opposite vectors."""
    nu, nv = norm(u), norm(v)
    degenerate = (nu < _EPS) | (nv < _EPS)
    uu = u / np.where(degenerate, 1.0, nu)[..., None]
    vv = v / np.where(degenerate, 1.0, nv)[..., None]
    uu, vv = np.broadcast_arrays(uu, vv)
    w = 1.0 + dot(uu, vv)
    xyz = cross(uu, vv)
    opposite = w < 1e-12
    if np.any(opposite):
        xyz = np.where(opposite[..., None], perpendicular(uu), xyz)
        w = np.where(opposite, 0.0, w)
    q = np.concatenate([w[..., None], xyz], axis=-1)
    q = q / norm(q)[..., None]
    return np.where(degenerate[..., None], IDENTITY, q)


def axis_angle(axis: np.ndarray, angle) -> np.ndarray:
    """Rotation by ``angle`` (radians) about the unit ``axis``."""
    h = 0.5 * np.asarray(angle, dtype=np.float64)
    s = np.sin(h)[..., None]
    c = np.cos(h)[..., None]
    axis, s = np.broadcast_arrays(axis, s)
    return np.concatenate([np.broadcast_to(c, axis.shape[:-1] + (1,)), axis * s], axis=-1)


def expmap(rv: np.ndarray) -> np.ndarray:
    """Rotation of a rotation vector (axis × angle)."""
    theta = norm(rv)
    small = theta < 1e-8
    k = np.where(small, 0.5 - theta * theta / 48.0, np.sin(0.5 * theta) / np.where(small, 1.0, theta))
    return np.concatenate([np.cos(0.5 * theta)[..., None], rv * k[..., None]], axis=-1)


def logmap(q: np.ndarray) -> np.ndarray:
    """Rotation vector of a unit quaternion, angle in [0, π] (q and -q give the same)."""
    q = np.where((q[..., :1] < 0), -q, q)
    s = norm(q[..., 1:])
    theta = 2.0 * np.arctan2(s, q[..., 0])
    small = s < 1e-12
    k = np.where(small, 2.0, theta / np.where(small, 1.0, s))
    return q[..., 1:] * k[..., None]


def qangle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle between rotations a and b, in [0, π]."""
    d = qmul(qconj(a), b)
    return 2.0 * np.arctan2(norm(d[..., 1:]), np.abs(d[..., 0]))


def slerp(a: np.ndarray, b: np.ndarray, t) -> np.ndarray:
    """Shortest-arc slerp from a (t = 0) to b (t = 1)."""
    t = np.asarray(t, dtype=np.float64)
    d = dot(a, b)
    b = np.where((d < 0)[..., None], -b, b)
    theta = 2.0 * np.arctan2(norm(a - b), norm(a + b))
    small = theta < 1e-6
    st = np.sin(np.where(small, 1.0, theta))
    wa = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / st)
    wb = np.where(small, t, np.sin(t * theta) / st)
    return qnormalize(wa[..., None] * a + wb[..., None] * b)
