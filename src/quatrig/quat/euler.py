"""Euler angles in all 12 orders, scipy's naming.

An order is three letters from ``xyz``: uppercase is intrinsic (rotations about
the moving axes: 'ZXY' is R = Rz·Rx·Ry, as BVH channels ``Zrotation Xrotation
Yrotation`` mean), lowercase is extrinsic (about the fixed axes: 'zxy' is
R = Ry·Rx·Rz).  Tait–Bryan orders (three different axes, e.g. 'XYZ') and proper
Euler orders (first = last, e.g. 'ZXZ') are both supported.

The conversion to angles is the direct method of Bernardes & Viollet (2022,
"Quaternion to Euler angles conversion: a direct, general and computationally
efficient method"), robust at and near gimbal lock.
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatError
from ._validate import as_array, as_quat

__all__ = ["from_euler", "to_euler", "parse_order", "ORDERS"]

ORDERS = tuple(a + b + c for a in "XYZ" for b in "XYZ" for c in "XYZ" if a != b and b != c) + tuple(
    a + b + c for a in "xyz" for b in "xyz" for c in "xyz" if a != b and b != c
)

_AXIS = {"x": 0, "y": 1, "z": 2}


def parse_order(order: str) -> tuple[tuple[int, int, int], bool]:
    """Axis indices and intrinsic flag of an order name such as 'ZXY' or 'xyz'.

    Raises
    ------
    QuatError
        With the valid names when ``order`` is not one of them.
    """
    if not isinstance(order, str) or order not in ORDERS:
        raise QuatError(
            f"expected order as 3 letters from 'xyz', all uppercase (intrinsic) or all lowercase"
            f" (extrinsic), no axis twice in a row, such as 'ZXY' or 'xyz'; got {order!r}"
        )
    axes = tuple(_AXIS[c] for c in order.lower())
    return axes, order.isupper()


def _elementary(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def from_euler(angles, order: str, degrees: bool = False) -> np.ndarray:
    """Quaternions from Euler angles.

    Intrinsic 'ABC' with angles (a, b, c): q = q_A(a) q_B(b) q_C(c).
    Extrinsic 'abc': q = q_c(c) q_b(b) q_a(a).

    Parameters
    ----------
    angles : (..., 3) array_like
        Angles in the order's sequence; radians unless ``degrees=True``.
    order : str
        One of the 12 orders, e.g. 'ZXY' (intrinsic) or 'zxy' (extrinsic).

    Returns
    -------
    (..., 4) ndarray, (w, x, y, z)

    Examples
    --------
    >>> from_euler([90, 0, 0], 'ZXY', degrees=True).round(6)
    array([0.707107, 0.      , 0.      , 0.707107])
    >>> from_euler([[0, 0, 0], [0, 0, np.pi]], 'xyz').round(12)
    array([[1., 0., 0., 0.],
           [0., 0., 0., 1.]])
    """
    (i, j, k), intrinsic = parse_order(order)
    a = as_array(angles, 3, "angles")
    if degrees:
        a = np.deg2rad(a)
    from .. import _kernels

    q1, q2, q3 = _elementary(i, a[..., 0]), _elementary(j, a[..., 1]), _elementary(k, a[..., 2])
    if intrinsic:
        return _kernels.mul(_kernels.mul(q1, q2), q3)
    return _kernels.mul(_kernels.mul(q3, q2), q1)


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.where(a > np.pi, a - 2 * np.pi, np.where(a < -np.pi, a + 2 * np.pi, a))


def to_euler(
    q,
    order: str,
    degrees: bool = False,
    *,
    return_lock: bool = False,
    lock_tol: float = 1e-7,
):
    """Euler angles of rotations, robust at gimbal lock.

    First and third angles are in [-π, π]; the middle angle in [-π/2, π/2]
    (Tait–Bryan) or [0, π] (proper Euler).  At gimbal lock (middle angle at a
    limit) only the sum or difference of the outer angles is defined: the
    third angle is set to 0 and the first one carries the rotation.
    ``from_euler(to_euler(q, o), o)`` is ±q for every q.

    Parameters
    ----------
    q : (..., 4) array_like, (w, x, y, z), non-zero (normalized here)
    order : str
        One of the 12 orders, e.g. 'ZXY' or 'zxz'.
    degrees : bool
        Return degrees instead of radians.
    return_lock : bool
        Also return a (...) bool mask of the rotations at or near gimbal lock.
    lock_tol : float
        Distance (radians) of the middle angle from its limit counted as lock.

    Returns
    -------
    angles : (..., 3) ndarray
    lock : (...) bool ndarray, only with ``return_lock=True``

    Examples
    --------
    >>> to_euler([np.cos(0.25), 0, 0, np.sin(0.25)], 'ZXY').round(12)   # 0.5 rad about z
    array([0.5, 0. , 0. ])
    >>> angles, lock = to_euler([[1, 0, 0, 0], [1, 0, 1, 0]], 'XYZ', return_lock=True)
    >>> lock
    array([False,  True])
    """
    (i, j, k), intrinsic = parse_order(order)
    q = as_quat(q, nonzero=True, rotation=True)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    if intrinsic:
        # intrinsic ABC (a, b, c) is extrinsic cba (c, b, a)
        i, k = k, i
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    sign = float((i - j) * (j - k) * (k - i) // 2)
    w = q[..., 0]
    qi, qj, qk = q[..., 1 + i], q[..., 1 + j], q[..., 1 + k] * sign
    if symmetric:
        a, b, c, d = w, qi, qj, qk
    else:
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    theta2 = 2 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    lock_low = np.abs(theta2) <= lock_tol
    lock_high = np.abs(theta2 - np.pi) <= lock_tol
    locked = lock_low | lock_high
    theta1 = half_sum - half_diff
    theta3 = half_sum + half_diff
    if intrinsic:
        # user's third angle is theta1 here: zero it, theta3 takes the rotation
        theta1 = np.where(locked, 0.0, theta1)
        theta3 = np.where(lock_low, 2 * half_sum, np.where(lock_high, 2 * half_diff, theta3))
    else:
        theta3 = np.where(locked, 0.0, theta3)
        theta1 = np.where(lock_low, 2 * half_sum, np.where(lock_high, -2 * half_diff, theta1))
    if not symmetric:
        theta3 = theta3 * sign
        theta2 = theta2 - np.pi / 2
    theta1 = _wrap(theta1)
    theta3 = _wrap(theta3)
    if intrinsic:
        angles = np.stack([theta3, theta2, theta1], axis=-1)
    else:
        angles = np.stack([theta1, theta2, theta3], axis=-1)
    if degrees:
        angles = np.rad2deg(angles)
    if return_lock:
        return angles, locked
    return angles
