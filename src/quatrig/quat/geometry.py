"""Geometric constructions: shortest arc between vectors, angles, swing–twist, random.

Quaternions are (..., 4) arrays, scalar first (w, x, y, z).
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ..errors import QuatError
from ._validate import as_quat, as_vec3

__all__ = ["between", "angle", "swing_twist", "random"]


def between(u, v) -> np.ndarray:
    """Shortest-arc rotation taking the direction of u to the direction of v.

    q = normalize(|u||v| + u·v, u × v); for opposite vectors a half turn about
    an axis perpendicular to u.

    Parameters
    ----------
    u, v : (..., 3) array_like, non-zero (any length)

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z), unit

    Raises
    ------
    QuatError
        If u or v has zero length.

    Examples
    --------
    >>> between([1, 0, 0], [0, 2, 0]).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    >>> between([[1, 0, 0]], [[-1, 0, 0]]).round(6)
    array([[0., 0., 0., 1.]])
    """
    u = as_vec3(u, "u")
    v = as_vec3(v, "v")
    # scale by the largest component first: 1e-300-long vectors have a direction too
    u = u / np.maximum(np.max(np.abs(u), axis=-1), np.finfo(np.float64).tiny)[..., None]
    v = v / np.maximum(np.max(np.abs(v), axis=-1), np.finfo(np.float64).tiny)[..., None]
    nu = np.linalg.norm(u, axis=-1)
    nv = np.linalg.norm(v, axis=-1)
    if np.any(nu == 0):
        raise QuatError("u contains a zero vector, which has no direction")
    if np.any(nv == 0):
        raise QuatError("v contains a zero vector, which has no direction")
    u = u / nu[..., None]
    v = v / nv[..., None]
    u, v = np.broadcast_arrays(u, v)
    w = 1.0 + np.sum(u * v, axis=-1)
    xyz = np.cross(u, v)
    opposite = w < 1e-12
    if np.any(opposite):
        # any axis perpendicular to u: cross with the basis axis least aligned with u
        basis = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
        perp = np.cross(u, basis)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        xyz = np.where(opposite[..., None], perp, xyz)
        w = np.where(opposite, 0.0, w)
    q = np.concatenate([w[..., None], xyz], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def angle(a, b) -> np.ndarray:
    """Geodesic angle between rotations, in [0, π]; the same for ±a and ±b.

    θ = 2 atan2(|(a* b)_v|, |(a* b)_w|).

    Parameters
    ----------
    a, b : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (...) ndarray, radians

    Examples
    --------
    >>> float(angle([1, 0, 0, 0], [0, 0, 0, -1]))
    3.141592653589793
    """
    a = as_quat(a, "a", nonzero=True, rotation=True)
    b = as_quat(b, "b", nonzero=True, rotation=True)
    ac = a * np.array([1.0, -1.0, -1.0, -1.0])
    d = _kernels.mul(*np.broadcast_arrays(ac, b))
    return 2 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def swing_twist(q, axis) -> tuple[np.ndarray, np.ndarray]:
    """Split q = swing · twist, twist about ``axis`` and swing perpendicular to it.

    twist = normalize(w, (v·n) n); swing = q twist*.  When q is a half turn
    about an axis perpendicular to ``axis`` the twist is the identity.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero (normalized here)
    axis : (..., 3) array_like, non-zero

    Returns
    -------
    swing, twist : (..., 4) ndarrays, unit

    Examples
    --------
    >>> q = [np.cos(0.5), 0, np.sin(0.5), 0]        # 1 rad about y
    >>> swing, twist = swing_twist(q, [0, 1, 0])
    >>> swing.round(12), twist.round(6)
    (array([1., 0., 0., 0.]), array([0.877583, 0.      , 0.479426, 0.      ]))
    """
    q = as_quat(q, nonzero=True, rotation=True)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    n = as_vec3(axis, "axis")
    n = n / np.maximum(np.max(np.abs(n), axis=-1), np.finfo(np.float64).tiny)[..., None]
    nn = np.linalg.norm(n, axis=-1)
    if np.any(nn == 0):
        raise QuatError("axis contains a zero vector, which has no direction")
    n = n / nn[..., None]
    proj = np.sum(q[..., 1:] * n, axis=-1)[..., None] * n
    shape = np.broadcast_shapes(q.shape, proj.shape[:-1] + (4,))
    twist = np.empty(shape)
    twist[..., 0] = q[..., 0]
    twist[..., 1:] = proj
    tn = np.linalg.norm(twist, axis=-1)
    degenerate = tn < 1e-12
    twist = np.where(degenerate[..., None], np.array([1.0, 0, 0, 0]), twist / np.where(degenerate, 1.0, tn)[..., None])
    tc = twist * np.array([1.0, -1.0, -1.0, -1.0])
    swing = _kernels.mul(*np.broadcast_arrays(q, tc))
    return swing, twist


def random(shape: int | tuple[int, ...] = (), rng=None) -> np.ndarray:
    """Rotations uniformly distributed on SO(3) (normalized 4-D Gaussians).

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape; the result is ``shape + (4,)``.
    rng : numpy.random.Generator or int, optional
        Generator or seed.

    Returns
    -------
    (*shape, 4) ndarray, (w, x, y, z), unit

    Examples
    --------
    >>> random(3, rng=0).shape
    (3, 4)
    """
    rng = np.random.default_rng(rng)
    if isinstance(shape, int):
        shape = (shape,)
    q = rng.standard_normal(tuple(shape) + (4,))
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    # a draw of exactly zero has probability 0; guard anyway
    q = np.where(n == 0, np.array([1.0, 0, 0, 0]), q / np.where(n == 0, 1.0, n))
    return q
