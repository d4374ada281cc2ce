"""Quaternion algebra on arrays: product, conjugate, inverse, norm, rotation.

Every quaternion argument is an array of shape (..., 4), scalar first
(w, x, y, z); leading axes broadcast like numpy.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels
from ._validate import as_quat, as_vec3

__all__ = ["identity", "mul", "conj", "inv", "norm", "normalize", "dot", "rotate", "canonical", "is_unit"]


def identity(shape: int | tuple[int, ...] = (), dtype=np.float64) -> np.ndarray:
    """Identity rotations.

    Parameters
    ----------
    shape : int or tuple of int
        Leading shape; the result has shape ``shape + (4,)``.

    Returns
    -------
    q : (*shape, 4) ndarray, (w, x, y, z)
        ``(1, 0, 0, 0)`` everywhere.

    Examples
    --------
    >>> identity()
    array([1., 0., 0., 0.])
    >>> identity(2).shape
    (2, 4)
    """
    if isinstance(shape, int):
        shape = (shape,)
    q = np.zeros(tuple(shape) + (4,), dtype=dtype)
    q[..., 0] = 1
    return q


def mul(a, b, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product ``a b``: the rotation that applies ``b`` first, then ``a``.

    (a b)_w = a_w b_w - a_v·b_v,  (a b)_v = a_w b_v + b_w a_v + a_v × b_v.

    Parameters
    ----------
    a, b : (..., 4) array_like, (w, x, y, z)
        Quaternions; leading axes broadcast.
    out : (..., 4) ndarray, optional
        Preallocated float64 output of the broadcast shape.

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z)

    Examples
    --------
    >>> i, j = [0, 1, 0, 0], [0, 0, 1, 0]
    >>> mul(i, j)          # i j = k
    array([0., 0., 0., 1.])
    >>> mul([[0, 1, 0, 0], [1, 0, 0, 0]], j)
    array([[0., 0., 0., 1.],
           [0., 0., 1., 0.]])
    """
    r = _kernels.try_mul(a, b, out)  # large float input: validated and multiplied in one pass
    if r is not None:
        return r
    a = as_quat(a, "a")
    b = as_quat(b, "b")
    return _kernels.mul(a, b, out)


def conj(q) -> np.ndarray:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (..., 4) ndarray

    Examples
    --------
    >>> conj([1, 2, 3, 4])
    array([ 1., -2., -3., -4.])
    >>> conj([[1, 0, 0, 0], [0, 1, 0, 0]])
    array([[ 1., -0., -0., -0.],
           [ 0., -1., -0., -0.]])
    """
    q = as_quat(q)
    out = -q
    out[..., 0] = q[..., 0]
    return out


def norm(q) -> np.ndarray:
    """Euclidean norm |q| = sqrt(w² + x² + y² + z²).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (...,) ndarray

    Examples
    --------
    >>> norm([1, 1, 1, 1])
    np.float64(2.0)
    >>> norm([[2, 0, 0, 0], [0, 0, 3, 4]])
    array([2., 5.])
    """
    q = as_quat(q)
    return np.sqrt(np.einsum("...i,...i->...", q, q))


def dot(a, b) -> np.ndarray:
    """Four-dimensional dot product; |dot| = cos(angle/2) for unit quaternions.

    Parameters
    ----------
    a, b : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (...,) ndarray

    Examples
    --------
    >>> dot([1, 0, 0, 0], [0.6, 0.8, 0, 0])
    np.float64(0.6)
    """
    a = as_quat(a, "a")
    b = as_quat(b, "b")
    return np.sum(a * b, axis=-1)


def inv(q) -> np.ndarray:
    """Inverse q⁻¹ = q* / |q|², so that q q⁻¹ = 1.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (..., 4) ndarray

    Raises
    ------
    QuatError
        If any quaternion is zero.

    Examples
    --------
    >>> inv([0, 2, 0, 0])
    array([ 0. , -0.5, -0. , -0. ])
    """
    q = as_quat(q, nonzero=True)
    out = -q
    out[..., 0] = q[..., 0]
    out /= np.einsum("...i,...i->...", q, q)[..., None]
    return out


def normalize(q) -> np.ndarray:
    """Unit quaternions q / |q|.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (..., 4) ndarray of unit norm

    Raises
    ------
    QuatError
        If any quaternion is zero (it has no direction to keep).

    Examples
    --------
    >>> normalize([0, 0, 0, 2])
    array([0., 0., 0., 1.])
    >>> normalize([[2, 0, 0, 0], [0, 3, 4, 0]])
    array([[1. , 0. , 0. , 0. ],
           [0. , 0.6, 0.8, 0. ]])
    """
    q = as_quat(q, nonzero=True, rotation=True)
    return q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]


def is_unit(q, atol: float = 1e-6) -> np.ndarray:
    """True where | |q| - 1 | <= atol.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (...,) bool ndarray
    """
    return np.abs(norm(q) - 1.0) <= atol


def canonical(q) -> np.ndarray:
    """The representative of ±q with w ≥ 0 (ties broken by the first non-zero component).

    q and -q are the same rotation (double cover); this picks one.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (..., 4) ndarray

    Examples
    --------
    >>> canonical([-1, 0, 0, 0])
    array([1., 0., 0., 0.])
    """
    q = as_quat(q)
    nz = q != 0
    first = np.argmax(nz, axis=-1)
    lead = np.take_along_axis(q, first[..., None], axis=-1)
    return np.where(lead < 0, -q, q) + 0.0  # + 0.0 turns -0.0 into 0.0


def rotate(q, v, out: np.ndarray | None = None) -> np.ndarray:
    """Rotate vectors: p' = q p q⁻¹, computed without building matrices.

    For a non-unit q this is the rotation by q/|q| (the scale cancels).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero
    v : (..., 3) array_like
        Vectors; leading axes broadcast with those of q.
    out : (..., 3) ndarray, optional
        Preallocated output.

    Returns
    -------
    (..., 3) ndarray
        The rotated vectors, same length as ``v``.

    Examples
    --------
    >>> q = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]  # 90° about z
    >>> rotate(q, [1, 0, 0]).round(12)
    array([0., 1., 0.])
    >>> rotate(q, [[1, 0, 0], [0, 1, 0]]).round(12)
    array([[ 0.,  1.,  0.],
           [-1.,  0.,  0.]])
    """
    r = _kernels.try_rotate(q, v, out)  # large float input: validated and rotated in one pass
    if r is not None:
        return r
    q = as_quat(q, nonzero=True, rotation=True)
    v = as_vec3(v)
    return _kernels.rotate(q, v, out)
