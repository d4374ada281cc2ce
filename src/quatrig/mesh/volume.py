"""Enclosed volume of a closed triangle mesh (divergence theorem), for any batch of vertex positions."""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError

__all__ = ["volume"]


def volume(positions, indices) -> np.ndarray:
    """Signed volume enclosed by triangles: V = Σ (p₀ · (p₁ × p₂)) / 6 (divergence theorem).

    Positive for a closed mesh whose triangles wind counter-clockwise seen from outside;
    meaningful only for closed (watertight) meshes.

    Parameters
    ----------
    positions : (..., V, 3) array_like
        Vertex positions; leading axes (frames) broadcast.
    indices : (T, 3) int array_like
        Triangles.

    Returns
    -------
    (...) float64 ndarray
        Volume in cubed position units.

    Examples
    --------
    >>> from quatrig.mesh import capsule
    >>> pos, _, tri, _ = capsule([0, 0, 0], [0, 0, 0], 1.0, sides=64, cap_rings=32)
    >>> round(float(volume(pos, tri)), 2), round(4 / 3 * np.pi, 2)   # a sphere
    (4.18, 4.19)
    >>> volume(np.stack([pos, 2 * pos]), tri).round(2)
    array([ 4.18, 33.44])
    """
    p = np.asarray(positions, dtype=np.float64)
    t = np.asarray(indices)
    if p.ndim < 2 or p.shape[-1] != 3:
        raise QuatrigError(f"expected positions of shape (..., V, 3), got {p.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
        raise QuatrigError(f"expected indices as integers of shape (T, 3), got {t.dtype} {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= p.shape[-2]):
        raise QuatrigError(f"indices must lie in 0..{p.shape[-2] - 1}")
    a, b, c = p[..., t[:, 0], :], p[..., t[:, 1], :], p[..., t[:, 2], :]
    return np.einsum("...ti,...ti->...", a, np.cross(b, c)) / 6.0
