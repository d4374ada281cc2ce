"""Back-face culling on the CPU: the triangles of skinned vertices the GPU would not cull, per draw.

A software renderer (llvmpipe) runs its vertex shaders, clipping and triangle set-up on one thread, and pays
for every submitted triangle, culled or not.  When the CPU has the skinned vertices anyway (see
:attr:`~quatrig.render.skinned.SkinnedMeshDrawer.cpu_skinning`), dropping the triangles that face away before
submitting them halves that work (about half of a closed mesh faces away) and leaves the picture unchanged:
the test is OpenGL's own, made in homogeneous clip coordinates.

For a draw with clip-space rows x, y, w (rows 0, 1 and 3 of ``view_proj · model``), vertex i goes to
hᵢ = (xᵢ, yᵢ, wᵢ) and a triangle with every wᵢ > 0 faces the viewer when s·det[h₀ h₁ h₂] > 0 (s = +1 when
counter-clockwise triangles are front faces, -1 when clockwise): the determinant has the sign of the
triangle's signed area in normalized device coordinates (Olano and Greer, "Triangle scan conversion using 2D
homogeneous coordinates", 1997).  A triangle is dropped only when that sign is surely negative (|det| above
a relative tolerance): near edge-on triangles and triangles reaching behind the eye are kept, and OpenGL
decides them as before.
"""

from __future__ import annotations

import numpy as np

__all__ = ["front_triangles", "clip_rows", "TOLERANCE", "NUMBA_TRIANGLES"]

#: |det[h₀ h₁ h₂]| ≤ TOLERANCE·|h₀||h₁||h₂| counts as edge-on: kept, for OpenGL to decide
TOLERANCE = 1e-6
#: triangles × draws from which the numba kernel runs (measured here: 4,672 triangles, one draw, numpy 2.8 ms,
#: numba 0.08 ms; 20 draws 65 ms and 0.9 ms)
NUMBA_TRIANGLES = 256


def clip_rows(view_proj, models) -> np.ndarray:
    """(N, 3, 4) rows x, y and w of ``view_proj`` (4, 4) · ``models`` (N, 4, 4): what the front test needs."""
    m = np.asarray(view_proj, dtype=np.float64) @ np.asarray(models, dtype=np.float64)
    return np.ascontiguousarray(m[..., [0, 1, 3], :])


def front_triangles(positions, pose, triangles, rows, ccw: bool = True, out=None, counts=None):
    """The triangles each draw may show: those OpenGL would not cull as back faces.

    Parameters
    ----------
    positions : (P, V, 3) float32 array
        Vertices of P poses (model space).
    pose : (N,) int array
        The pose each of the N draws shows.
    triangles : (T, 3) uint32 array
        Vertex indices.
    rows : (N, 3, 4) float64 array
        Clip rows x, y, w of each draw (:func:`clip_rows`).
    ccw : bool
        Counter-clockwise triangles (in window coordinates) are front faces (OpenGL's default).
    out : (N, 3T) uint32 array, optional
        Draw k's kept triangles go to ``out[k, :3 * counts[k]]``.
    counts : (N,) int64 array, optional

    Returns
    -------
    out : (N, 3T) uint32 ndarray, counts : (N,) int64 ndarray
        In each draw's row, its kept triangles in their order.

    Examples
    --------
    A triangle in front of the eye, counter-clockwise on screen; the same mirrored (clockwise: a back face);
    and the same behind the eye (reaching behind it: kept, for OpenGL to clip):

    >>> from quatrig.render.camera import perspective
    >>> tri = np.array([[0, 1, 2]], np.uint32)
    >>> pos = np.array([[[0, 0, -3], [1, 0, -3], [0, 1, -3]]], np.float32)
    >>> models = np.stack([np.eye(4), np.diag([-1.0, 1, 1, 1]), np.diag([-1.0, 1, -1, 1])])
    >>> out, counts = front_triangles(pos, [0, 0, 0], tri, clip_rows(perspective(1.0, 1.0, 0.1, 10), models))
    >>> counts.tolist(), out[0].tolist()
    ([1, 0, 1], [0, 1, 2])
    """
    pos = np.ascontiguousarray(positions, dtype=np.float32)
    pose = np.ascontiguousarray(pose, dtype=np.int64)
    tri = np.ascontiguousarray(triangles, dtype=np.uint32)
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    n, t = len(rows), len(tri)
    out = np.empty((n, 3 * t), np.uint32) if out is None else out
    counts = np.empty(n, np.int64) if counts is None else counts
    from .. import _kernels

    run = _front_nb if n * t >= NUMBA_TRIANGLES and _kernels.numba_enabled() else _front_np
    run(pos, pose, tri, rows, 1.0 if ccw else -1.0, out, counts)
    return out, counts


def _front_nb(pos, pose, tri, rows, sign: float, out, counts) -> None:
    """The numba path: a task per draw (its vertices to clip rows, then its triangles)."""
    from . import _cull_nb

    scratch = np.empty((len(rows), pos.shape[1], 3))
    _cull_nb.facing_all(pos, pose, tri, rows, sign, TOLERANCE**2, scratch, out, counts)


def _front_np(pos, pose, tri, rows, sign: float, out, counts) -> None:
    """The numpy path, the same test."""
    h = np.einsum("nab,nvb->nva", rows[..., :3], pos[pose].astype(np.float64)) + rows[:, None, :, 3]
    g = h[:, tri.astype(np.int64)]  # (N, T, 3 vertices, x y w)
    det = sign * np.linalg.det(g)
    norms = np.prod(np.einsum("ntvi,ntvi->ntv", g, g), axis=2)
    away = np.all(g[..., 2] > 0, axis=2) & (det < 0) & (det * det > TOLERANCE**2 * norms)
    for k in range(len(rows)):  # a loop over draws (characters), not triangles
        kept = tri[~away[k]]
        counts[k] = len(kept)
        out[k, : 3 * len(kept)] = kept.reshape(-1)
