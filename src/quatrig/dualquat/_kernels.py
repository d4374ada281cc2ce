"""Dual-quaternion kernels (product, point transform, blend): a numpy path and a numba path, same answers.

numba is reached only through :mod:`quatrig._kernels` (its threading-layer choice), on the
first call with at least :data:`quatrig._kernels.NUMBA_THRESHOLD` blends.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as _core

__all__ = [
    "numba_module",
    "blend",
    "blend_np",
    "blend_nb",
    "mul",
    "mul_np",
    "mul_nb",
    "transform_points",
    "transform_points_np",
    "transform_points_nb",
]

_state: dict = {}


def numba_module():
    """The numba module, imported the way :func:`quatrig._kernels.kernel` does (threading layer chosen)."""
    if "numba" not in _state:
        _core.kernel("mul")  # imports numba and picks the threading layer (cached kernel: cheap)
        _state["numba"] = _core._state["numba"]
    return _state["numba"]


def blend_np(dq: np.ndarray, w: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """Σ sᵢ wᵢ q̂ᵢ with sᵢ = sign(r_pivot · rᵢ) (+1 on 0); dq (..., N, 8), w (..., N), pivot (...)."""
    rp = np.take_along_axis(dq[..., :4], pivot[..., None, None], axis=-2)
    dots = np.einsum("...ni,...ni->...n", dq[..., :4], np.broadcast_to(rp, dq[..., :4].shape))
    s = np.where(dots < 0, -1.0, 1.0)
    return np.einsum("...n,...ni->...i", s * w, dq)


def _build_blend(nb):
    t = nb.types
    f8 = t.float64
    r3 = t.Array(f8, 3, "C", readonly=True)
    r2 = t.Array(f8, 2, "C", readonly=True)
    i1 = t.Array(t.int64, 1, "C", readonly=True)
    w2 = t.Array(f8, 2, "C")

    @nb.njit(t.void(r3, r2, i1, w2), parallel=True, cache=True, nogil=True)
    def blend_nb(dq, w, pivot, out):
        m, n = w.shape
        for i in nb.prange(m):
            p = pivot[i]
            acc0 = acc1 = acc2 = acc3 = acc4 = acc5 = acc6 = acc7 = 0.0
            for k in range(n):
                d = dq[i, p, 0] * dq[i, k, 0] + dq[i, p, 1] * dq[i, k, 1] + dq[i, p, 2] * dq[i, k, 2]
                d += dq[i, p, 3] * dq[i, k, 3]
                s = -w[i, k] if d < 0.0 else w[i, k]
                acc0 += s * dq[i, k, 0]
                acc1 += s * dq[i, k, 1]
                acc2 += s * dq[i, k, 2]
                acc3 += s * dq[i, k, 3]
                acc4 += s * dq[i, k, 4]
                acc5 += s * dq[i, k, 5]
                acc6 += s * dq[i, k, 6]
                acc7 += s * dq[i, k, 7]
            out[i, 0] = acc0
            out[i, 1] = acc1
            out[i, 2] = acc2
            out[i, 3] = acc3
            out[i, 4] = acc4
            out[i, 5] = acc5
            out[i, 6] = acc6
            out[i, 7] = acc7

    return blend_nb


def blend_nb(dq: np.ndarray, w: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """The numba path of :func:`blend_np` (same answers up to summation order, which is the same)."""
    if "blend" not in _state:
        _state["blend"] = _build_blend(numba_module())
    lead = w.shape[:-1]
    n = w.shape[-1]
    m = int(np.prod(lead, dtype=np.int64))
    out = np.empty((m, 8))
    _state["blend"](
        np.ascontiguousarray(dq.reshape(m, n, 8)),
        np.ascontiguousarray(w.reshape(m, n)),
        np.ascontiguousarray(pivot.reshape(m)),
        out,
    )
    return out.reshape(lead + (8,))


def blend(dq: np.ndarray, w: np.ndarray, pivot: np.ndarray) -> np.ndarray:
    """Unnormalized sign-aligned blend; numba for ≥ NUMBA_THRESHOLD blends, numpy below."""
    m = int(np.prod(w.shape[:-1], dtype=np.int64))
    if m >= _core.NUMBA_THRESHOLD and _core.numba_enabled():
        return blend_nb(dq, w, pivot)
    return blend_np(dq, w, pivot)


# ----------------------------------------------------------------------------- product and point transform
def _qmul_np(a, b):
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    return np.stack([w, x, y, z], axis=-1)


def mul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(a_r b_r, a_r b_d + a_d b_r) of broadcast (..., 8) arrays, numpy."""
    ar, ad, br, bd = a[..., :4], a[..., 4:], b[..., :4], b[..., 4:]
    return np.concatenate([_qmul_np(ar, br), _qmul_np(ar, bd) + _qmul_np(ad, br)], axis=-1)


def _cross(a, b):
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)  # fmt: skip


def transform_points_np(dq: np.ndarray, p: np.ndarray) -> np.ndarray:
    """p + 2 r⃗ × (r⃗ × p + r_w p) + 2 (r_w d⃗ − d_w r⃗ + r⃗ × d⃗) for unit dq, numpy."""
    rw, rv, dw, dv = dq[..., :1], dq[..., 1:4], dq[..., 4:5], dq[..., 5:]
    return p + 2.0 * _cross(rv, _cross(rv, p) + rw * p) + 2.0 * (rw * dv - dw * rv + _cross(rv, dv))


def _build_mul(nb):
    t = nb.types
    r2 = t.Array(t.float64, 2, "A", readonly=True)
    w2 = t.Array(t.float64, 2, "C")

    @nb.njit(t.void(r2, r2, w2), parallel=True, cache=True, nogil=True)
    def mul_nb(a, b, out):
        for i in nb.prange(out.shape[0]):
            aw, ax, ay, az = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            ew, ex, ey, ez = a[i, 4], a[i, 5], a[i, 6], a[i, 7]
            bw, bx, by, bz = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
            fw, fx, fy, fz = b[i, 4], b[i, 5], b[i, 6], b[i, 7]
            out[i, 0] = aw * bw - ax * bx - ay * by - az * bz
            out[i, 1] = aw * bx + ax * bw + ay * bz - az * by
            out[i, 2] = aw * by - ax * bz + ay * bw + az * bx
            out[i, 3] = aw * bz + ax * by - ay * bx + az * bw
            out[i, 4] = (aw * fw - ax * fx - ay * fy - az * fz) + (ew * bw - ex * bx - ey * by - ez * bz)
            out[i, 5] = (aw * fx + ax * fw + ay * fz - az * fy) + (ew * bx + ex * bw + ey * bz - ez * by)
            out[i, 6] = (aw * fy - ax * fz + ay * fw + az * fx) + (ew * by - ex * bz + ey * bw + ez * bx)
            out[i, 7] = (aw * fz + ax * fy - ay * fx + az * fw) + (ew * bz + ex * by - ey * bx + ez * bw)

    return mul_nb


def _build_points(nb):
    t = nb.types
    r2 = t.Array(t.float64, 2, "A", readonly=True)
    w2 = t.Array(t.float64, 2, "C")

    @nb.njit(t.void(r2, r2, w2), parallel=True, cache=True, nogil=True)
    def points_nb(dq, p, out):
        for i in nb.prange(out.shape[0]):
            rw, rx, ry, rz = dq[i, 0], dq[i, 1], dq[i, 2], dq[i, 3]
            dw, dx, dy, dz = dq[i, 4], dq[i, 5], dq[i, 6], dq[i, 7]
            px, py, pz = p[i, 0], p[i, 1], p[i, 2]
            cx = (ry * pz - rz * py) + rw * px
            cy = (rz * px - rx * pz) + rw * py
            cz = (rx * py - ry * px) + rw * pz
            out[i, 0] = px + 2.0 * (ry * cz - rz * cy) + 2.0 * (rw * dx - dw * rx + (ry * dz - rz * dy))
            out[i, 1] = py + 2.0 * (rz * cx - rx * cz) + 2.0 * (rw * dy - dw * ry + (rz * dx - rx * dz))
            out[i, 2] = pz + 2.0 * (rx * cy - ry * cx) + 2.0 * (rw * dz - dw * rz + (rx * dy - ry * dx))

    return points_nb


def _rows(x: np.ndarray, lead: tuple, width: int) -> np.ndarray:
    return np.broadcast_to(x, lead + (width,)).reshape(-1, width)


def mul_nb(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The numba path of :func:`mul_np`."""
    if "mul" not in _state:
        _state["mul"] = _build_mul(numba_module())
    lead = np.broadcast_shapes(a.shape[:-1], b.shape[:-1])
    out = np.empty((int(np.prod(lead, dtype=np.int64)), 8))
    _state["mul"](_rows(a, lead, 8), _rows(b, lead, 8), out)
    return out.reshape(lead + (8,))


def transform_points_nb(dq: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The numba path of :func:`transform_points_np`."""
    if "points" not in _state:
        _state["points"] = _build_points(numba_module())
    lead = np.broadcast_shapes(dq.shape[:-1], p.shape[:-1])
    out = np.empty((int(np.prod(lead, dtype=np.int64)), 3))
    _state["points"](_rows(dq, lead, 8), _rows(p, lead, 3), out)
    return out.reshape(lead + (3,))


def _large(*shapes) -> bool:
    n = int(np.prod(np.broadcast_shapes(*shapes), dtype=np.int64))
    return n >= _core.NUMBA_THRESHOLD and _core.numba_enabled()


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dual-quaternion product of validated (..., 8) arrays: numba for ≥ NUMBA_THRESHOLD products."""
    if _large(a.shape[:-1], b.shape[:-1]):
        return mul_nb(a, b)
    return mul_np(a, b)


def transform_points(dq: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Points through validated unit (..., 8) dual quaternions: numba for ≥ NUMBA_THRESHOLD points."""
    if _large(dq.shape[:-1], p.shape[:-1]):
        return transform_points_nb(dq, p)
    return transform_points_np(dq, p)
