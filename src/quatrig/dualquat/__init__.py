"""Dual quaternions on numpy arrays of shape (..., 8): real part (w, x, y, z), then dual part.

A unit dual quaternion r + ε d is the rigid transform x ↦ R(r) x + t with d = ½ t r.
Every function broadcasts over leading axes like :mod:`quatrig.quat`; ``mul(a, b)``
applies ``b`` first.  :func:`blend` is Kavan et al.'s dual-quaternion linear blending
(DLB, used by dual-quaternion skinning), :func:`sclerp` the screw interpolation.
numpy only (a numba kernel for large blends, with the same answers).
"""

from .algebra import (
    as_dualquat,
    conj,
    dual_conj,
    from_matrix,
    from_rotation_translation,
    from_translation,
    full_conj,
    identity,
    inv,
    is_unit,
    mul,
    norm,
    normalize,
    to_matrix,
    to_rotation_translation,
    transform_directions,
    transform_points,
)
from .interp import PIVOT, blend, power, sclerp

__all__ = [
    "identity", "from_rotation_translation", "to_rotation_translation", "from_translation",
    "from_matrix", "to_matrix", "mul", "conj", "dual_conj", "full_conj", "inv", "norm", "normalize",
    "is_unit", "transform_points", "transform_directions", "as_dualquat",
    "power", "sclerp", "blend", "PIVOT",
]  # fmt: skip
