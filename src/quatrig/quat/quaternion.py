"""A small convenience class around a (..., 4) array — the seed's ``myQuaternion``, batched."""

from __future__ import annotations

import numpy as np

from . import algebra, convert, euler, interp
from ._validate import as_quat

__all__ = ["Quaternion"]


class Quaternion:
    """One or many rotations as a (..., 4) array, scalar first (w, x, y, z).

    ``a * b`` is the Hamilton product (b applied first); ``q.rotate(v)`` is
    q v q⁻¹.  Indexing and ``len`` follow the leading axes.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z)

    Examples
    --------
    >>> a = Quaternion.from_axis_angle([0, 0, 1], np.pi / 2)
    >>> (a * a).rotate([1, 0, 0]).round(12)
    array([-1.,  0.,  0.])
    >>> b = Quaternion.from_euler([[0, 0, 0], [0, 90, 0]], 'XYZ', degrees=True)
    >>> len(b), b[1].rotate([0, 0, 1]).round(12)
    (2, array([1., 0., 0.]))
    """

    __slots__ = ("array",)
    __array_priority__ = 10

    def __init__(self, q=(1.0, 0.0, 0.0, 0.0)):
        self.array = as_quat(q.array if isinstance(q, Quaternion) else q).copy()

    # constructors -----------------------------------------------------------
    @classmethod
    def identity(cls, shape=()) -> Quaternion:
        return cls(algebra.identity(shape))

    @classmethod
    def from_axis_angle(cls, axis, angle, degrees: bool = False) -> Quaternion:
        return cls(convert.from_axis_angle(axis, angle, degrees))

    @classmethod
    def from_rotvec(cls, rotvec, degrees: bool = False) -> Quaternion:
        return cls(convert.from_rotvec(rotvec, degrees))

    @classmethod
    def from_euler(cls, angles, order: str, degrees: bool = False) -> Quaternion:
        return cls(euler.from_euler(angles, order, degrees))

    @classmethod
    def from_matrix(cls, m) -> Quaternion:
        return cls(convert.from_matrix(m))

    @classmethod
    def between(cls, u, v) -> Quaternion:
        from .geometry import between

        return cls(between(u, v))

    # conversions ------------------------------------------------------------
    def to_axis_angle(self, degrees: bool = False):
        return convert.to_axis_angle(self.array, degrees)

    def to_rotvec(self, degrees: bool = False) -> np.ndarray:
        return convert.to_rotvec(self.array, degrees)

    def to_euler(self, order: str, degrees: bool = False, **options):
        """Euler angles (..., 3); ``return_lock=True`` / ``lock_tol=`` as :func:`quatrig.quat.to_euler`."""
        return euler.to_euler(self.array, order, degrees, **options)

    def to_matrix(self) -> np.ndarray:
        return convert.to_matrix(self.array)

    # algebra ----------------------------------------------------------------
    def __mul__(self, other):
        if isinstance(other, Quaternion):
            return Quaternion(algebra.mul(self.array, other.array))
        if np.isscalar(other):
            return Quaternion(self.array * other)
        return NotImplemented

    def __rmul__(self, other):
        if np.isscalar(other):
            return Quaternion(self.array * other)
        return NotImplemented

    def __neg__(self) -> Quaternion:
        return Quaternion(-self.array)

    def conj(self) -> Quaternion:
        return Quaternion(algebra.conj(self.array))

    def inverse(self) -> Quaternion:
        return Quaternion(algebra.inv(self.array))

    def normalized(self) -> Quaternion:
        return Quaternion(algebra.normalize(self.array))

    def norm(self) -> np.ndarray:
        return algebra.norm(self.array)

    def rotate(self, v) -> np.ndarray:
        """Rotate vectors (..., 3): q v q⁻¹."""
        return algebra.rotate(self.array, v)

    def slerp(self, other: Quaternion, t) -> Quaternion:
        return Quaternion(interp.slerp(self.array, Quaternion(other).array, t))

    def angle_to(self, other: Quaternion) -> np.ndarray:
        from .geometry import angle

        return angle(self.array, Quaternion(other).array)

    # container --------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, ...]:
        return self.array.shape[:-1]

    @property
    def w(self) -> np.ndarray:
        return self.array[..., 0]

    @property
    def x(self) -> np.ndarray:
        return self.array[..., 1]

    @property
    def y(self) -> np.ndarray:
        return self.array[..., 2]

    @property
    def z(self) -> np.ndarray:
        return self.array[..., 3]

    def __len__(self) -> int:
        if self.array.ndim == 1:
            raise TypeError("a single Quaternion has no len()")
        return self.array.shape[0]

    def __getitem__(self, index) -> Quaternion:
        if self.array.ndim == 1:
            raise TypeError("a single Quaternion cannot be indexed; use .array")
        return Quaternion(self.array[index])

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.array, dtype=dtype)

    def isclose(self, other, atol: float = 1e-9) -> np.ndarray:
        """True where the rotations agree (q and -q are the same rotation)."""
        o = Quaternion(other).array
        return np.abs(np.abs(np.sum(self.array * o, axis=-1)) - 1.0) <= atol

    def __repr__(self) -> str:
        if self.array.ndim == 1:
            w, x, y, z = self.array
            return f"Quaternion(w={w:.6g}, x={x:.6g}, y={y:.6g}, z={z:.6g})"
        return f"Quaternion(shape={self.shape}, array=\n{self.array!r})"
