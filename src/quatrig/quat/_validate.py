"""Validation at the public boundary: shapes, dtypes, finiteness.

Kernels behind these checks trust their inputs (pytransform3d's rule).
"""

from __future__ import annotations

import numpy as np

from ..errors import QuatError


def _shape_text(shape: tuple[int, ...]) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


def as_array(x, last: int, name: str, *, finite: bool = True, dtype=np.float64) -> np.ndarray:
    """Return ``x`` as a float array of shape (..., last) or raise QuatError."""
    try:
        a = np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise QuatError(f"expected {name} as an array of numbers, got {type(x).__name__}: {exc}") from None
    if a.ndim == 0 or a.shape[-1] != last:
        raise QuatError(f"expected {name} of shape (..., {last}), got {_shape_text(a.shape)}")
    if finite and not np.all(np.isfinite(a)):
        raise QuatError(f"{name} contains NaN or infinity")
    return a


def check_out(a, name: str, shape: tuple, dtype, error: type[Exception] = QuatError) -> np.ndarray:
    """``a`` itself if it is a C-contiguous ndarray of ``shape`` and ``dtype`` (an ``out=`` buffer a kernel
    writes into), else raise ``error`` naming ``name``, the expected and the given."""
    dtype = np.dtype(dtype)
    if not isinstance(a, np.ndarray) or a.shape != shape or a.dtype != dtype or not a.flags.c_contiguous:
        got = f"{a.dtype} {a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
        raise error(f"expected {name} as a C-contiguous {dtype} array of shape {shape}, got {got}")
    return a


#: Squared norms outside [_TINY2, _HUGE2] are rescaled (rotation inputs): |q|² would under/overflow.
_TINY2 = 1e-280
_HUGE2 = 1e280


def as_quat(q, name: str = "q", *, nonzero: bool = False, rotation: bool = False) -> np.ndarray:
    """Return ``q`` as a float64 (..., 4) array, checked finite (and non-zero).

    With ``rotation=True`` (functions that only use the rotation q/|q|), quaternions so small or so
    large that |q|² under- or overflows are rescaled by their largest component first:
    1e-200·(1, 0, 0, 0) and 1e200·(1, 0, 0, 0) are the identity rotation, not an error or NaN.
    Only an exactly zero quaternion is refused.
    """
    a = as_array(q, 4, name)
    if nonzero:
        n2 = np.einsum("...i,...i->...", a, a)
        small = (n2 < _TINY2) | (n2 > _HUGE2)
        if np.any(small):
            if np.any(np.all(a == 0.0, axis=-1)):
                raise QuatError(f"{name} contains a zero quaternion, which is not a rotation")
            if not rotation:
                raise QuatError(
                    f"{name} contains a quaternion too small or too large for this operation (|q|² under/overflows)"
                )
            scale = np.where(small, np.max(np.abs(a), axis=-1), 1.0)
            a = a / scale[..., None]
    return a


def as_vec3(v, name: str = "v") -> np.ndarray:
    """Return ``v`` as a float64 (..., 3) array, checked finite."""
    return as_array(v, 3, name)


def as_float(x, name: str) -> np.ndarray:
    """Return ``x`` as a finite float64 array of any shape."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatError(f"expected {name} as numbers, got {type(x).__name__}") from None
    if not np.all(np.isfinite(a)):
        raise QuatError(f"{name} contains NaN or infinity")
    return a
