"""numba kernel for the hot IK loop (position FABRIK of single chains), with a numpy path giving the same
answers.  numba is reached only through :mod:`quatrig._kernels` (its threading-layer choice and the
``QUATRIG_NUMBA`` switch); nothing here imports numba at module import time.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _kernels as K

__all__ = ["fabrik_chain", "fabrik_chain_np", "use_numba"]

_CHUNK = 256  # frames per scheduling chunk
_built: dict = {}


def use_numba(n: int) -> bool:
    return n >= 256 and K.numba_enabled()


def _numba():
    """numba, imported (and its threading layer chosen) the way :mod:`quatrig._kernels` does it."""
    if "numba" not in K._state:
        K.kernel("mul")  # imports numba, chooses the threading layer, builds the shared types
    return K._state["numba"]


def _build_fabrik(nb):
    t = nb.types
    f8, i8 = t.float64, t.int64
    r2 = t.Array(f8, 2, "A", readonly=True)
    w3 = t.Array(f8, 3, "A")
    i1 = t.Array(i8, 1, "A")
    sig = t.void(w3, r2, r2, r2, f8, i8, i1)

    @nb.njit(sig, parallel=True, cache=True, nogil=True)
    def fabrik_nb(pos, target, lengths, base, tol, max_iter, iters):
        n, nj = pos.shape[0], pos.shape[1]
        for f in nb.prange(n):
            tx, ty, tz = target[f, 0], target[f, 1], target[f, 2]
            bx, by, bz = base[f, 0], base[f, 1], base[f, 2]
            total = 0.0
            for i in range(nj - 1):
                total += lengths[f, i]
            dx, dy, dz = tx - bx, ty - by, tz - bz
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dist >= total:
                # unreachable: straight toward the target
                if dist > 1e-300:
                    ux, uy, uz = dx / dist, dy / dist, dz / dist
                else:
                    ux, uy, uz = 0.0, 0.0, 0.0
                acc = 0.0
                pos[f, 0, 0], pos[f, 0, 1], pos[f, 0, 2] = bx, by, bz
                for i in range(nj - 1):
                    acc += lengths[f, i]
                    pos[f, i + 1, 0] = bx + ux * acc
                    pos[f, i + 1, 1] = by + uy * acc
                    pos[f, i + 1, 2] = bz + uz * acc
                iters[f] = 1
                continue
            k = 0
            ex, ey, ez = pos[f, nj - 1, 0] - tx, pos[f, nj - 1, 1] - ty, pos[f, nj - 1, 2] - tz
            err = math.sqrt(ex * ex + ey * ey + ez * ez)
            while err > tol and k < max_iter:
                # backward: from the target to the base
                pos[f, nj - 1, 0], pos[f, nj - 1, 1], pos[f, nj - 1, 2] = tx, ty, tz
                for i in range(nj - 2, -1, -1):
                    vx = pos[f, i, 0] - pos[f, i + 1, 0]
                    vy = pos[f, i, 1] - pos[f, i + 1, 1]
                    vz = pos[f, i, 2] - pos[f, i + 1, 2]
                    d = math.sqrt(vx * vx + vy * vy + vz * vz)
                    s = lengths[f, i] / d if d > 1e-300 else 0.0
                    pos[f, i, 0] = pos[f, i + 1, 0] + vx * s
                    pos[f, i, 1] = pos[f, i + 1, 1] + vy * s
                    pos[f, i, 2] = pos[f, i + 1, 2] + vz * s
                # forward: from the base to the effector
                pos[f, 0, 0], pos[f, 0, 1], pos[f, 0, 2] = bx, by, bz
                for i in range(nj - 1):
                    vx = pos[f, i + 1, 0] - pos[f, i, 0]
                    vy = pos[f, i + 1, 1] - pos[f, i, 1]
                    vz = pos[f, i + 1, 2] - pos[f, i, 2]
                    d = math.sqrt(vx * vx + vy * vy + vz * vz)
                    s = lengths[f, i] / d if d > 1e-300 else 0.0
                    pos[f, i + 1, 0] = pos[f, i, 0] + vx * s
                    pos[f, i + 1, 1] = pos[f, i, 1] + vy * s
                    pos[f, i + 1, 2] = pos[f, i, 2] + vz * s
                k += 1
                ex, ey, ez = pos[f, nj - 1, 0] - tx, pos[f, nj - 1, 1] - ty, pos[f, nj - 1, 2] - tz
                err = math.sqrt(ex * ex + ey * ey + ez * ez)
            iters[f] = k

    return fabrik_nb


def _kernel():
    k = _built.get("fabrik")
    if k is None:
        k = _built["fabrik"] = _build_fabrik(_numba())
    return k


def fabrik_chain_np(pos, target, lengths, base, tol: float, max_iter: int, iters) -> None:
    """Position FABRIK of N single chains in place (numpy, vectorized over chains; same answers as the
    kernel).  pos (N, n, 3) current joint positions, target (N, 3), lengths (N, n-1), base (N, 3),
    iters (N,) int64 written: iterations used (1 for an unreachable target, set straight)."""
    nj = pos.shape[1]
    total = lengths.sum(axis=1)
    to_t = target - base
    dist = np.sqrt(np.sum(to_t * to_t, axis=1))
    far = dist >= total
    if np.any(far):
        u = np.where((dist > 1e-300)[:, None], to_t / np.where(dist > 1e-300, dist, 1.0)[:, None], 0.0)
        acc = np.concatenate([np.zeros((len(dist), 1)), np.cumsum(lengths, axis=1)], axis=1)
        straight = base[:, None, :] + u[:, None, :] * acc[:, :, None]
        pos[far] = straight[far]
        iters[far] = 1
    act = np.flatnonzero(~far)
    iters[act] = 0
    err = np.sqrt(np.sum((pos[act, -1] - target[act]) ** 2, axis=1))
    act = act[err > tol]
    k = 0
    while len(act) and k < max_iter:
        p, t, ln = pos[act], target[act], lengths[act]
        p[:, -1] = t
        for i in range(nj - 2, -1, -1):
            v = p[:, i] - p[:, i + 1]
            d = np.sqrt(np.sum(v * v, axis=1))
            s = np.where(d > 1e-300, ln[:, i] / np.where(d > 1e-300, d, 1.0), 0.0)
            p[:, i] = p[:, i + 1] + v * s[:, None]
        p[:, 0] = base[act]
        for i in range(nj - 1):
            v = p[:, i + 1] - p[:, i]
            d = np.sqrt(np.sum(v * v, axis=1))
            s = np.where(d > 1e-300, ln[:, i] / np.where(d > 1e-300, d, 1.0), 0.0)
            p[:, i + 1] = p[:, i] + v * s[:, None]
        pos[act] = p
        k += 1
        iters[act] = k
        err = np.sqrt(np.sum((p[:, -1] - t) ** 2, axis=1))
        act = act[err > tol]


def fabrik_chain(pos, target, lengths, base, tol: float, max_iter: int, iters, numba: bool | None = None) -> None:
    """:func:`fabrik_chain_np`, through the numba kernel for large batches (``numba`` forces either)."""
    n = pos.shape[0]
    if numba is None:
        numba = use_numba(n)
    if numba and K.numba_enabled():
        nb = _numba()
        old = nb.set_parallel_chunksize(_CHUNK)
        try:
            ro = [np.broadcast_to(x, x.shape) for x in (target, lengths, base)]  # read-only views
            _kernel()(pos, ro[0], ro[1], ro[2], float(tol), int(max_iter), iters)
        finally:
            nb.set_parallel_chunksize(old)
    else:
        fabrik_chain_np(pos, target, lengths, base, tol, max_iter, iters)
