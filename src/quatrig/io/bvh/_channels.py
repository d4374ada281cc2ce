"""BVH channel values ↔ local rotations and translations.

Per joint: R = product of the elementary rotations in the order the channels
are listed (``Zrotation Xrotation Yrotation`` → Rz·Rx·Ry, scipy's intrinsic
'ZXY'), one or two rotation channels allowed; position channels replace the
joint's OFFSET, a position component without a channel is 0.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..._kernels import numba_enabled

__all__ = ["Layout", "layout_of", "values_to_pose"]

_AXIS = {"X": 0, "Y": 1, "Z": 2}
_state: dict = {}
#: Joint-frames at least this many use the numba kernel.
NUMBA_MIN_JOINT_FRAMES = 4096


class Layout(NamedTuple):
    """Column indices of every joint's channels in a frame of values.

    Attributes
    ----------
    n_rot : (J,) int64 — rotation channels of the joint (0 to 3)
    rot_axis : (J, 3) int64 — their axes (0 x, 1 y, 2 z) in listed order
    rot_col : (J, 3) int64 — their columns
    pos_col : (J, 3) int64 — column of x, y, z position, -1 where absent
    has_pos : (J,) bool — any position channel (then the OFFSET is replaced)
    width : int — values per frame
    """

    n_rot: np.ndarray
    rot_axis: np.ndarray
    rot_col: np.ndarray
    pos_col: np.ndarray
    has_pos: np.ndarray
    width: int


def layout_of(channels: list[tuple[str, ...]]) -> Layout:
    """The :class:`Layout` of per-joint channel names (canonical, e.g. 'Zrotation')."""
    nj = len(channels)
    n_rot = np.zeros(nj, dtype=np.int64)
    rot_axis = np.zeros((nj, 3), dtype=np.int64)
    rot_col = np.zeros((nj, 3), dtype=np.int64)
    pos_col = np.full((nj, 3), -1, dtype=np.int64)
    col = 0
    for j, chans in enumerate(channels):
        for c in chans:
            axis = _AXIS[c[0]]
            if c.endswith("rotation"):
                k = n_rot[j]
                rot_axis[j, k] = axis
                rot_col[j, k] = col
                n_rot[j] = k + 1
            else:
                pos_col[j, axis] = col
            col += 1
    return Layout(n_rot, rot_axis, rot_col, pos_col, np.any(pos_col >= 0, axis=1), col)


def _kernel():
    if "k" in _state:
        return _state["k"]
    import numba

    @numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
    def pose_nb(values, n_rot, rot_axis, rot_col, pos_col, has_pos, offsets, out_rot, out_trans):  # pragma: no cover
        nf = values.shape[0]
        nj = n_rot.shape[0]
        half = np.pi / 360.0  # degrees → half-angle radians
        for f in numba.prange(nf):
            for j in range(nj):
                w, x, y, z = 1.0, 0.0, 0.0, 0.0
                for k in range(n_rot[j]):
                    a = values[f, rot_col[j, k]] * half
                    c = np.cos(a)
                    s = np.sin(a)
                    ax = rot_axis[j, k]
                    # q * (c + s e_axis)
                    if ax == 0:
                        w, x, y, z = w * c - x * s, x * c + w * s, y * c + z * s, z * c - y * s
                    elif ax == 1:
                        w, x, y, z = w * c - y * s, x * c - z * s, y * c + w * s, z * c + x * s
                    else:
                        w, x, y, z = w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s
                out_rot[f, j, 0] = w
                out_rot[f, j, 1] = x
                out_rot[f, j, 2] = y
                out_rot[f, j, 3] = z
                if has_pos[j]:
                    for a3 in range(3):
                        cc = pos_col[j, a3]
                        out_trans[f, j, a3] = values[f, cc] if cc >= 0 else 0.0
                else:
                    out_trans[f, j, 0] = offsets[j, 0]
                    out_trans[f, j, 1] = offsets[j, 1]
                    out_trans[f, j, 2] = offsets[j, 2]

    _state["k"] = pose_nb
    return pose_nb


def _pose_numpy(values, lay: Layout, offsets, out_rot, out_trans) -> None:
    from ..._kernels import mul_np

    nf = values.shape[0]
    half = np.pi / 360.0
    for j in range(len(lay.n_rot)):
        q = np.zeros((nf, 4))
        q[:, 0] = 1.0
        for k in range(lay.n_rot[j]):
            a = values[:, lay.rot_col[j, k]] * half
            e = np.zeros((nf, 4))
            e[:, 0] = np.cos(a)
            e[:, 1 + lay.rot_axis[j, k]] = np.sin(a)
            q = mul_np(q, e, np.empty_like(q))
        out_rot[:, j] = q
        if lay.has_pos[j]:
            for a3 in range(3):
                c = lay.pos_col[j, a3]
                out_trans[:, j, a3] = values[:, c] if c >= 0 else 0.0
        else:
            out_trans[:, j] = offsets[j]


def values_to_pose(values: np.ndarray, lay: Layout, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations and translations from channel values.

    q_j = Π_k q_axis_k(angle_k) in listed order (degrees in the file);
    t_j = position channels (missing components 0) or the OFFSET.

    Parameters
    ----------
    values : (F, C) float64 ndarray
        One row per frame, columns as the channels are listed.
    lay : Layout
    offsets : (J, 3) ndarray

    Returns
    -------
    rotations : (F, J, 4) ndarray, (w, x, y, z), unit
    translations : (F, J, 3) ndarray

    Examples
    --------
    >>> lay = layout_of([("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")])
    >>> r, t = values_to_pose(np.array([[1, 2, 3, 90, 0, 0]], float), lay, np.zeros((1, 3)))
    >>> r.round(6), t
    (array([[[0.707107, 0.      , 0.      , 0.707107]]]), array([[[1., 2., 3.]]]))
    """
    values = np.ascontiguousarray(values, dtype=np.float64)
    nf, nj = values.shape[0], len(lay.n_rot)
    out_rot = np.empty((nf, nj, 4))
    out_trans = np.empty((nf, nj, 3))
    offsets = np.ascontiguousarray(offsets, dtype=np.float64)
    if nf * nj >= NUMBA_MIN_JOINT_FRAMES and numba_enabled():
        _kernel()(values, *lay[:5], offsets, out_rot, out_trans)
    else:
        _pose_numpy(values, lay, offsets, out_rot, out_trans)
    return out_rot, out_trans
