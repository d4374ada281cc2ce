"""numba kernel of :mod:`quatrig.render.culling`, imported only on first use (numba imported the way
:mod:`quatrig._kernels` does it).  Module-level functions with explicit signatures, so that numba's on-disk
cache finds them again in a new process."""

from __future__ import annotations

import numpy as np

from ..dualquat._kernels import numba_module

nb = numba_module()
_t = nb.types
_f4 = _t.float32
_f8 = _t.float64
_i8 = _t.int64
_u4 = _t.uint32

_SIG_TASK = _t.void(
    _t.Array(_f4, 3, "C", readonly=True),  # positions (P, V, 3)
    _t.Array(_i8, 1, "C", readonly=True),  # pose of each draw (N,)
    _t.Array(_u4, 2, "C", readonly=True),  # triangles (T, 3)
    _t.Array(_f8, 3, "C", readonly=True),  # clip rows x, y, w of each draw (N, 3, 4)
    _f8,  # +1: counter-clockwise triangles face the viewer, -1: clockwise
    _f8,  # tolerance (see culling.TOLERANCE)
    _i8,  # the draw
    _t.Array(_f8, 3, "C"),  # scratch (N, V, 3): u, v, w
    _t.Array(_u4, 2, "C"),  # out (N, 3T)
    _t.Array(_i8, 1, "C"),  # counts (N,)
)


@nb.njit(_SIG_TASK, cache=True, nogil=True)
def facing_task(pos, pose, tri, rows, sign, tol, k, scratch, out, counts):
    """Draw k: its vertices to normalized device coordinates (u, v) and w, then every triangle kept unless it
    surely faces away (see :mod:`quatrig.render.culling` for the bound)."""
    p = pos[pose[k]]
    a = rows[k]
    h = scratch[k]
    for v in range(p.shape[0]):
        x, y, z = float(p[v, 0]), float(p[v, 1]), float(p[v, 2])
        cx = a[0, 0] * x + a[0, 1] * y + a[0, 2] * z + a[0, 3]
        cy = a[1, 0] * x + a[1, 1] * y + a[1, 2] * z + a[1, 3]
        cw = a[2, 0] * x + a[2, 1] * y + a[2, 2] * z + a[2, 3]
        h[v, 2] = cw
        if cw > 0.0:
            h[v, 0] = cx / cw
            h[v, 1] = cy / cw
    m = 0
    o = out[k]
    for t in range(tri.shape[0]):
        i0, i1, i2 = tri[t, 0], tri[t, 1], tri[t, 2]
        if h[i0, 2] > 0.0 and h[i1, 2] > 0.0 and h[i2, 2] > 0.0:
            u0, v0 = h[i0, 0], h[i0, 1]
            e1u, e1v = h[i1, 0] - u0, h[i1, 1] - v0
            e2u, e2v = h[i2, 0] - u0, h[i2, 1] - v0
            area = sign * (e1u * e2v - e1v * e2u)
            if area < 0.0:
                big = max(1.0, abs(u0), abs(v0), abs(h[i1, 0]), abs(h[i1, 1]), abs(h[i2, 0]), abs(h[i2, 1]))
                l1 = np.sqrt(e1u * e1u + e1v * e1v)
                l2 = np.sqrt(e2u * e2u + e2v * e2v)
                if -area > tol * big * (l1 + l2):
                    continue
        o[3 * m] = i0
        o[3 * m + 1] = i1
        o[3 * m + 2] = i2
        m += 1
    counts[k] = m


@nb.njit(_t.void(*_SIG_TASK.args[:6], *_SIG_TASK.args[7:]), parallel=True, cache=True, nogil=True)
def facing_all(pos, pose, tri, rows, sign, tol, scratch, out, counts):
    """Every draw, one task each, from prange."""
    for k in nb.prange(rows.shape[0]):
        facing_task(pos, pose, tri, rows, sign, tol, k, scratch, out, counts)
