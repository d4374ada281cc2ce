"""BVH channel values ↔ local rotations and translations.

Per joint: R = product of the elementary rotations in the order the channels
are listed (``Zrotation Xrotation Yrotation`` → Rz·Rx·Ry, scipy's intrinsic
'ZXY'), one or two rotation channels allowed; position channels replace the
joint's OFFSET, a position component without a channel is 0.
"""

from __future__ import annotations

import os
import sys
from typing import NamedTuple

import numpy as np

from ..._kernels import numba_worth

__all__ = ["Layout", "layout_of", "values_to_pose", "pose_angles", "euler_alternate", "euler_filter"]

_AXIS = {"X": 0, "Y": 1, "Z": 2}
_state: dict = {}
#: Joint-frames at least this many use the numba kernel.
NUMBA_MIN_JOINT_FRAMES = 1024
#: In a process that has not imported numba yet, fewer joint-frames than this use numpy (see _numbers).
FIRST_NUMBA_MIN_JOINT_FRAMES = 2_000_000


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


# fdlibm's sin/cos kernels on [-π/4, π/4] (error < 1 ulp) after a two-part Cody–Waite reduction by
# π/2, accurate for the angles of motion files; past POLY_MAX_DEGREES (and for NaN) libm is used.
# Module-level constants: numba freezes them into the compiled (and disk-cached) kernel.
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_PIO2_1, _PIO2_1T, _INVPIO2 = 1.57079632673412561417e00, 6.07710050650619224932e-11, 6.36619772367581382433e-01
#: Largest |angle| (degrees) for the polynomial sin/cos.
POLY_MAX_DEGREES = 1e6
_HALF = np.pi / 360.0  # degrees → half-angle radians
_ROUND = 6755399441055744.0  # 1.5 * 2**52: (x + _ROUND) - _ROUND rounds x to an integer
_POLY_MAX = POLY_MAX_DEGREES * _HALF
_BLOCK = 64  # frames per work item


def _after_fork_in_child() -> None:
    """GNU OpenMP is not fork-safe: a child of a parent that ran the parallel kernel on it goes serial."""
    numba = sys.modules.get("numba")
    if numba is None:
        return
    try:
        layer = numba.threading_layer()
    except ValueError:  # no parallel code has run yet: the child may choose freely
        return
    if layer == "omp":
        _state["serial"] = True


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


_nb_frame_quats = None  # numba helper of pose_nb, made by _kernel()


def _kernel():
    global _nb_frame_quats
    if "k" in _state:
        return _state["k"]
    import numba

    @numba.njit(nogil=True, boundscheck=False, error_model="numpy")
    def frame_quats(values, f, cols, n_rot, rot_axis, sn, cs, q):  # pragma: no cover - compiled
        # raw local rotations (J, 4) of frame f: q_j = Π (c + s e_axis) in listed order.  sin and cos of
        # every half angle in one branch-free loop (selects only: LLVM vectorizes it), libm after it for
        # the rare |angle| past POLY_MAX_DEGREES (or NaN)
        nr = cols.shape[0]
        far = 0
        for r in range(nr):  # the half angles, gathered into contiguous lanes (cs is the scratch)
            cs[r] = values[f, cols[r]] * _HALF
        for r in range(nr):
            x = cs[r]
            qq = (x * _INVPIO2 + _ROUND) - _ROUND  # nearest integer (ties to even), |x| < 2**51
            y = (x - qq * _PIO2_1) - qq * _PIO2_1T
            z = y * y
            sy = y + z * y * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
            hz = 0.5 * z
            w = 1.0 - hz
            cy = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
            r4 = qq - 4.0 * np.floor(qq * 0.25)  # quadrant mod 4
            odd = (r4 == 1.0) | (r4 == 3.0)
            a = cy if odd else sy
            b = sy if odd else cy
            sn[r] = -a if r4 >= 2.0 else a
            cs[r] = -b if (r4 == 1.0) | (r4 == 2.0) else b
            far += 0 if abs(x) <= _POLY_MAX else 1
        if far:
            for r in range(nr):
                x = values[f, cols[r]] * _HALF
                if not abs(x) <= _POLY_MAX:
                    sn[r] = np.sin(x)
                    cs[r] = np.cos(x)
        k = 0
        for j in range(n_rot.shape[0]):
            w, x, y, z = 1.0, 0.0, 0.0, 0.0
            for m in range(n_rot[j]):
                c = cs[k]
                s = sn[k]
                k += 1
                ax = rot_axis[j, m]
                if ax == 0:
                    w, x, y, z = w * c - x * s, x * c + w * s, y * c + z * s, z * c - y * s
                elif ax == 1:
                    w, x, y, z = w * c - y * s, x * c - z * s, y * c + w * s, z * c + x * s
                else:
                    w, x, y, z = w * c - z * s, x * c + y * s, y * c - x * s, z * c + w * s
            q[j, 0] = w
            q[j, 1] = x
            q[j, 2] = y
            q[j, 3] = z

    _nb_frame_quats = frame_quats  # a module global: a closure variable would defeat the on-disk cache

    @numba.njit(parallel=True, cache=True, nogil=True, boundscheck=False)
    def pose_nb(values, n_rot, rot_axis, rot_col, pos_col, has_pos, offsets, out_rot, out_trans):  # pragma: no cover
        nf = values.shape[0]
        nj = n_rot.shape[0]
        nr = 0
        for j in range(nj):
            nr += n_rot[j]
        cols = np.empty(nr, dtype=np.int64)
        k = 0
        for j in range(nj):
            for m in range(n_rot[j]):
                cols[k] = rot_col[j, m]
                k += 1
        nblocks = (nf + _BLOCK - 1) // _BLOCK
        # Sign continuity, as quat.unroll: frame f of joint j is negated iff an odd number of the
        # raw dot products q(g)·q(g-1), 0 < g <= f, are negative.  Blocks of frames run in parallel:
        # each counts its own (parity), first_neg[b] is the dot across its first boundary, and a
        # serial pass over the blocks gives each block's sign.
        first_neg = np.zeros((nblocks, nj), dtype=np.bool_)
        end_parity = np.zeros((nblocks, nj), dtype=np.bool_)
        for blk in numba.prange(nblocks):
            f0 = blk * _BLOCK
            f1 = min(nf, f0 + _BLOCK)
            sn = np.empty(nr)
            cs = np.empty(nr)
            prev = np.empty((nj, 4))
            cur = np.empty((nj, 4))
            parity = np.zeros(nj, dtype=np.bool_)
            if f0 > 0:  # the previous block's last frame, raw (one frame recomputed)
                _nb_frame_quats(values, f0 - 1, cols, n_rot, rot_axis, sn, cs, prev)
            for f in range(f0, f1):
                _nb_frame_quats(values, f, cols, n_rot, rot_axis, sn, cs, cur)
                for j in range(nj):
                    w, x, y, z = cur[j, 0], cur[j, 1], cur[j, 2], cur[j, 3]
                    if f > 0:
                        neg = w * prev[j, 0] + x * prev[j, 1] + y * prev[j, 2] + z * prev[j, 3] < 0.0
                        if f == f0:
                            first_neg[blk, j] = neg
                        elif neg:
                            parity[j] = not parity[j]
                    prev[j, 0], prev[j, 1], prev[j, 2], prev[j, 3] = w, x, y, z
                    if parity[j]:
                        w, x, y, z = -w, -x, -y, -z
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
            for j in range(nj):
                end_parity[blk, j] = parity[j]
        # serial (one parallel region only: on a busy machine each region waits for its slowest thread),
        # and cheap: motion capture rarely changes sign between blocks
        flip = np.zeros(nj, dtype=np.bool_)
        for blk in range(1, nblocks):
            f0 = blk * _BLOCK
            f1 = min(nf, f0 + _BLOCK)
            for j in range(nj):
                flip[j] = flip[j] ^ end_parity[blk - 1, j] ^ first_neg[blk, j]
                if flip[j]:
                    for f in range(f0, f1):
                        for c in range(4):
                            out_rot[f, j, c] = -out_rot[f, j, c]

    _state["k"] = pose_nb
    return pose_nb


def _pose_numpy(values, lay: Layout, offsets, out_rot, out_trans) -> None:
    """The kernel's work in numpy: per rotation slot k (0..2), every joint with a k-th channel at once."""
    nf = values.shape[0]
    half = np.pi / 360.0
    out_rot[...] = (1.0, 0.0, 0.0, 0.0)
    for k in range(int(lay.n_rot.max(initial=0))):
        js = np.flatnonzero(lay.n_rot > k)
        a = values[:, lay.rot_col[js, k]] * half  # (F, Jk)
        c, s = np.cos(a), np.sin(a)
        w, x, y, z = (out_rot[:, js, i] for i in range(4))
        ax = lay.rot_axis[js, k]
        e = np.zeros((3,) + a.shape)  # (x, y, z) parts of the elementary rotations
        np.put_along_axis(e, ax[None, None, :].repeat(nf, axis=1), s[None], axis=0)
        ex, ey, ez = e
        # q ← q (c + ex i + ey j + ez k), the Hamilton product with one non-zero vector part
        out_rot[:, js] = np.stack(
            [w * c - x * ex - y * ey - z * ez, w * ex + x * c + y * ez - z * ey,
             w * ey - x * ez + y * c + z * ex, w * ez + x * ey - y * ex + z * c], axis=-1
        )  # fmt: skip
    pos = lay.has_pos
    out_trans[:, ~pos] = offsets[~pos]
    for j in np.flatnonzero(pos):
        for a3 in range(3):
            col = lay.pos_col[j, a3]
            out_trans[:, j, a3] = values[:, col] if col >= 0 else 0.0
    if nf > 1:  # sign continuity, as quat.unroll: negate where an odd number of raw dots so far is negative
        a, b = out_rot[1:], out_rot[:-1]
        dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2] + a[..., 3] * b[..., 3]
        neg = dot < 0.0  # the kernel's sum, in its order
        odd = np.zeros((nf, out_rot.shape[1]), dtype=bool)
        odd[1:] = np.cumsum(neg, axis=0) % 2 == 1
        np.negative(out_rot, out=out_rot, where=odd[..., None])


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
    rotations : (F, J, 4) ndarray, (w, x, y, z), unit, sign-continuous over frames (as ``quat.unroll``:
        consecutive frames of a joint have a non-negative dot product)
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
    use = numba_worth(nf * nj, NUMBA_MIN_JOINT_FRAMES, FIRST_NUMBA_MIN_JOINT_FRAMES, "bvh-pose")
    if use and not _state.get("serial"):
        kern = _kernel()
        numba = sys.modules["numba"]
        old = numba.set_parallel_chunksize(4)  # dynamic: a thread the OS pauses delays 4 blocks, not half
        try:
            kern(values, *lay[:5], offsets, out_rot, out_trans)
        finally:
            numba.set_parallel_chunksize(old)
    else:
        _pose_numpy(values, lay, offsets, out_rot, out_trans)
    return out_rot, out_trans


_UNIT = np.eye(3)


def pose_angles(q: np.ndarray, axes: str) -> tuple[np.ndarray, bool]:
    """Channel angles (degrees) of rotations for the rotation channels ``axes`` (the inverse of the rotation part).

    Three axes: Euler angles (``quat.to_euler``, canonical ranges).  Two axes
    A, B: a turns e_B about A to q e_B, then b is what is left about B.  One
    axis: the angle about it.  No axes: nothing (exact only for identities).

    Parameters
    ----------
    q : (F, 4) ndarray, (w, x, y, z), unit
    axes : str
        0 to 3 of 'X', 'Y', 'Z' in channel order, e.g. 'ZXY' or 'ZX'.

    Returns
    -------
    angles : (F, len(axes)) ndarray, degrees
        q = Π q_axis(angle) in listed order, when ``exact``.
    exact : bool
        Whether every q is exactly such a product (to 1e-10).

    Examples
    --------
    >>> from quatrig.quat import from_euler
    >>> a, exact = pose_angles(from_euler([[30.0, 20.0, 0.0], [-10.0, 5.0, 0.0]], 'ZXY', degrees=True), 'ZX')
    >>> a.round(9), exact
    (array([[ 30.,  20.], [-10.,   5.]]), True)
    >>> pose_angles(from_euler([[30.0, 20.0, 1.0]], 'ZXY', degrees=True), 'ZX')[1]
    False
    """
    from ...quat import mul, rotate, to_euler

    n = len(axes)
    if n == 3:
        return np.degrees(to_euler(q, axes)), True
    if n == 0:
        return np.zeros((len(q), 0)), bool(np.all(np.abs(np.abs(q[:, 0]) - 1.0) < 1e-10))
    ia = "XYZ".index(axes[0])
    if n == 1:
        ang = 2.0 * np.arctan2(q[:, 1 + ia], q[:, 0])
        rest = np.delete(q[:, 1:], ia, axis=1)
        return np.degrees(ang)[:, None], bool(np.all(np.abs(rest) < 1e-10))
    ib = "XYZ".index(axes[1])
    v = rotate(q, _UNIT[ib])
    a = np.arctan2(v @ np.cross(_UNIT[ia], _UNIT[ib]), v[:, ib])
    qa = np.zeros((len(q), 4))
    qa[:, 0] = np.cos(a / 2)
    qa[:, 1 + ia] = -np.sin(a / 2)  # the inverse of the rotation about A
    r = mul(qa, q)
    b = 2.0 * np.arctan2(r[:, 1 + ib], r[:, 0])
    rest = np.delete(r[:, 1:], ib, axis=1)
    return np.degrees(np.stack([a, b], axis=1)), bool(np.all(np.abs(rest) < 1e-10))


def euler_alternate(angles: np.ndarray, order: str) -> np.ndarray:
    """The other Euler solution of the same rotations (degrees).

    Tait–Bryan (three different axes A B C): R_A(a) R_B(b) R_C(c) =
    R_A(a+180) R_B(180−b) R_C(c+180), because R_A(180) R_B(β) = R_B(−β) R_A(180)
    and R_A(180) R_C(180) is a half turn about B.  Proper Euler (A B A):
    R_A(a) R_B(b) R_A(c) = R_A(a+180) R_B(−b) R_A(c+180).

    Parameters
    ----------
    angles : (..., 3) array_like, degrees
    order : str
        Three axes, e.g. 'ZXY' (intrinsic, as BVH channels) or 'ZXZ'.

    Returns
    -------
    (..., 3) ndarray, degrees

    Examples
    --------
    >>> euler_alternate([10.0, 20.0, 30.0], 'ZXY')
    array([190., 160., 210.])
    >>> euler_alternate([[10.0, 20.0, 30.0], [0.0, 90.0, -5.0]], 'XYX')
    array([[190., -20., 210.],
           [180., -90., 175.]])
    """
    a = np.array(angles, dtype=np.float64)
    proper = order[0].upper() == order[2].upper()
    out = a + 180.0
    out[..., 1] = -a[..., 1] if proper else 180.0 - a[..., 1]
    return out


def _wrap(d: np.ndarray) -> np.ndarray:
    return (d + 180.0) % 360.0 - 180.0


def euler_filter(angles: np.ndarray, order: str, hint: np.ndarray | None = None) -> np.ndarray:
    """Continuous Euler angles over time: per frame the solution nearest the previous frame, then 360° unwrapped.

    Each frame may be replaced by its :func:`euler_alternate` (the same
    rotation).  The distance Σ wrap(Δ)² between a frame and the one before is
    the same for both when both are switched, so the choice is a running
    parity: frame f switches relative to f−1 iff its alternate is nearer
    f−1's original angles (vectorized, no loop over frames).  Then every
    angle is unwrapped by multiples of 360° (steps ≤ 180°).

    Parameters
    ----------
    angles : (F, 3) array_like, degrees
        One Euler solution per frame (e.g. ``to_euler``'s canonical one).
    order : str
        Their order, e.g. 'ZXY'.
    hint : (3,) array_like, optional
        Angles wanted for the first frame (e.g. the file's own): the solution
        and the 360° winding of frame 0 nearest them are taken.

    Returns
    -------
    (F, 3) ndarray, degrees
        The same rotations.

    Examples
    --------
    >>> e = [[170.0, 80.0, 0.0], [-10.0, 100.0, 180.0], [-170.0, 80.0, 0.0]]  # frame 1 = frame 0, other branch
    >>> euler_filter(e, 'ZXY')
    array([[170.,  80.,   0.],
           [170.,  80.,   0.],
           [190.,  80.,   0.]])
    >>> euler_filter([[10.0, 0.0, 0.0]], 'ZXY', hint=[370.0, 0.0, 0.0])
    array([[370.,   0.,   0.]])
    """
    e = np.array(angles, dtype=np.float64).reshape(-1, 3)
    alt = euler_alternate(e, order)
    state = np.zeros(len(e), dtype=np.int64)
    if hint is not None:
        h = np.asarray(hint, dtype=np.float64)
        state[0] = np.sum(_wrap(alt[0] - h) ** 2) < np.sum(_wrap(e[0] - h) ** 2)
    if len(e) > 1:
        same = np.sum(_wrap(e[1:] - e[:-1]) ** 2, axis=1)
        switched = np.sum(_wrap(alt[1:] - e[:-1]) ** 2, axis=1)
        state[1:] = switched < same
    out = np.where((np.cumsum(state) % 2 == 1)[:, None], alt, e)
    return unwrap_degrees(out, None if hint is None else np.asarray(hint, dtype=np.float64))


def unwrap_degrees(angles: np.ndarray, hint: np.ndarray | None = None) -> np.ndarray:
    """Angles (F, K) shifted by multiples of 360° so that no step exceeds 180°; frame 0 nearest ``hint`` (K,)."""
    a = np.array(angles, dtype=np.float64)
    if hint is not None and len(a):
        a[0] += 360.0 * np.round((hint - a[0]) / 360.0)
    return np.unwrap(a, period=360.0, axis=0) if len(a) > 1 else a
