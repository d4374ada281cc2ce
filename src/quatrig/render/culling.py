"""Back-face culling on the CPU: the triangles of skinned vertices the GPU would not cull, per draw.

A software renderer (llvmpipe) runs its vertex shaders, clipping and triangle set-up on one thread, and pays
for every submitted triangle, culled or not.  When the CPU has the skinned vertices anyway (see
:attr:`~quatrig.render.skinned.SkinnedMeshDrawer.cpu_skinning`), dropping the triangles that face away before
submitting them halves that work (about half of a closed mesh faces away) and leaves the picture unchanged:
the test is OpenGL's own, made in float64 from the same vertices.

For a draw with clip-space rows x, y, w (rows 0, 1 and 3 of ``view_proj · model``), vertex i goes to
(xᵢ, yᵢ, wᵢ). A triangle with every wᵢ > 0 faces the viewer when its signed area A in normalized device
coordinates (uᵢ, vᵢ) = (xᵢ, yᵢ) / wᵢ, times s, is positive (s = +1 when counter-clockwise triangles are
front faces, -1 when clockwise): OpenGL's rule, in window coordinates, which differ from these by a positive
scale. A triangle is dropped only when s·A < -TOLERANCE·M·(|e₁| + |e₂|), with e₁, e₂ its edges from vertex 0
and M = max(1, |uᵢ|, |vᵢ|): far beyond what float32 rounding of the coordinates (~6·10⁻⁸·M each) can move
the area. Nearly edge-on triangles and triangles reaching behind the eye are kept, and OpenGL decides them as
before, so the picture is the same.
"""

from __future__ import annotations

import numpy as np

from ..errors import RenderError
from ..quat._validate import check_out

__all__ = ["front_triangles", "clip_rows", "TOLERANCE", "NUMBA_TRIANGLES"]

#: a back face is dropped when its signed area is below -TOLERANCE·M·(|e₁| + |e₂|) (module notes): ~1,600
#: times the float32 rounding of its coordinates; what stays is near edge-on, for OpenGL to decide
TOLERANCE = 1e-4
#: triangles × draws from which the numba kernel runs (measured here: 4,672 triangles, one draw, numpy 2.8 ms,
#: numba 0.08 ms; 20 draws 65 ms and 0.9 ms)
NUMBA_TRIANGLES = 256


def clip_rows(view_proj, models) -> np.ndarray:
    """(N, 3, 4) rows x, y and w of ``view_proj`` (4, 4) · ``models`` (N, 4, 4): what the front test needs."""
    m = np.asarray(view_proj, dtype=np.float64) @ np.asarray(models, dtype=np.float64)
    return np.ascontiguousarray(m[..., [0, 1, 3], :])


def front_triangles(positions, pose, triangles, rows, ccw: bool = True, out=None, counts=None, work=None):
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
        Draw k's kept triangles go to ``out[k, :3 * counts[k]]`` (C-contiguous).
    counts : (N,) int64 array, optional
    work : (N, V, 3) float64 array, optional
        Scratch for the numba path (each draw's projected vertices), to reuse from call to call.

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
    if pos.ndim != 3 or pos.shape[2] != 3:
        raise RenderError(f"expected positions of shape (P, V, 3), got {pos.shape}")
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise RenderError(f"expected triangles of shape (T, 3), got {tri.shape}")
    if rows.ndim != 3 or rows.shape[1:] != (3, 4):
        raise RenderError(f"expected rows of shape (N, 3, 4), got {rows.shape}")
    n, t = len(rows), len(tri)
    if pose.shape != (n,):
        raise RenderError(f"expected pose of shape ({n},), one per row, got {pose.shape}")
    if n and (pose.min() < 0 or pose.max() >= len(pos)):
        raise RenderError(f"pose must index the {len(pos)} poses, got {pose.min()} … {pose.max()}")
    if t and int(tri.max()) >= pos.shape[1]:
        raise RenderError(f"triangles refer to vertex {int(tri.max())} of {pos.shape[1]}")
    out = np.empty((n, 3 * t), np.uint32) if out is None else check_out(out, "out", (n, 3 * t), np.uint32, RenderError)
    counts = np.empty(n, np.int64) if counts is None else check_out(counts, "counts", (n,), np.int64, RenderError)
    if work is not None:
        check_out(work, "work", (n, pos.shape[1], 3), np.float64, RenderError)
    from .. import _kernels

    sign = 1.0 if ccw else -1.0
    if n * t >= NUMBA_TRIANGLES and _kernels.numba_enabled():
        _front_nb(pos, pose, tri, rows, sign, out, counts, work)
    else:
        _front_np(pos, pose, tri, rows, sign, out, counts)
    return out, counts


def _front_nb(pos, pose, tri, rows, sign: float, out, counts, work=None) -> None:
    """The numba path: a task per draw (its vertices to normalized device coordinates, then its triangles)."""
    from . import _cull_nb

    work = np.empty((len(rows), pos.shape[1], 3)) if work is None else work
    _cull_nb.facing_all(pos, pose, tri, rows, sign, TOLERANCE, work, out, counts)


def _front_np(pos, pose, tri, rows, sign: float, out, counts) -> None:
    """The numpy path, the same test."""
    h = np.einsum("nab,nvb->nva", rows[..., :3], pos[pose].astype(np.float64)) + rows[:, None, :, 3]
    w = h[..., 2]
    ahead = w > 0
    uv = h[..., :2] / np.where(ahead, w, 1.0)[..., None]
    t = tri.astype(np.int64)
    p0, p1, p2 = uv[:, t[:, 0]], uv[:, t[:, 1]], uv[:, t[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    area = sign * (e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0])
    big = np.maximum(1.0, np.abs(np.stack([p0, p1, p2], axis=-1)).max(axis=(-1, -2)))
    bound = TOLERANCE * big * (np.linalg.norm(e1, axis=-1) + np.linalg.norm(e2, axis=-1))
    away = np.all(ahead[:, t], axis=2) & (area < 0) & (-area > bound)
    for k in range(len(rows)):  # a loop over draws (characters), not triangles
        kept = tri[~away[k]]
        counts[k] = len(kept)
        out[k, : 3 * len(kept)] = kept.reshape(-1)
