"""numba kernel of :mod:`quatrig.render.culling`, imported only on first use (numba imported the way
:mod:`quatrig._kernels` does it).  Module-level functions with explicit signatures, so that numba's on-disk
cache finds them again in a new process."""

from __future__ import annotations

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
    _f8,  # relative tolerance²
    _i8,  # the draw
    _t.Array(_f8, 3, "C"),  # scratch (N, V, 3)
    _t.Array(_u4, 2, "C"),  # out (N, 3T)
    _t.Array(_i8, 1, "C"),  # counts (N,)
)


@nb.njit(_SIG_TASK, cache=True, nogil=True)
def facing_task(pos, pose, tri, rows, sign, tol2, k, scratch, out, counts):
    """Draw k: its vertices to (x, y, w) clip coordinates, then every triangle kept unless it surely faces away."""
    p = pos[pose[k]]
    a = rows[k]
    h = scratch[k]
    for v in range(p.shape[0]):
        x, y, z = float(p[v, 0]), float(p[v, 1]), float(p[v, 2])
        for r in range(3):
            h[v, r] = a[r, 0] * x + a[r, 1] * y + a[r, 2] * z + a[r, 3]
    m = 0
    o = out[k]
    for t in range(tri.shape[0]):
        i0, i1, i2 = tri[t, 0], tri[t, 1], tri[t, 2]
        x0, y0, w0 = h[i0, 0], h[i0, 1], h[i0, 2]
        x1, y1, w1 = h[i1, 0], h[i1, 1], h[i1, 2]
        x2, y2, w2 = h[i2, 0], h[i2, 1], h[i2, 2]
        if w0 > 0.0 and w1 > 0.0 and w2 > 0.0:
            det = sign * (x0 * (y1 * w2 - w1 * y2) - y0 * (x1 * w2 - w1 * x2) + w0 * (x1 * y2 - y1 * x2))
            if det < 0.0:
                n0 = x0 * x0 + y0 * y0 + w0 * w0
                n1 = x1 * x1 + y1 * y1 + w1 * w1
                n2 = x2 * x2 + y2 * y2 + w2 * w2
                if det * det > tol2 * n0 * n1 * n2:
                    continue
        o[3 * m] = i0
        o[3 * m + 1] = i1
        o[3 * m + 2] = i2
        m += 1
    counts[k] = m


@nb.njit(_t.void(*_SIG_TASK.args[:6], *_SIG_TASK.args[7:]), parallel=True, cache=True, nogil=True)
def facing_all(pos, pose, tri, rows, sign, tol2, scratch, out, counts):
    """Every draw, one task each, from prange."""
    for k in nb.prange(rows.shape[0]):
        facing_task(pos, pose, tri, rows, sign, tol2, k, scratch, out, counts)
