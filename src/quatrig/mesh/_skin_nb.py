"""numba skinning kernels (LBS, DQS; float64 and float32), imported only on first use.

This module is imported lazily by :mod:`quatrig.mesh._kernels` after numba has been imported the
way :mod:`quatrig._kernels` does it (threading layer chosen).  The kernels are module-level
functions so that numba's on-disk cache finds them again in a new process (a jitted closure that
calls another dispatcher is keyed by that dispatcher's identity and recompiled every time).
Each has one explicit signature per dtype.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..dualquat._kernels import numba_module

nb = numba_module()
_t = nb.types
i8 = _t.int64
b1 = _t.boolean
j2 = _t.Array(i8, 2, "C", readonly=True)
j1 = _t.Array(i8, 1, "C", readonly=True)
_OPTS = {"cache": True, "nogil": True}


def _types(f):
    return SimpleNamespace(
        f=f,
        r4=_t.Array(f, 4, "C", readonly=True),
        r3=_t.Array(f, 3, "C", readonly=True),
        r2=_t.Array(f, 2, "C", readonly=True),
        w3=_t.Array(f, 3, "C"),
    )


def _sigs(args):
    """One void signature per dtype (float64, float32) from a function of the dtype's array types."""
    return [_t.void(*args(_types(f))) for f in (_t.float64, _t.float32)]


@nb.njit(_sigs(lambda T: (T.r4, i8, T.r2, T.r2, j2, T.r2, T.w3, T.w3, b1, i8, i8)), **_OPTS)
def lbs_task(x, fr, pos, nrm, jnt, wgt, out_p, out_n, do_n, v0, v1):
    kk = jnt.shape[1]
    for v in range(v0, v1):
        j = jnt[v, 0]
        w = wgt[v, 0]
        a00 = w * x[fr, j, 0, 0]
        a01 = w * x[fr, j, 0, 1]
        a02 = w * x[fr, j, 0, 2]
        a03 = w * x[fr, j, 0, 3]
        a10 = w * x[fr, j, 1, 0]
        a11 = w * x[fr, j, 1, 1]
        a12 = w * x[fr, j, 1, 2]
        a13 = w * x[fr, j, 1, 3]
        a20 = w * x[fr, j, 2, 0]
        a21 = w * x[fr, j, 2, 1]
        a22 = w * x[fr, j, 2, 2]
        a23 = w * x[fr, j, 2, 3]
        for k in range(1, kk):
            j = jnt[v, k]
            w = wgt[v, k]
            a00 += w * x[fr, j, 0, 0]
            a01 += w * x[fr, j, 0, 1]
            a02 += w * x[fr, j, 0, 2]
            a03 += w * x[fr, j, 0, 3]
            a10 += w * x[fr, j, 1, 0]
            a11 += w * x[fr, j, 1, 1]
            a12 += w * x[fr, j, 1, 2]
            a13 += w * x[fr, j, 1, 3]
            a20 += w * x[fr, j, 2, 0]
            a21 += w * x[fr, j, 2, 1]
            a22 += w * x[fr, j, 2, 2]
            a23 += w * x[fr, j, 2, 3]
        px, py, pz = pos[v, 0], pos[v, 1], pos[v, 2]
        out_p[fr, v, 0] = a00 * px + a01 * py + a02 * pz + a03
        out_p[fr, v, 1] = a10 * px + a11 * py + a12 * pz + a13
        out_p[fr, v, 2] = a20 * px + a21 * py + a22 * pz + a23
        if do_n:
            nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
            mx = a00 * nx + a01 * ny + a02 * nz
            my = a10 * nx + a11 * ny + a12 * nz
            mz = a20 * nx + a21 * ny + a22 * nz
            ln = np.sqrt(mx * mx + my * my + mz * mz)
            if ln > 0:
                mx /= ln
                my /= ln
                mz /= ln
            out_n[fr, v, 0] = mx
            out_n[fr, v, 1] = my
            out_n[fr, v, 2] = mz


@nb.njit(_sigs(lambda T: (T.r4, T.r2, T.r2, j2, T.r2, T.w3, T.w3, b1, i8)), parallel=True, **_OPTS)
def lbs_all(x, pos, nrm, jnt, wgt, out_p, out_n, do_n, block):
    nv = pos.shape[0]
    nblk = (nv + block - 1) // block
    for task in nb.prange(x.shape[0] * nblk):
        fr = task // nblk
        v0 = (task % nblk) * block
        lbs_task(x, fr, pos, nrm, jnt, wgt, out_p, out_n, do_n, v0, min(nv, v0 + block))


@nb.njit(_sigs(lambda T: (T.r3, i8, T.r2, T.r2, j2, T.r2, j1, T.w3, T.w3, b1, i8, i8, T.f)), **_OPTS)
def dqs_task(q, fr, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, v0, v1, one):
    nj = q.shape[1]
    kk = jnt.shape[1]
    sign = np.empty((nj, nj), dtype=q.dtype)
    for a in range(nj):
        for b in range(a, nj):
            d = q[fr, a, 0] * q[fr, b, 0] + q[fr, a, 1] * q[fr, b, 1] + q[fr, a, 2] * q[fr, b, 2]
            d += q[fr, a, 3] * q[fr, b, 3]
            s = -one if d < 0 else one
            sign[a, b] = s
            sign[b, a] = s
    two = one + one
    for v in range(v0, v1):
        jp = jnt[v, piv[v]]
        j = jnt[v, 0]
        w = wgt[v, 0] * sign[jp, j]
        b0 = w * q[fr, j, 0]
        b1_ = w * q[fr, j, 1]
        b2 = w * q[fr, j, 2]
        b3 = w * q[fr, j, 3]
        b4 = w * q[fr, j, 4]
        b5 = w * q[fr, j, 5]
        b6 = w * q[fr, j, 6]
        b7 = w * q[fr, j, 7]
        for k in range(1, kk):
            j = jnt[v, k]
            w = wgt[v, k] * sign[jp, j]
            b0 += w * q[fr, j, 0]
            b1_ += w * q[fr, j, 1]
            b2 += w * q[fr, j, 2]
            b3 += w * q[fr, j, 3]
            b4 += w * q[fr, j, 4]
            b5 += w * q[fr, j, 5]
            b6 += w * q[fr, j, 6]
            b7 += w * q[fr, j, 7]
        inv = one / np.sqrt(b0 * b0 + b1_ * b1_ + b2 * b2 + b3 * b3)
        rw, rx, ry, rz = b0 * inv, b1_ * inv, b2 * inv, b3 * inv
        dw, dx, dy, dz = b4 * inv, b5 * inv, b6 * inv, b7 * inv
        px, py, pz = pos[v, 0], pos[v, 1], pos[v, 2]
        # c = r⃗ × p + rw p ; p' = p + 2 r⃗ × c + 2 (rw d⃗ − dw r⃗ + r⃗ × d⃗)
        cx = ry * pz - rz * py + rw * px
        cy = rz * px - rx * pz + rw * py
        cz = rx * py - ry * px + rw * pz
        tx = rw * dx - dw * rx + (ry * dz - rz * dy)
        ty = rw * dy - dw * ry + (rz * dx - rx * dz)
        tz = rw * dz - dw * rz + (rx * dy - ry * dx)
        out_p[fr, v, 0] = px + two * (ry * cz - rz * cy) + two * tx
        out_p[fr, v, 1] = py + two * (rz * cx - rx * cz) + two * ty
        out_p[fr, v, 2] = pz + two * (rx * cy - ry * cx) + two * tz
        if do_n:
            nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
            cx = ry * nz - rz * ny + rw * nx
            cy = rz * nx - rx * nz + rw * ny
            cz = rx * ny - ry * nx + rw * nz
            mx = nx + two * (ry * cz - rz * cy)
            my = ny + two * (rz * cx - rx * cz)
            mz = nz + two * (rx * cy - ry * cx)
            ln = np.sqrt(mx * mx + my * my + mz * mz)
            if ln > 0:
                mx /= ln
                my /= ln
                mz /= ln
            out_n[fr, v, 0] = mx
            out_n[fr, v, 1] = my
            out_n[fr, v, 2] = mz


@nb.njit(_sigs(lambda T: (T.r3, T.r2, T.r2, j2, T.r2, j1, T.w3, T.w3, b1, i8, T.f)), parallel=True, **_OPTS)
def dqs_all(q, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, block, one):
    nv = pos.shape[0]
    nblk = (nv + block - 1) // block
    for task in nb.prange(q.shape[0] * nblk):
        fr = task // nblk
        v0 = (task % nblk) * block
        dqs_task(q, fr, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, v0, min(nv, v0 + block), one)
