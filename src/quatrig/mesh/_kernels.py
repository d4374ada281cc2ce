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


def _get(dt):
    """(lbs_all, dqs_all) numba kernels (the module compiling them is imported on first use)."""
    if "nb" not in _state:
        from . import _skin_nb

        _state["nb"] = (_skin_nb.lbs_all, _skin_nb.dqs_all)
    return _state["nb"]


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
                _block(x.shape[0], len(pos)), dt.type(1))  # fmt: skip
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
    """From NUMBA_THRESHOLD vertex-frames, once numba is in the process or the work pays for bringing it in
    (``FIRST_USE["skin"]``, counted over this process's skinning on numpy: :func:`quatrig._kernels.numba_worth`)."""
    return _core.numba_worth(frames * nv, _core.NUMBA_THRESHOLD, _core.FIRST_USE["skin"], "skin")


def lbs(x, pos, nrm, jnt, wgt, out_p, out_n=None) -> None:
    """LBS of F frames: numba for ≥ NUMBA_THRESHOLD vertex-frames (see :func:`_use_numba`), else numpy."""
    if _use_numba(x.shape[0], len(pos)):
        lbs_nb(x, pos, nrm, jnt, wgt, out_p, out_n)
    else:
        lbs_np(x, pos, nrm, jnt, wgt, out_p, out_n)


def dqs(q, pos, nrm, jnt, wgt, piv, out_p, out_n=None) -> None:
    """DQS of F frames: numba for ≥ NUMBA_THRESHOLD vertex-frames (see :func:`_use_numba`), else numpy."""
    if _use_numba(q.shape[0], len(pos)):
        dqs_nb(q, pos, nrm, jnt, wgt, piv, out_p, out_n)
    else:
        dqs_np(q, pos, nrm, jnt, wgt, piv, out_p, out_n)
