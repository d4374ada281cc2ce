"""numba skinning kernels (LBS, DQS; float64 and float32), imported only on first use.

This module is imported lazily by :mod:`quatrig.mesh._kernels` after numba has been imported the
way :mod:`quatrig._kernels` does it (threading layer chosen).  The kernels are module-level
functions so that numba's on-disk cache finds them again in a new process (a jitted closure that
calls another dispatcher is keyed by that dispatcher's identity and recompiled every time).
Each has one explicit signature per dtype.

Measured on this machine (2 cores, A/B in one process): LBS as a sum of per-influence transforms
of the weighted vertex, Σ Xᵢ [wᵢ v; wᵢ], ran 1.5× faster than blending the 3×4 matrices first and
1.3× faster than Σ wᵢ (Xᵢ v) unrolled by 4 (see ``_LBS_OPTS``);
fastmath contract+reassoc gave DQS 1.6×.  DQS influence counts that are multiples of 4 (glTF's sets)
take an unrolled path, others a plain loop.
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
#: FMA contraction and reassociation of the influence sums (measured 1.5–1.8× here); IEEE sqrt, division
#: and NaN handling are kept, so answers differ from the numpy path by rounding only
_OPTS = {"cache": True, "nogil": True, "fastmath": {"contract", "reassoc", "nsz"}}
#: LBS: FMA contraction only.  Measured here (10,000 vertices × 4 influences, 1,000 frames, 2 threads, one A/B
#: script; bench_skin's own rows are in benchmarks/README.md, "Round 7"): the weight multiplied into the vertex
#: first (Σ Xᵢ [wᵢ v; wᵢ]) with contraction alone, 153 / 165 M vertex-frames/s (float64 / float32 out); the same
#: with reassociation too, 158 / 143 (LLVM then packed float32 scalars into vectors one by one); the transform
#: of v first (Σ wᵢ (Xᵢ v), unrolled by 4) with reassociation, 122 / 120.  In lbs_all: 161 / 159 (bench_skin)
_LBS_OPTS = {"cache": True, "nogil": True, "fastmath": {"contract"}}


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


@nb.njit(_sigs(lambda T: (T.r4, i8, T.r2, j2, T.r2, T.w3, i8, i8, T.f)), **_LBS_OPTS)
def lbs_normals(x, fr, nrm, jnt, wgt, out_n, v0, v1, one):
    """Normals of vertices v0 … v1 of frame fr: n' = normalize(Σ Rᵢ (wᵢ n)) (a zero sum stays zero)."""
    xf = x[fr]
    kk = jnt.shape[1]
    zero = one - one
    for v in range(v0, v1):
        nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
        mx = my = mz = zero
        for k in range(kk):
            j = jnt[v, k]
            w = wgt[v, k]
            qx, qy, qz = w * nx, w * ny, w * nz
            mx += xf[j, 0, 0] * qx + xf[j, 0, 1] * qy + xf[j, 0, 2] * qz
            my += xf[j, 1, 0] * qx + xf[j, 1, 1] * qy + xf[j, 1, 2] * qz
            mz += xf[j, 2, 0] * qx + xf[j, 2, 1] * qy + xf[j, 2, 2] * qz
        ln = np.sqrt(mx * mx + my * my + mz * mz)
        if ln > zero:
            mx /= ln
            my /= ln
            mz /= ln
        out_n[fr, v, 0] = mx
        out_n[fr, v, 1] = my
        out_n[fr, v, 2] = mz


@nb.njit(_sigs(lambda T: (T.r4, i8, T.r2, T.r2, j2, T.r2, T.w3, T.w3, b1, i8, i8, T.f)), **_LBS_OPTS)
def lbs_task(x, fr, pos, nrm, jnt, wgt, out_p, out_n, do_n, v0, v1, one):
    """Vertices v0 … v1 of frame fr: v' = Σ Xᵢ [wᵢ v; wᵢ], n' = normalize(Σ Rᵢ (wᵢ n))."""
    xf = x[fr]
    kk = jnt.shape[1]
    for v in range(v0, v1):
        px, py, pz = pos[v, 0], pos[v, 1], pos[v, 2]
        o0 = px - px  # 0 (px is finite: validated); a zero from outside the loop: float32 ~9 % slower here
        o1 = o2 = o0
        for k in range(kk):
            j = jnt[v, k]
            w = wgt[v, k]
            qx, qy, qz = w * px, w * py, w * pz
            o0 += xf[j, 0, 0] * qx + xf[j, 0, 1] * qy + xf[j, 0, 2] * qz + w * xf[j, 0, 3]
            o1 += xf[j, 1, 0] * qx + xf[j, 1, 1] * qy + xf[j, 1, 2] * qz + w * xf[j, 1, 3]
            o2 += xf[j, 2, 0] * qx + xf[j, 2, 1] * qy + xf[j, 2, 2] * qz + w * xf[j, 2, 3]
        out_p[fr, v, 0] = o0
        out_p[fr, v, 1] = o1
        out_p[fr, v, 2] = o2
    if do_n:
        lbs_normals(x, fr, nrm, jnt, wgt, out_n, v0, v1, one)


@nb.njit(_sigs(lambda T: (T.r4, T.r2, T.r2, j2, T.r2, T.w3, T.w3, b1, i8, T.f)), parallel=True, **_LBS_OPTS)
def lbs_all(x, pos, nrm, jnt, wgt, out_p, out_n, do_n, block, one):
    """Every frame of x (F, J, 3, 4), from prange: a task per frame when ``block`` covers every vertex (its
    loop written out here, as :func:`lbs_task`'s: measured 1.25× faster than calling it), else a task per
    (frame, block of vertices)."""
    nv = pos.shape[0]
    kk = jnt.shape[1]
    if block >= nv:
        for fr in nb.prange(x.shape[0]):
            xf = x[fr]
            for v in range(nv):
                px, py, pz = pos[v, 0], pos[v, 1], pos[v, 2]
                o0 = px - px
                o1 = o2 = o0
                for k in range(kk):
                    j = jnt[v, k]
                    w = wgt[v, k]
                    qx, qy, qz = w * px, w * py, w * pz
                    o0 += xf[j, 0, 0] * qx + xf[j, 0, 1] * qy + xf[j, 0, 2] * qz + w * xf[j, 0, 3]
                    o1 += xf[j, 1, 0] * qx + xf[j, 1, 1] * qy + xf[j, 1, 2] * qz + w * xf[j, 1, 3]
                    o2 += xf[j, 2, 0] * qx + xf[j, 2, 1] * qy + xf[j, 2, 2] * qz + w * xf[j, 2, 3]
                out_p[fr, v, 0] = o0
                out_p[fr, v, 1] = o1
                out_p[fr, v, 2] = o2
            if do_n:
                lbs_normals(x, fr, nrm, jnt, wgt, out_n, 0, nv, one)
        return
    nblk = (nv + block - 1) // block
    for task in nb.prange(x.shape[0] * nblk):
        fr = task // nblk
        v0 = (task % nblk) * block
        lbs_task(x, fr, pos, nrm, jnt, wgt, out_p, out_n, do_n, v0, min(nv, v0 + block), one)


@nb.njit(_sigs(lambda T: (T.r3, i8, T.r2, T.r2, j2, T.r2, j1, T.w3, T.w3, b1, i8, i8, T.f)), **_OPTS)
def dqs_task(q, fr, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, v0, v1, one):
    """Vertices v0 … v1 of frame fr: b = Σ sᵢ wᵢ q̂ᵢ (signs from a joint × joint table), v' = R v + t."""
    qf = q[fr]
    nj = qf.shape[0]
    kk = jnt.shape[1]
    zero = one - one
    two = one + one
    by4 = kk % 4 == 0
    sign = np.empty((nj, nj), dtype=q.dtype)
    for a in range(nj):
        for b in range(a, nj):
            d = qf[a, 0] * qf[b, 0] + qf[a, 1] * qf[b, 1] + qf[a, 2] * qf[b, 2] + qf[a, 3] * qf[b, 3]
            s = -one if d < zero else one
            sign[a, b] = s
            sign[b, a] = s
    for v in range(v0, v1):
        jp = jnt[v, piv[v]]
        b0 = b1_ = b2 = b3 = b4 = b5 = b6 = b7 = zero
        if by4:
            for g in range(0, kk, 4):
                for k in range(g, g + 4):
                    j = jnt[v, k]
                    w = wgt[v, k] * sign[jp, j]
                    b0 += w * qf[j, 0]
                    b1_ += w * qf[j, 1]
                    b2 += w * qf[j, 2]
                    b3 += w * qf[j, 3]
                    b4 += w * qf[j, 4]
                    b5 += w * qf[j, 5]
                    b6 += w * qf[j, 6]
                    b7 += w * qf[j, 7]
        else:
            for k in range(kk):
                j = jnt[v, k]
                w = wgt[v, k] * sign[jp, j]
                b0 += w * qf[j, 0]
                b1_ += w * qf[j, 1]
                b2 += w * qf[j, 2]
                b3 += w * qf[j, 3]
                b4 += w * qf[j, 4]
                b5 += w * qf[j, 5]
                b6 += w * qf[j, 6]
                b7 += w * qf[j, 7]
        inv = one / np.sqrt(b0 * b0 + b1_ * b1_ + b2 * b2 + b3 * b3)
        rw, rx, ry, rz = b0 * inv, b1_ * inv, b2 * inv, b3 * inv
        dw, dx, dy, dz = b4 * inv, b5 * inv, b6 * inv, b7 * inv
        px, py, pz = pos[v, 0], pos[v, 1], pos[v, 2]
        # c = r⃗ × p + rw p ; p' = p + 2 (r⃗ × c + rw d⃗ − dw r⃗ + r⃗ × d⃗)
        cx = ry * pz - rz * py + rw * px
        cy = rz * px - rx * pz + rw * py
        cz = rx * py - ry * px + rw * pz
        tx = rw * dx - dw * rx + (ry * dz - rz * dy)
        ty = rw * dy - dw * ry + (rz * dx - rx * dz)
        tz = rw * dz - dw * rz + (rx * dy - ry * dx)
        out_p[fr, v, 0] = px + two * ((ry * cz - rz * cy) + tx)
        out_p[fr, v, 1] = py + two * ((rz * cx - rx * cz) + ty)
        out_p[fr, v, 2] = pz + two * ((rx * cy - ry * cx) + tz)
        if do_n:
            nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
            cx = ry * nz - rz * ny + rw * nx
            cy = rz * nx - rx * nz + rw * ny
            cz = rx * ny - ry * nx + rw * nz
            mx = nx + two * (ry * cz - rz * cy)
            my = ny + two * (rz * cx - rx * cz)
            mz = nz + two * (rx * cy - ry * cx)
            ln = np.sqrt(mx * mx + my * my + mz * mz)
            if ln > zero:
                mx /= ln
                my /= ln
                mz /= ln
            out_n[fr, v, 0] = mx
            out_n[fr, v, 1] = my
            out_n[fr, v, 2] = mz


@nb.njit(_sigs(lambda T: (T.r3, T.r2, T.r2, j2, T.r2, j1, T.w3, T.w3, b1, i8, T.f)), parallel=True, **_OPTS)
def dqs_all(q, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, block, one):
    """Every frame of q (F, J, 8): tasks are (frame, block of vertices), run from prange."""
    nv = pos.shape[0]
    nblk = (nv + block - 1) // block
    for task in nb.prange(q.shape[0] * nblk):
        fr = task // nblk
        v0 = (task % nblk) * block
        dqs_task(q, fr, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, v0, min(nv, v0 + block), one)
