"""Skinning kernels (LBS and DQS), float64 and float32: a numpy path and a numba path, same answers.

Both take frames of per-joint transforms and write (F, V, 3) positions (and normals):

- LBS: ``x`` (F, J, 3, 4) skinning matrices; per vertex the 3×4 matrices of its influences are
  blended, A = Σ wᵢ X_{jᵢ}, then v' = A [v; 1] and n' = normalize(A₃ₓ₃ n).
- DQS: ``q`` (F, J, 8) unit dual quaternions; b = Σ sᵢ wᵢ q̂_{jᵢ} with sᵢ = sign(r_pivot · rᵢ) (the
  pivot is the vertex's largest-weight influence), normalized by |b_r|, then v' = R v + t.

The numba kernels follow what was measured on this machine (NOTES.md): a per-task function called
from ``prange`` (a task is one frame, or a block of vertices of one frame when there are few
frames); DQS signs from a per-task joint × joint table; float32 kernels never meet a float64
literal (a typed ``one`` is passed in).  numba is reached only through :mod:`quatrig._kernels`.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as _core

__all__ = ["lbs", "dqs", "lbs_np", "dqs_np", "lbs_nb", "dqs_nb", "BLOCK"]

#: vertices per task when there are too few frames to keep every thread busy
BLOCK = 2048
#: numpy path: frames per chunk are chosen so a chunk's temporaries stay near this many elements
_NP_ELEMENTS = 1 << 21

_state: dict = {}


# ----------------------------------------------------------------------------- numpy paths
def _cross(a, b):
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def _unit(n):
    ln = np.sqrt(np.einsum("...i,...i->...", n, n))[..., None]
    return np.where(ln > 0, n / np.where(ln > 0, ln, 1), 0)


def _chunks(f: int, per_frame: int):
    step = max(1, _NP_ELEMENTS // max(1, per_frame))
    return [(a, min(f, a + step)) for a in range(0, f, step)]


def lbs_np(x, pos, nrm, jnt, wgt, out_p, out_n) -> None:
    """LBS into out_p (F, V, 3) (and out_n), numpy; computed in out_p's dtype."""
    dt = out_p.dtype
    x, pos, wgt = x.astype(dt, copy=False), pos.astype(dt, copy=False), wgt.astype(dt, copy=False)
    v, k = jnt.shape
    for a, b in _chunks(x.shape[0], v * 12 * k):
        xa = x[a:b]
        blend = wgt[None, :, 0, None, None] * xa[:, jnt[:, 0]]
        for i in range(1, k):  # a loop over influence slots (K), not vertices or frames
            blend += wgt[None, :, i, None, None] * xa[:, jnt[:, i]]
        out_p[a:b] = np.einsum("fvab,vb->fva", blend[..., :3], pos) + blend[..., 3]
        if out_n is not None:
            out_n[a:b] = _unit(np.einsum("fvab,vb->fva", blend[..., :3], nrm.astype(dt, copy=False)))


def dqs_np(q, pos, nrm, jnt, wgt, piv, out_p, out_n) -> None:
    """DQS into out_p (F, V, 3) (and out_n), numpy; computed in out_p's dtype."""
    dt = out_p.dtype
    q, pos, wgt = q.astype(dt, copy=False), pos.astype(dt, copy=False), wgt.astype(dt, copy=False)
    v, k = jnt.shape
    jp = jnt[np.arange(v), piv]
    for a, b in _chunks(q.shape[0], v * 8 * (k + 2)):
        qa = q[a:b]
        rp = qa[:, jp, :4]
        acc = np.zeros((b - a, v, 8), dt)
        for i in range(k):  # influence slots
            qi = qa[:, jnt[:, i]]
            s = np.where(np.einsum("fvi,fvi->fv", qi[..., :4], rp) < 0, -wgt[:, i], wgt[:, i])
            acc += s[..., None] * qi
        inv = 1 / np.sqrt(np.einsum("fvi,fvi->fv", acc[..., :4], acc[..., :4]))[..., None]
        acc *= inv
        rw, rv, dw, dv = acc[..., :1], acc[..., 1:4], acc[..., 4:5], acc[..., 5:]
        two = dt.type(2)
        out_p[a:b] = pos + two * _cross(rv, _cross(rv, pos) + rw * pos) + two * (rw * dv - dw * rv + _cross(rv, dv))
        if out_n is not None:
            n = nrm.astype(dt, copy=False)
            out_n[a:b] = _unit(n + two * _cross(rv, _cross(rv, n) + rw * n))


# ----------------------------------------------------------------------------- numba paths
def _build(nb, dt):
    t = nb.types
    f = t.float64 if dt == np.float64 else t.float32
    i8 = t.int64
    r4 = t.Array(f, 4, "C", readonly=True)
    r3 = t.Array(f, 3, "C", readonly=True)
    r2 = t.Array(f, 2, "C", readonly=True)
    w3 = t.Array(f, 3, "C")
    j2 = t.Array(i8, 2, "C", readonly=True)
    j1 = t.Array(i8, 1, "C", readonly=True)
    b1 = t.boolean
    opts = {"cache": True, "nogil": True}

    @nb.njit(t.void(r4, i8, r2, r2, j2, r2, w3, w3, b1, i8, i8), **opts)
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

    @nb.njit(t.void(r4, r2, r2, j2, r2, w3, w3, b1, i8), parallel=True, **opts)
    def lbs_all(x, pos, nrm, jnt, wgt, out_p, out_n, do_n, block):
        nv = pos.shape[0]
        nblk = (nv + block - 1) // block
        for task in nb.prange(x.shape[0] * nblk):
            fr = task // nblk
            v0 = (task % nblk) * block
            lbs_task(x, fr, pos, nrm, jnt, wgt, out_p, out_n, do_n, v0, min(nv, v0 + block))

    @nb.njit(t.void(r3, i8, r2, r2, j2, r2, j1, w3, w3, b1, i8, i8, f), **opts)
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

    @nb.njit(t.void(r3, r2, r2, j2, r2, j1, w3, w3, b1, i8, f), parallel=True, **opts)
    def dqs_all(q, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, block, one):
        nv = pos.shape[0]
        nblk = (nv + block - 1) // block
        for task in nb.prange(q.shape[0] * nblk):
            fr = task // nblk
            v0 = (task % nblk) * block
            dqs_task(q, fr, pos, nrm, jnt, wgt, piv, out_p, out_n, do_n, v0, min(nv, v0 + block), one)

    return lbs_all, dqs_all


def _get(dt):
    key = np.dtype(dt).name
    if key not in _state:
        from ..dualquat._kernels import numba_module

        _state[key] = _build(numba_module(), np.dtype(dt).type)
    return _state[key]


def _block(frames: int, nv: int) -> int:
    threads = 2
    try:
        threads = _core._state["numba"].get_num_threads()
    except (KeyError, AttributeError):
        pass
    return nv if frames >= 4 * threads else BLOCK


def _c(a, dt):
    return np.ascontiguousarray(a, dtype=dt)


def lbs_nb(x, pos, nrm, jnt, wgt, out_p, out_n) -> None:
    """The numba path of :func:`lbs_np` (out_p, out_n C-contiguous (F, V, 3) of one float dtype)."""
    dt = out_p.dtype
    lbs_all, _ = _get(dt)
    nb = _core._state["numba"]
    do_n = out_n is not None
    nrm_ = _c(nrm, dt) if do_n else np.zeros((0, 3), dt)
    on = out_n if do_n else np.zeros((0, 0, 3), dt)
    old = nb.set_parallel_chunksize(1)
    try:
        lbs_all(_c(x, dt), _c(pos, dt), nrm_, _c(jnt, np.int64), _c(wgt, dt), out_p, on, do_n,
                _block(x.shape[0], len(pos)))  # fmt: skip
    finally:
        nb.set_parallel_chunksize(old)


def dqs_nb(q, pos, nrm, jnt, wgt, piv, out_p, out_n) -> None:
    """The numba path of :func:`dqs_np`."""
    dt = out_p.dtype
    _, dqs_all = _get(dt)
    nb = _core._state["numba"]
    do_n = out_n is not None
    nrm_ = _c(nrm, dt) if do_n else np.zeros((0, 3), dt)
    on = out_n if do_n else np.zeros((0, 0, 3), dt)
    old = nb.set_parallel_chunksize(1)
    try:
        dqs_all(_c(q, dt), _c(pos, dt), nrm_, _c(jnt, np.int64), _c(wgt, dt), _c(piv, np.int64), out_p, on, do_n,
                _block(q.shape[0], len(pos)), dt.type(1))  # fmt: skip
    finally:
        nb.set_parallel_chunksize(old)


def _use_numba(frames: int, nv: int) -> bool:
    return frames * nv >= _core.NUMBA_THRESHOLD and _core.numba_enabled()


def lbs(x, pos, nrm, jnt, wgt, out_p, out_n=None) -> None:
    """LBS of F frames: numba for ≥ NUMBA_THRESHOLD vertex-frames (and numba available), else numpy."""
    if _use_numba(x.shape[0], len(pos)):
        lbs_nb(x, pos, nrm, jnt, wgt, out_p, out_n)
    else:
        lbs_np(x, pos, nrm, jnt, wgt, out_p, out_n)


def dqs(q, pos, nrm, jnt, wgt, piv, out_p, out_n=None) -> None:
    """DQS of F frames: numba for ≥ NUMBA_THRESHOLD vertex-frames (and numba available), else numpy."""
    if _use_numba(q.shape[0], len(pos)):
        dqs_nb(q, pos, nrm, jnt, wgt, piv, out_p, out_n)
    else:
        dqs_np(q, pos, nrm, jnt, wgt, piv, out_p, out_n)
