"""numba kernel of retargeting (the numpy path in :mod:`quatrig.retarget.core` gives the same answers).

One kernel, one float64 signature, ``cache=True``; numba is imported through :mod:`quatrig._kernels` (its
threading-layer choice) on the first large call, never when ``quatrig`` is imported.  Frames run in
parallel (``prange``, dynamic chunks of 64 frames); each frame walks the target joints parents first
(world rotations into ``out``), then children first (local = parent world⁻¹ · world, in place): no scratch.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _kernels as _base

__all__ = ["retarget_rotations"]

_state: dict = {}


def _build(nb, T):
    prange = nb.prange
    sig = T["void"](T["R3"], T["I1"], T["I1"], T["I1"], T["R1"], T["R2"], T["R2"], T["R2"], T["I1"], T["R2"],
                    T["W3"])  # fmt: skip

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def retarget_nb(S, mode, a, b, w, K, Pa, Pb, parents, rest, out):
        nf = S.shape[0]
        nt = out.shape[1]
        for f in prange(nf):
            # pass 1, parents first: the world rotation of every target joint, written into out[f]
            for j in range(nt):
                p = parents[j]
                m = mode[j]
                if m == 0:
                    tw, tx, ty, tz = rest[j, 0], rest[j, 1], rest[j, 2], rest[j, 3]
                    if p >= 0:
                        uw, ux, uy, uz = out[f, p, 0], out[f, p, 1], out[f, p, 2], out[f, p, 3]
                        tw, tx, ty, tz = (
                            uw * tw - ux * tx - uy * ty - uz * tz,
                            uw * tx + ux * tw + uy * tz - uz * ty,
                            uw * ty - ux * tz + uy * tw + uz * tx,
                            uw * tz + ux * ty - uy * tx + uz * tw,
                        )
                elif m == 1:
                    s = a[j]
                    uw, ux, uy, uz = S[f, s, 0], S[f, s, 1], S[f, s, 2], S[f, s, 3]
                    kw, kx, ky, kz = K[j, 0], K[j, 1], K[j, 2], K[j, 3]
                    tw, tx, ty, tz = (
                        uw * kw - ux * kx - uy * ky - uz * kz,
                        uw * kx + ux * kw + uy * kz - uz * ky,
                        uw * ky - ux * kz + uy * kw + uz * kx,
                        uw * kz + ux * ky - uy * kx + uz * kw,
                    )
                else:
                    s, s2 = a[j], b[j]
                    uw, ux, uy, uz = S[f, s, 0], S[f, s, 1], S[f, s, 2], S[f, s, 3]
                    kw, kx, ky, kz = Pa[j, 0], Pa[j, 1], Pa[j, 2], Pa[j, 3]
                    aw, ax, ay, az = (
                        uw * kw - ux * kx - uy * ky - uz * kz,
                        uw * kx + ux * kw + uy * kz - uz * ky,
                        uw * ky - ux * kz + uy * kw + uz * kx,
                        uw * kz + ux * ky - uy * kx + uz * kw,
                    )
                    uw, ux, uy, uz = S[f, s2, 0], S[f, s2, 1], S[f, s2, 2], S[f, s2, 3]
                    kw, kx, ky, kz = Pb[j, 0], Pb[j, 1], Pb[j, 2], Pb[j, 3]
                    bw, bx, by, bz = (
                        uw * kw - ux * kx - uy * ky - uz * kz,
                        uw * kx + ux * kw + uy * kz - uz * ky,
                        uw * ky - ux * kz + uy * kw + uz * kx,
                        uw * kz + ux * ky - uy * kx + uz * kw,
                    )
                    # slerp on the shortest arc, as _kernels.slerp_np (atan2 of |a-b| and |a+b|)
                    d = aw * bw + ax * bx + ay * by + az * bz
                    if d < 0:
                        bw, bx, by, bz = -bw, -bx, -by, -bz
                    dw, dx, dy, dz = aw - bw, ax - bx, ay - by, az - bz
                    sw, sx, sy, sz = aw + bw, ax + bx, ay + by, az + bz
                    theta = 2 * math.atan2(
                        math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz),
                        math.sqrt(sw * sw + sx * sx + sy * sy + sz * sz),
                    )
                    t = w[j]
                    if theta < 1e-6:
                        wa, wb = 1.0 - t, t
                    else:
                        st = math.sin(theta)
                        wa, wb = math.sin((1.0 - t) * theta) / st, math.sin(t * theta) / st
                    uw, ux, uy, uz = wa * aw + wb * bw, wa * ax + wb * bx, wa * ay + wb * by, wa * az + wb * bz
                    on = math.sqrt(uw * uw + ux * ux + uy * uy + uz * uz)
                    uw, ux, uy, uz = uw / on, ux / on, uy / on, uz / on
                    kw, kx, ky, kz = K[j, 0], K[j, 1], K[j, 2], K[j, 3]
                    tw, tx, ty, tz = (
                        uw * kw - ux * kx - uy * ky - uz * kz,
                        uw * kx + ux * kw + uy * kz - uz * ky,
                        uw * ky - ux * kz + uy * kw + uz * kx,
                        uw * kz + ux * ky - uy * kx + uz * kw,
                    )
                out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3] = tw, tx, ty, tz
            # pass 2, children first: local = parent world⁻¹ · world (the parent's world is still there)
            for j in range(nt - 1, -1, -1):
                p = parents[j]
                if mode[j] == 0:
                    for c in range(4):
                        out[f, j, c] = rest[j, c]
                elif p >= 0:
                    uw, ux, uy, uz = out[f, p, 0], -out[f, p, 1], -out[f, p, 2], -out[f, p, 3]
                    kw, kx, ky, kz = out[f, j, 0], out[f, j, 1], out[f, j, 2], out[f, j, 3]
                    out[f, j, 0] = uw * kw - ux * kx - uy * ky - uz * kz
                    out[f, j, 1] = uw * kx + ux * kw + uy * kz - uz * ky
                    out[f, j, 2] = uw * ky - ux * kz + uy * kw + uz * kx
                    out[f, j, 3] = uw * kz + ux * ky - uy * kx + uz * kw

    return retarget_nb


def _kernel():
    k = _state.get("k")
    if k is None:
        _base.kernel("mul")  # imports numba the project's way (threading layer) and builds the type table
        k = _state["k"] = _build(_base._state["numba"], _base._state["types"])
    return k


def retarget_rotations(S, mode, a, b, w, K, Pa, Pb, parents, rest, out) -> np.ndarray:
    """Target local rotations ``out`` (F, Jt, 4) from source world rotations ``S`` (F, Js, 4) (numba)."""
    k = _kernel()
    nb = _base._state["numba"]
    old = nb.set_parallel_chunksize(64)
    try:
        k(S, mode, a, b, w, K, Pa, Pb, parents, rest, out)
    finally:
        nb.set_parallel_chunksize(old)
    return out
