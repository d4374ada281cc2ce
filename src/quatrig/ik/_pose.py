"""Validation shared by the solvers (done once at the public boundary; the math trusts it)."""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError
from . import _kernels


def check_pose(skeleton, rotations, translations):
    """(rotations (N..., J, 4), translations (N..., J, 3) or None, lead shape) as float64, validated."""
    nj = len(skeleton)
    if rotations is None:
        rotations = skeleton.rest_rotations
    if hasattr(rotations, "rotations") and hasattr(rotations, "translations") and translations is None:
        rotations, translations = rotations.rotations, rotations.translations
    try:
        rot = np.asarray(rotations, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatrigError("expected rotations as numbers of shape (..., J, 4)") from None
    if rot.ndim < 2 or rot.shape[-2:] != (nj, 4):
        raise QuatrigError(f"expected rotations of shape (..., {nj}, 4) for {nj} joints, got {rot.shape}")
    rot = _unit_rotations(rot)
    trans = None
    lead = rot.shape[:-2]
    if translations is not None:
        try:
            trans = np.asarray(translations, dtype=np.float64)
        except (TypeError, ValueError):
            raise QuatrigError("expected translations as numbers of shape (..., J, 3)") from None
        if trans.ndim < 2 or trans.shape[-2:] != (nj, 3):
            raise QuatrigError(f"expected translations of shape (..., {nj}, 3) for {nj} joints, got {trans.shape}")
        if not np.all(np.isfinite(trans)):
            raise QuatrigError("translations contain NaN or infinity")
        lead = np.broadcast_shapes(lead, trans.shape[:-2])
    return rot, trans, lead


def distinct(a: np.ndarray) -> np.ndarray:
    """The part of ``a`` that holds distinct values: index 0 (kept as a length-1 axis) along every axis of
    stride 0, the axes ``np.broadcast_to`` adds.  One pose broadcast over 100,000 frames is checked once."""
    if not any(s == 0 and k > 1 for s, k in zip(a.strides, a.shape, strict=True)):
        return a
    return a[tuple(slice(0, 1) if s == 0 and k > 1 else slice(None) for s, k in zip(a.strides, a.shape, strict=True))]


def _unit_rotations(rot: np.ndarray) -> np.ndarray:
    """``rot`` itself when every quaternion is unit to 4e-12 (kept bit for bit: untouched joints stay identical),
    else normalized; raises on NaN, infinity or a zero quaternion.  One pass over the distinct values."""
    d = distinct(rot)
    n2 = _kernels.norm2_range(d)
    if n2 is None:  # small input or no numba: one einsum pass, then min and max of the squared norms
        sq = np.einsum("...i,...i->...", d, d)
        n2 = (float(sq.min()), float(sq.max()), 1.0) if sq.size else (1.0, 1.0, 1.0)  # NaN propagates
    lo, hi, total = n2
    finite = np.isfinite(lo) and np.isfinite(hi) and np.isfinite(total)
    if not finite and not np.all(np.isfinite(d)):  # (an infinite sum of finite values is only an overflow)
        raise QuatrigError("rotations contain NaN or infinity")
    if lo < 1e-24:
        raise QuatrigError("rotations contain a zero quaternion")
    if lo < 1.0 - 4e-12 or hi > 1.0 + 4e-12:
        return np.broadcast_to(d / np.sqrt(np.einsum("...i,...i->...", d, d))[..., None], rot.shape)
    return rot


def check_points(x, name: str, lead: tuple) -> np.ndarray:
    """A (..., 3) position broadcast against the poses' leading shape."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise QuatrigError(f"expected {name} as numbers of shape (..., 3), got {type(x).__name__}") from None
    if a.ndim == 0 or a.shape[-1] != 3:
        raise QuatrigError(f"expected {name} of shape (..., 3), got {a.shape}")
    if not np.isfinite(np.add.reduce(distinct(a), axis=None)) and not np.all(np.isfinite(a)):
        # one pass: a finite sum has only finite terms; an infinite one may be an overflow, so look term by term
        raise QuatrigError(f"{name} contains NaN or infinity")
    return a


def resolve_limits(skeleton, limits):
    """``None`` → the skeleton's own limits (maybe None); ``False`` → none; else a Limits for this skeleton."""
    if limits is None or limits is True:
        return getattr(skeleton, "limits", None)
    if limits is False:
        return None
    from .limits import Limits

    if isinstance(limits, Limits):
        if limits.names != tuple(skeleton.names):
            raise QuatrigError("limits were made for another skeleton (joint names differ)")
        return limits
    return Limits(skeleton, limits)
