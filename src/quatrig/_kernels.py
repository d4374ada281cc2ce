"""Hot loops: quaternion product, rotation and forward kinematics.

Each kernel has two implementations that give the same answers: a numpy one
(always available) and a numba one, compiled on first use and cached on disk,
used for large inputs.  Set ``QUATRIG_NUMBA=0`` to force the numpy path.

Kernels trust their inputs: float64, C-contiguous, shapes already checked.
They write into preallocated outputs (``out``) and allocate nothing else.
"""

from __future__ import annotations

import os

import numpy as np

#: Element counts below which the numpy path is used (no compilation, no threads).
NUMBA_THRESHOLD = 8192

_numba_state: dict = {}


def numba_enabled() -> bool:
    """True when numba kernels may be used (installed and not disabled)."""
    if os.environ.get("QUATRIG_NUMBA", "1") == "0":
        return False
    if "ok" not in _numba_state:
        try:
            import numba  # noqa: F401

            _numba_state["ok"] = True
        except Exception:  # pragma: no cover - numba missing or broken
            _numba_state["ok"] = False
    return _numba_state["ok"]


def _compiled():
    """Compile (or load from the on-disk cache) the numba kernels once."""
    if "kernels" in _numba_state:
        return _numba_state["kernels"]
    import numba

    njit = numba.njit
    prange = numba.prange

    @njit(parallel=True, cache=True, nogil=True)
    def mul_nb(a, b, out):
        n = a.shape[0]
        for i in prange(n):
            aw, ax, ay, az = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
            bw, bx, by, bz = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
            out[i, 0] = aw * bw - ax * bx - ay * by - az * bz
            out[i, 1] = aw * bx + ax * bw + ay * bz - az * by
            out[i, 2] = aw * by - ax * bz + ay * bw + az * bx
            out[i, 3] = aw * bz + ax * by - ay * bx + az * bw

    @njit(parallel=True, cache=True, nogil=True)
    def rotate_nb(q, v, out):
        n = q.shape[0]
        for i in prange(n):
            w, x, y, z = q[i, 0], q[i, 1], q[i, 2], q[i, 3]
            s = 1.0 / (w * w + x * x + y * y + z * z)
            vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
            # c = 2 (u x v) / |q|^2 ; v' = v + w c + u x c
            cx = 2.0 * (y * vz - z * vy) * s
            cy = 2.0 * (z * vx - x * vz) * s
            cz = 2.0 * (x * vy - y * vx) * s
            out[i, 0] = vx + w * cx + (y * cz - z * cy)
            out[i, 1] = vy + w * cy + (z * cx - x * cz)
            out[i, 2] = vz + w * cz + (x * cy - y * cx)

    @njit(parallel=True, cache=True, nogil=True)
    def fk_nb(parents, rot, trans, out_rot, out_pos):
        n = rot.shape[0]
        nj = rot.shape[1]
        for f in prange(n):
            for j in range(nj):
                p = parents[j]
                lw, lx, ly, lz = rot[f, j, 0], rot[f, j, 1], rot[f, j, 2], rot[f, j, 3]
                tx, ty, tz = trans[f, j, 0], trans[f, j, 1], trans[f, j, 2]
                if p < 0:
                    out_rot[f, j, 0] = lw
                    out_rot[f, j, 1] = lx
                    out_rot[f, j, 2] = ly
                    out_rot[f, j, 3] = lz
                    out_pos[f, j, 0] = tx
                    out_pos[f, j, 1] = ty
                    out_pos[f, j, 2] = tz
                else:
                    w, x, y, z = out_rot[f, p, 0], out_rot[f, p, 1], out_rot[f, p, 2], out_rot[f, p, 3]
                    out_rot[f, j, 0] = w * lw - x * lx - y * ly - z * lz
                    out_rot[f, j, 1] = w * lx + x * lw + y * lz - z * ly
                    out_rot[f, j, 2] = w * ly - x * lz + y * lw + z * lx
                    out_rot[f, j, 3] = w * lz + x * ly - y * lx + z * lw
                    cx = 2.0 * (y * tz - z * ty)
                    cy = 2.0 * (z * tx - x * tz)
                    cz = 2.0 * (x * ty - y * tx)
                    out_pos[f, j, 0] = out_pos[f, p, 0] + tx + w * cx + (y * cz - z * cy)
                    out_pos[f, j, 1] = out_pos[f, p, 1] + ty + w * cy + (z * cx - x * cz)
                    out_pos[f, j, 2] = out_pos[f, p, 2] + tz + w * cz + (x * cy - y * cx)

    _numba_state["kernels"] = (mul_nb, rotate_nb, fk_nb)
    return _numba_state["kernels"]


# ----------------------------------------------------------------------------- numpy paths


def mul_np(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    out[..., 0] = w
    out[..., 1] = x
    out[..., 2] = y
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az = a[..., 0], a[..., 1], a[..., 2]
    bx, by, bz = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=-1)


def rotate_np(q: np.ndarray, v: np.ndarray, out: np.ndarray, unit: bool = False) -> np.ndarray:
    u = q[..., 1:]
    w = q[..., :1]
    c = 2.0 * _cross(u, v)
    if not unit:
        c /= np.einsum("...i,...i->...", q, q)[..., None]
    out[...] = v + w * c + _cross(u, c)
    return out


def fk_np(parents: np.ndarray, levels: list[np.ndarray], rot, trans, out_rot, out_pos):
    """FK level by level: every joint of one tree depth at once (parents first)."""
    for js in levels:
        ps = parents[js]
        if ps[0] < 0:
            out_rot[:, js] = rot[:, js]
            out_pos[:, js] = trans[:, js]
            continue
        pr = out_rot[:, ps]
        out_rot[:, js] = mul_np(pr, rot[:, js], np.empty_like(pr))
        out_pos[:, js] = out_pos[:, ps] + rotate_np(pr, trans[:, js], np.empty(pr.shape[:-1] + (3,)), unit=True)
    return out_rot, out_pos


# ----------------------------------------------------------------------------- dispatch


def _same_shape_contiguous(*arrays) -> bool:
    return all(a.flags.c_contiguous for a in arrays)


def mul(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hamilton product of validated float64 arrays, broadcasting."""
    shape = np.broadcast_shapes(a.shape, b.shape)
    if out is None:
        out = np.empty(shape)
    n = out.size // 4
    if (
        n >= NUMBA_THRESHOLD
        and a.shape == shape
        and b.shape == shape
        and _same_shape_contiguous(a, b, out)
        and numba_enabled()
    ):
        _compiled()[0](a.reshape(n, 4), b.reshape(n, 4), out.reshape(n, 4))
        return out
    return mul_np(a, b, out)


def rotate(q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """q v q^-1 for validated arrays q (..., 4) and v (..., 3), broadcasting."""
    shape = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    if out is None:
        out = np.empty(shape + (3,))
    n = out.size // 3
    if (
        n >= NUMBA_THRESHOLD
        and q.shape[:-1] == shape
        and v.shape[:-1] == shape
        and _same_shape_contiguous(q, v, out)
        and numba_enabled()
    ):
        _compiled()[1](q.reshape(n, 4), v.reshape(n, 3), out.reshape(n, 3))
        return out
    return rotate_np(q, v, out)


def fk(parents, levels, rot, trans, out_rot, out_pos):
    """Forward kinematics on (N, J, 4) rotations and (N, J, 3) translations."""
    n, nj = rot.shape[:2]
    if n * nj >= NUMBA_THRESHOLD and numba_enabled():
        _compiled()[2](parents, rot, trans, out_rot, out_pos)
        return out_rot, out_pos
    return fk_np(parents, levels, rot, trans, out_rot, out_pos)
