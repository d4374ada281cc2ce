"""Dual-quaternion blending kernels: a numpy path and a numba path with the same answers.

numba is reached only through :mod:`quatrig._kernels` (its threading-layer choice), on the
first call with at least :data:`quatrig._kernels.NUMBA_THRESHOLD` blends.
"""

from __future__ import annotations

import numpy as np

from .. import _kernels as _core

__all__ = ["numba_module", "blend", "blend_np"]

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
