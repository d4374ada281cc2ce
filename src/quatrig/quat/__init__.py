"""Quaternion functions on numpy arrays of shape (..., 4), scalar first (w, x, y, z).

Every function broadcasts over leading axes like numpy; ``mul(a, b)`` applies
``b`` first; ``rotate(q, v)`` is q v q⁻¹.  Euler order names follow scipy
(uppercase intrinsic, lowercase extrinsic).
"""

from .algebra import canonical, conj, dot, identity, inv, is_unit, mul, norm, normalize, rotate
from .convert import (
    exp,
    from_axis_angle,
    from_matrix,
    from_rotvec,
    from_scipy,
    from_xyzw,
    log,
    to_axis_angle,
    to_matrix,
    to_rotvec,
    to_scipy,
    to_xyzw,
)
from .euler import ORDERS, from_euler, parse_order, to_euler
from .geometry import angle, between, random, swing_twist
from .interp import nlerp, slerp, squad, squad_control, unroll
from .quaternion import Quaternion

__all__ = [
    "identity", "mul", "conj", "inv", "norm", "normalize", "dot", "rotate", "canonical", "is_unit",
    "from_axis_angle", "to_axis_angle", "from_rotvec", "to_rotvec", "exp", "log",
    "from_matrix", "to_matrix", "to_xyzw", "from_xyzw", "to_scipy", "from_scipy",
    "from_euler", "to_euler", "parse_order", "ORDERS",
    "slerp", "nlerp", "squad", "squad_control", "unroll",
    "between", "angle", "swing_twist", "random", "Quaternion",
]  # fmt: skip
