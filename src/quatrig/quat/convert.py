"""Conversions between quaternions and other rotation representations.

Quaternions are (..., 4) arrays, scalar first (w, x, y, z).  glTF and scipy use
(x, y, z, w): convert with :func:`to_xyzw` / :func:`from_xyzw` at the edges.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatError
from ._validate import as_array, as_float, as_quat, as_vec3

__all__ = [
    "from_axis_angle",
    "to_axis_angle",
    "from_rotvec",
    "to_rotvec",
    "exp",
    "log",
    "from_matrix",
    "to_matrix",
    "to_xyzw",
    "from_xyzw",
    "to_scipy",
    "from_scipy",
]


def _sinc_half(theta: np.ndarray) -> np.ndarray:
    """sin(θ/2)/θ, with its Taylor series near 0."""
    small = np.abs(theta) < 1e-4
    safe = np.where(small, 1.0, theta)
    return np.where(small, 0.5 - theta**2 / 48.0, np.sin(safe / 2) / safe)


def from_axis_angle(axis, angle, degrees: bool = False) -> np.ndarray:
    """Rotation by ``angle`` about ``axis``: q = cos(θ/2) + u sin(θ/2).

    Parameters
    ----------
    axis : (..., 3) array_like
        Rotation axes, any non-zero length (normalized here).
    angle : (...) array_like
        Angles, radians unless ``degrees=True``; broadcasts with axis.

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z)

    Raises
    ------
    QuatError
        If an axis is zero and its angle is not.

    Examples
    --------
    >>> from_axis_angle([0, 0, 2], np.pi).round(12)
    array([0., 0., 0., 1.])
    >>> from_axis_angle([[1, 0, 0], [0, 1, 0]], [0, 90], degrees=True).round(6)
    array([[1.      , 0.      , 0.      , 0.      ],
           [0.707107, 0.      , 0.707107, 0.      ]])
    """
    axis = as_vec3(axis, "axis")
    angle = as_float(angle, "angle")
    if degrees:
        angle = np.deg2rad(angle)
    axis = axis / np.maximum(np.max(np.abs(axis), axis=-1), np.finfo(np.float64).tiny)[..., None]
    n = np.linalg.norm(axis, axis=-1)
    zero = n == 0
    if np.any(zero & (np.broadcast_to(angle, np.broadcast_shapes(n.shape, angle.shape)) != 0)):
        raise QuatError("axis contains a zero vector with a non-zero angle; an axis needs a direction")
    u = axis / np.where(zero, 1.0, n)[..., None]
    half = angle / 2
    s = np.sin(half)[..., None]
    shape = np.broadcast_shapes(u.shape[:-1], np.shape(half))
    out = np.empty(shape + (4,))
    out[..., 0] = np.cos(half)
    out[..., 1:] = u * s
    return out


def to_axis_angle(q, degrees: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Axis and angle of rotations, angle in [0, π].

    For the identity (angle 0) the axis is (1, 0, 0) by convention.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    axis : (..., 3) ndarray, unit vectors
    angle : (...) ndarray, radians in [0, π] (degrees if ``degrees=True``)

    Examples
    --------
    >>> axis, angle = to_axis_angle([0, 0, 0, 1])
    >>> axis, float(angle)
    (array([0., 0., 1.]), 3.141592653589793)
    """
    rv = to_rotvec(q)
    angle = np.linalg.norm(rv, axis=-1)
    zero = angle == 0
    axis = np.where(zero[..., None], np.array([1.0, 0.0, 0.0]), rv / np.where(zero, 1.0, angle)[..., None])
    if degrees:
        angle = np.rad2deg(angle)
    return axis, angle


def from_rotvec(rotvec, degrees: bool = False) -> np.ndarray:
    """Rotation vectors (axis × angle) to quaternions.

    Parameters
    ----------
    rotvec : (..., 3) array_like
        Axis scaled by the angle (radians unless ``degrees=True``).

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z)

    Examples
    --------
    >>> from_rotvec([0, 0, np.pi]).round(12)
    array([0., 0., 0., 1.])
    >>> from_rotvec([[0, 0, 0], [np.pi, 0, 0]]).round(12)
    array([[1., 0., 0., 0.],
           [0., 1., 0., 0.]])
    """
    rv = as_vec3(rotvec, "rotvec")
    if degrees:
        rv = np.deg2rad(rv)
    theta = np.linalg.norm(rv, axis=-1)
    out = np.empty(rv.shape[:-1] + (4,))
    out[..., 0] = np.cos(theta / 2)
    out[..., 1:] = rv * _sinc_half(theta)[..., None]
    return out


def to_rotvec(q, degrees: bool = False) -> np.ndarray:
    """Quaternions to rotation vectors with angle in [0, π] (q and -q agree).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (..., 3) ndarray, radians (degrees if ``degrees=True``)

    Examples
    --------
    >>> to_rotvec([0, 0, 0, -1]).round(12)   # half turn about -z
    array([ 0.        ,  0.        , -3.14159265])
    >>> to_rotvec([[1, 0, 0, 0], [-np.sqrt(0.5), np.sqrt(0.5), 0, 0]]).round(6)
    array([[ 0.      ,  0.      ,  0.      ],
           [-1.570796,  0.      ,  0.      ]])
    """
    q = as_quat(q, nonzero=True, rotation=True)
    q = np.where((q[..., :1] < 0), -q, q)
    vn = np.linalg.norm(q[..., 1:], axis=-1)
    theta = 2 * np.arctan2(vn, q[..., 0])
    # v = u sin(θ/2) |q|; rotvec = u θ = v θ / (|q| sin(θ/2)); use θ/sin(θ/2) series near 0
    qn = np.linalg.norm(q, axis=-1)
    small = theta < 1e-4
    scale = np.where(small, 2.0 + theta**2 / 12.0, theta / np.where(small, 1.0, np.sin(theta / 2))) / qn
    rv = q[..., 1:] * scale[..., None]
    return np.rad2deg(rv) if degrees else rv


#: log of the largest float64: e^w beyond this overflows.
_EXP_MAX = float(np.log(np.finfo(np.float64).max))


def exp(q) -> np.ndarray:
    """Quaternion exponential e^q = e^w (cos|v| + v/|v| sin|v|).

    ``exp([0, v])`` is the unit quaternion rotating by 2|v| about v.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Returns
    -------
    (..., 4) ndarray

    Examples
    --------
    >>> exp([0, 0, 0, np.pi / 2]).round(12)
    array([0., 0., 0., 1.])
    """
    q = as_quat(q)
    if np.any(q[..., 0] > _EXP_MAX):
        raise QuatError(f"q has a scalar part above {_EXP_MAX:.2f}: e^w overflows float64")
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1)
    small = vn < 1e-8
    sinc = np.where(small, 1.0 - vn**2 / 6.0, np.sin(vn) / np.where(small, 1.0, vn))
    ew = np.exp(q[..., 0])
    out = np.empty(q.shape)
    out[..., 0] = ew * np.cos(vn)
    out[..., 1:] = (ew * sinc)[..., None] * v
    return out


def log(q) -> np.ndarray:
    """Quaternion logarithm log q = log|q| + v/|v| acos(w/|q|), the inverse of :func:`exp`.

    For unit q the result is pure, (0, u θ/2), with θ in [0, 2π).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (..., 4) ndarray

    Examples
    --------
    >>> log([0, 0, 0, 1]).round(12)
    array([0.        , 0.        , 0.        , 1.57079633])
    """
    q = as_quat(q, nonzero=True)
    qn = np.linalg.norm(q, axis=-1)
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1)
    half = np.arctan2(vn, q[..., 0])
    small = vn < 1e-12 * qn
    scale = np.where(small, 1.0 / qn, half / np.where(small, 1.0, vn))
    out = np.empty(q.shape)
    out[..., 0] = np.log(qn)
    out[..., 1:] = v * scale[..., None]
    return out


def to_matrix(q) -> np.ndarray:
    """Rotation matrices R with R v = q v q⁻¹ (q normalized first).

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero

    Returns
    -------
    (..., 3, 3) ndarray

    Examples
    --------
    >>> to_matrix([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]).round(12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    from .. import _kernels

    m = _kernels.try_to_matrix(q)  # large float arrays: validated and converted in one pass (numba)
    if m is not None:
        return m
    q = as_quat(q, nonzero=True, rotation=True)
    return _kernels.to_matrix_np(q)


def from_matrix(m, orthogonalize: bool = True) -> np.ndarray:
    """Rotation matrices to unit quaternions (Shepperd's largest-pivot method).

    Near-rotation matrices (noise, float32) are accepted; the result is the
    nearest unit quaternion (Bar-Itzhack's method when ``orthogonalize`` is True:
    the principal eigenvector of the symmetric 4×4 K matrix).

    Parameters
    ----------
    m : (..., 3, 3) array_like
    orthogonalize : bool
        True: optimal (eigenvector) fit, robust to non-orthogonal input.
        False: Shepperd's closed form, exact for orthonormal input and faster.

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z), w ≥ 0

    Examples
    --------
    >>> from_matrix(np.eye(3))
    array([1., 0., 0., 0.])
    >>> from_matrix([[[1, 0, 0], [0, -1, 0], [0, 0, -1]]]).round(12)
    array([[0., 1., 0., 0.]])
    """
    try:
        m = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatError(f"expected m as an array of numbers, got {type(m).__name__}") from None
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise QuatError(f"expected m of shape (..., 3, 3), got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise QuatError("m contains NaN or infinity")
    det = np.linalg.det(m) if m.size else np.ones(m.shape[:-2])
    if np.any(det <= 0.0):
        raise QuatError("m contains a matrix with determinant ≤ 0: a reflection or singular, not a rotation")
    if orthogonalize:
        q = _from_matrix_eig(m)
    else:
        q = _from_matrix_shepperd(m)
    return np.where(q[..., :1] < 0, -q, q)


def _from_matrix_shepperd(m: np.ndarray) -> np.ndarray:
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = m00 + m11 + m22
    # 4w², 4x², 4y², 4z² (up to scale); pick the largest to divide by
    cand = np.stack([tr, m00, m11, m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # case w
    t = 1 + tr
    qw = np.stack([t, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    t = 1 + m00 - m11 - m22
    qx = np.stack([m[..., 2, 1] - m[..., 1, 2], t, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1)
    t = 1 - m00 + m11 - m22
    qy = np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], t, m[..., 1, 2] + m[..., 2, 1]], -1)
    t = 1 - m00 - m11 + m22
    qz = np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], t], -1)
    allq = np.stack([qw, qx, qy, qz], axis=-2)
    q = np.take_along_axis(allq, k[..., None, None], axis=-2)[..., 0, :]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _from_matrix_eig(m: np.ndarray) -> np.ndarray:
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    k = np.empty(m.shape[:-2] + (4, 4))
    k[..., 0, 0] = m00 + m11 + m22
    k[..., 0, 1] = k[..., 1, 0] = m21 - m12
    k[..., 0, 2] = k[..., 2, 0] = m02 - m20
    k[..., 0, 3] = k[..., 3, 0] = m10 - m01
    k[..., 1, 1] = m00 - m11 - m22
    k[..., 1, 2] = k[..., 2, 1] = m01 + m10
    k[..., 1, 3] = k[..., 3, 1] = m02 + m20
    k[..., 2, 2] = m11 - m00 - m22
    k[..., 2, 3] = k[..., 3, 2] = m12 + m21
    k[..., 3, 3] = m22 - m00 - m11
    _, vecs = np.linalg.eigh(k)
    q = vecs[..., :, -1]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def to_xyzw(q) -> np.ndarray:
    """Reorder (w, x, y, z) → (x, y, z, w), as glTF and scipy store quaternions.

    Examples
    --------
    >>> to_xyzw([1, 2, 3, 4])
    array([2., 3., 4., 1.])
    """
    q = as_array(q, 4, "q")
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def from_xyzw(q) -> np.ndarray:
    """Reorder (x, y, z, w) → (w, x, y, z).

    Examples
    --------
    >>> from_xyzw([[2, 3, 4, 1]])
    array([[1., 2., 3., 4.]])
    """
    q = as_array(q, 4, "q")
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def to_scipy(q):
    """A ``scipy.spatial.transform.Rotation`` of the (flattened) quaternions.

    Parameters
    ----------
    q : (4,) or (N, 4) array_like, (w, x, y, z)
    """
    from scipy.spatial.transform import Rotation

    q = as_quat(q, nonzero=True, rotation=True)
    return Rotation.from_quat(to_xyzw(q))


def from_scipy(rotation) -> np.ndarray:
    """Quaternions (w, x, y, z) of a ``scipy.spatial.transform.Rotation``."""
    return from_xyzw(rotation.as_quat())
