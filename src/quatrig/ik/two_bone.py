"""Analytic two-bone IK (law of cosines) with a pole, soft reach, twist, weight and hinge limits."""

from __future__ import annotations

import math

import numpy as np

from ..errors import QuatrigError
from . import _kernels
from . import _math as m
from ._pose import check_points, check_pose, resolve_limits
from .limits import HINGE

__all__ = ["two_bone"]


def two_bone(
    skeleton,
    rotations,
    end,
    target,
    pole=None,
    *,
    mid=None,
    root=None,
    translations=None,
    limits=None,
    soft: float = 0.0,
    twist: float = 0.0,
    weight=1.0,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Place ``end`` at ``target`` by turning its grandparent (root) and parent (mid), analytically.

    The mid joint bends so that |end − root| equals the target distance d (law of cosines:
    cos θ = (l₁² + l₂² − d²) / (2 l₁ l₂)), about its hinge axis when its limit is a hinge, else about
    the limb's current bend axis; then the root turns the end onto the target, and turns the limb about
    the root→target axis so that the mid joint points toward ``pole`` (and by ``twist`` more).  Only
    the root's and mid's local rotations change; joints between them (twist bones) keep theirs.

    Parameters
    ----------
    skeleton : Skeleton
    rotations : (..., J, 4) array_like, (w, x, y, z) — local rotations (or a Pose)
    end : str or int
        The joint placed on the target (a foot, a hand).
    target : (..., 3) array_like
        World position, broadcast against the poses.
    pole : (..., 3) array_like, optional
        World position the mid joint bends toward (Blender pole target, Unity hint); on the limb's
        axis (or None) the bend plane is kept.
    mid, root : str or int, optional
        The bending joints (default the end's parent and grandparent).
    translations : (..., J, 3) array_like, optional
        Local translations as :meth:`Skeleton.fk` takes them (root motion).
    limits : Limits, False or None
        None uses ``skeleton.limits``; False none.  A hinge on mid is respected exactly (the bend is
        about its axis, inside its range); other limits of root and mid are applied after solving
        (the end may then stop short of the target).
    soft : float in [0, 1)
        Soft reach: over the last ``soft`` fraction of the limb's length the extension slows
        exponentially (no snap at full extension).
    twist : float
        Extra turn (radians) of the limb about the root→target axis.
    weight : float or (...,) array_like in [0, 1]
        Blend (slerp) from the input rotations (0) to the solution (1).
    out : (..., J, 4) float64 ndarray, optional
        Written and returned instead of a new array (as ozz-animation's jobs take their output): a call
        on a preallocated ``out`` allocates nothing per pose.  ``out`` may be ``rotations`` itself (the
        same array: solved in place); an ``out`` that overlaps ``rotations`` otherwise is refused.

    Returns
    -------
    (..., J, 4) ndarray
        New local rotations (``out`` when given).  Unreachable targets give the limb straight toward the
        target; a target on the root or a pole on the limb's axis give a defined pose, never NaN.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> goal = [0.3, 0.2, 0.2]
    >>> r = two_bone(sk, None, "LeftFoot", goal, pole=[0.1, 0.5, 1.0])
    >>> sk.world_positions(r)[sk.index("LeftFoot")].round(6).tolist()
    [0.3, 0.2, 0.2]
    >>> r = two_bone(sk, sk.rest_pose((5,)).rotations, "LeftFoot", np.tile(goal, (5, 1)))
    >>> r.shape
    (5, 31, 4)
    >>> buf = np.empty((5, len(sk), 4))                  # preallocated once, reused every frame
    >>> two_bone(sk, sk.rest_pose((5,)).rotations, "LeftFoot", np.tile(goal, (5, 1)), out=buf) is buf
    True
    >>> bool(np.array_equal(buf, r))
    True
    """
    sk = skeleton
    rot, trans, lead = check_pose(sk, rotations, translations)
    e = sk.index(end)
    mj = int(sk.parents[e]) if mid is None else sk.index(mid)
    if mj < 0:
        raise QuatrigError(f"two_bone: end joint {sk.names[e]!r} has no parent to bend")
    rj = int(sk.parents[mj]) if root is None else sk.index(root)
    if rj < 0:
        raise QuatrigError(f"two_bone: mid joint {sk.names[mj]!r} has no parent to turn")
    path = sk.ancestors(e)[::-1] + [e]  # from the tree's root down to the end: all that FK needs
    if mj not in path[:-1] or rj not in path[: path.index(mj)]:
        raise QuatrigError(
            f"two_bone: expected root {sk.names[rj]!r} above mid {sk.names[mj]!r} above end {sk.names[e]!r}"
        )
    if not 0.0 <= float(soft) < 1.0:
        raise QuatrigError(f"two_bone: soft must be in [0, 1), got {soft}")
    tgt = check_points(target, "target", lead)
    lead = np.broadcast_shapes(lead, tgt.shape[:-1])
    pl = None if pole is None else check_points(pole, "pole", lead)
    if pl is not None:
        lead = np.broadcast_shapes(lead, pl.shape[:-1])
    w = np.asarray(weight, dtype=np.float64)
    if not np.all(np.isfinite(w)) or np.any((w < 0) | (w > 1)):
        raise QuatrigError("two_bone: weight must be in [0, 1]")
    lead = np.broadcast_shapes(lead, w.shape)
    lim = resolve_limits(sk, limits)
    nj = len(sk)
    out, in_place = _check_out(out, lead + (nj, 4), rot)

    n = math.prod(lead)
    trans = sk.offsets if trans is None else trans
    clamp = lim is not None and bool(np.any(lim.kind[[rj, mj]]))
    blend = not np.all(w == 1.0)
    hinged = lim is not None and lim.kind[mj] == HINGE
    if _kernels.use_numba(n):
        rot_n = np.broadcast_to(rot, lead + (nj, 4)).reshape(n, nj, 4)  # views for one broadcast pose
        out_n = out.reshape(n, nj, 4, copy=False)
        if clamp or blend:
            new_root, new_mid = np.empty((n, 4)), np.empty((n, 4))
        else:  # written straight into the output
            new_root, new_mid = out_n[:, rj], out_n[:, mj]
        hinge = (lim.rest[mj], lim.axis[mj], lim.twist[mj, 0], lim.twist[mj, 1]) if hinged else None
        _kernels.two_bone_pose(
            rot_n, np.broadcast_to(trans, lead + (nj, 3)).reshape(n, nj, 3), path, path.index(rj), path.index(mj),
            np.broadcast_to(tgt, lead + (3,)).reshape(n, 3),
            None if pl is None else np.broadcast_to(pl, lead + (3,)).reshape(n, 3), hinge, float(soft), float(twist),
            not in_place, out_n, new_root, new_mid,
        )  # fmt: skip
        if not (clamp or blend):
            return out
        new_root, new_mid = new_root.reshape(lead + (4,)), new_mid.reshape(lead + (4,))
        rot = np.broadcast_to(rot, lead + (nj, 4))
    else:
        rot = np.broadcast_to(rot, lead + (nj, 4))
        frames = _path_fk(rot, np.broadcast_to(trans, lead + (nj, 3)), path, path.index(rj), path.index(mj))
        new_root, new_mid = _solve_frames(
            *frames, rot[..., mj, :], np.broadcast_to(tgt, lead + (3,)),
            None if pl is None else np.broadcast_to(pl, lead + (3,)), lim, mj, float(soft), float(twist), False,
        )  # fmt: skip
        if not in_place:
            out[...] = rot
    if clamp:
        new_root, new_mid = _clamp_pair(lim, np.stack([new_root, new_mid], axis=-2), rj, mj)
    if blend:
        new_root = m.slerp(rot[..., rj, :], new_root, w)
        new_mid = m.slerp(rot[..., mj, :], new_mid, w)
    out[..., rj, :] = new_root
    out[..., mj, :] = new_mid
    return out


def _check_out(out, shape: tuple, rot: np.ndarray) -> tuple[np.ndarray, bool]:
    """(the output array, whether it is ``rot`` itself): a new array when ``out`` is None."""
    if out is None:
        return np.empty(shape), False
    if not isinstance(out, np.ndarray) or out.shape != shape:
        found = f"shape {out.shape}" if isinstance(out, np.ndarray) else type(out).__name__
        raise QuatrigError(f"two_bone: expected out as an array of shape {shape}, got {found}")
    if out.dtype != np.float64 or not out.flags.writeable:
        state = "writable" if out.flags.writeable else "read-only"
        raise QuatrigError(f"two_bone: expected out as a writable float64 array, got a {state} {out.dtype} one")
    try:
        out.reshape(math.prod(shape[:-2]), *shape[-2:], copy=False)
    except ValueError:
        raise QuatrigError("two_bone: out must be viewable as (N, J, 4) rows (e.g. C-contiguous)") from None
    same = (
        rot.shape == out.shape
        and rot.strides == out.strides
        and rot.__array_interface__["data"][0] == out.__array_interface__["data"][0]
    )
    if not same and np.may_share_memory(out, rot):
        raise QuatrigError(
            "two_bone: out overlaps the rotations without being them; pass out=rotations (in place) or a separate array"
        )
    return out, same


def _path_fk(rot, trans, path, ir: int, im: int):
    """World frames two-bone needs, by FK along ``path`` (a root down to the end joint) only: the world
    rotations of the root's parent, the root, the mid's parent and the mid, the world positions of the root,
    the mid and the end (the same steps as the numba kernel)."""
    j = path[0]
    wrot, pos = rot[..., j, :], trans[..., j, :]
    pr = m.IDENTITY
    for k, j in enumerate(path):
        if k > 0:
            pos = pos + m.rot(wrot, trans[..., j, :])
            if k == ir:
                pr = wrot
            if k == im:
                pm = wrot
            wrot = m.qmul(wrot, rot[..., j, :])
        if k == ir:
            wr, a = wrot, pos
        if k == im:
            wm, b = wrot, pos
    return pr, wr, pm, wm, a, b, pos


def _clamp_pair(lim, both, rj, mj):
    js = np.array([rj, mj])
    c = lim.clamp_joints(both, js) if np.any(lim.kind[js]) else both
    return c[..., 0, :], c[..., 1, :]


def solve_two_bone(sk, rot, world_rot, world_pos, rj, mj, e, tgt, pole, lim, soft, twist, numba=None):
    """New local rotations of root and mid, (..., 4) each (trusted, broadcast input); through the numba
    kernel for large batches (same answers to rounding)."""
    pm = int(sk.parents[mj])
    pr = int(sk.parents[rj])
    w_r, w_m, w_pm = world_rot[..., rj, :], world_rot[..., mj, :], world_rot[..., pm, :]
    w_pr = world_rot[..., pr, :] if pr >= 0 else m.IDENTITY
    a, b, c = world_pos[..., rj, :], world_pos[..., mj, :], world_pos[..., e, :]
    return _solve_frames(w_pr, w_r, w_pm, w_m, a, b, c, rot[..., mj, :], tgt, pole, lim, mj, soft, twist, numba)


def _solve_frames(w_pr, w_r, w_pm, w_m, a, b, c, r_mid, tgt, pole, lim, mj, soft, twist, numba=None):
    hinged = lim is not None and lim.kind[mj] == HINGE
    lead = tgt.shape[:-1]
    n = math.prod(lead)
    if numba or (numba is None and _kernels.use_numba(n)):

        def rows(x, w):
            return np.broadcast_to(x, lead + (w,)).reshape(n, w)

        hinge = (lim.rest[mj], lim.axis[mj], lim.twist[mj, 0], lim.twist[mj, 1]) if hinged else None
        new_root, new_mid = _kernels.two_bone_rows(
            rows(w_pr, 4), rows(w_r, 4), rows(w_pm, 4), rows(w_m, 4), rows(r_mid, 4), rows(a, 3), rows(b, 3),
            rows(c, 3), rows(tgt, 3), None if pole is None else rows(pole, 3), hinge, soft, twist,
        )  # fmt: skip
        return new_root.reshape(lead + (4,)), new_mid.reshape(lead + (4,))
    if hinged:
        # start from the hinge's own rotation (project the mid onto its hinge)
        r_mid2 = lim.clamp_joints(r_mid[..., None, :], np.array([mj]))[..., 0, :]
        w_m2 = m.qmul(w_pm, r_mid2)
        c = b + m.rot(w_m2, m.rot(m.qconj(w_m), c - b))
        w_m, r_mid = w_m2, r_mid2
        frame = m.qmul(w_pm, lim.rest[mj])
        h = m.unit(m.rot(frame, np.broadcast_to(lim.axis[mj], frame.shape[:-1] + (3,))))
    x, y = b - a, c - b
    l1, l2 = m.norm(x), m.norm(y)
    if not hinged:
        h = m.cross(x, y)
        fallback = m.cross(x, pole - a) if pole is not None else np.zeros_like(x)
        fallback = m.unit(fallback, m.perpendicular(m.unit(x, np.array([0.0, 1.0, 0.0]))))
        h = m.unit(h, fallback)
    # desired root→end distance (soft near full extension, inside [|l1 - l2|, l1 + l2])
    to_t = tgt - a
    dist = m.norm(to_t)
    length = l1 + l2
    if soft > 0:
        ds = soft * length
        da = length - ds
        over = dist > da
        soft_d = da + ds * (1.0 - np.exp(-(dist - da) / np.where(ds > 0, ds, 1.0)))
        dist_eff = np.where(over & (ds > 0), soft_d, dist)
    else:
        dist_eff = dist
    d = np.clip(dist_eff, np.abs(l1 - l2), length)
    # bend the mid about h by φ so that |c(φ) - a| = d:  x·R(φ)y = k + A cos φ + B sin φ
    y_par = m.dot(y, h)[..., None] * h
    y_perp = y - y_par
    k = m.dot(x, y_par)
    big_a = m.dot(x, y_perp)
    big_b = m.dot(x, m.cross(h, y_perp))
    amp = np.sqrt(big_a * big_a + big_b * big_b)
    g = 0.5 * (d * d - l1 * l1 - l2 * l2)
    cosv = np.clip((g - k) / np.where(amp > 1e-300, amp, 1.0), -1.0, 1.0)
    bendable = amp > 1e-12 * np.maximum(l1 * l2, 1e-300)
    if hinged:
        # in angles: the two solutions φ0 ± acos(cosv), each clamped to the hinge's range; the one that
        # reaches d best (the smaller change when both do)
        phi0 = np.arctan2(big_b, big_a)
        spread = np.where(d >= length, 0.0, np.arccos(cosv))  # full extension: exactly straight
        cands = _wrap(np.stack([phi0 + spread, phi0 - spread], axis=-1))
        frame_d = m.qmul(m.qconj(lim.rest[mj]), r_mid)
        frame_d = np.where(frame_d[..., :1] < 0, -frame_d, frame_d)
        theta = 2.0 * np.arctan2(m.dot(frame_d[..., 1:], lim.axis[mj]), frame_d[..., 0])
        lo, hi = lim.twist[mj]
        cands = np.clip(theta[..., None] + cands, lo, hi) - theta[..., None]
        reach2 = (
            l1[..., None] ** 2
            + l2[..., None] ** 2
            + 2 * (k[..., None] + big_a[..., None] * np.cos(cands) + big_b[..., None] * np.sin(cands))
        )
        err = np.abs(np.sqrt(np.maximum(reach2, 0.0)) - d[..., None])
        score = err + 1e-9 * np.abs(cands)
        pick = np.argmin(score, axis=-1)
        phi = np.where(bendable, np.take_along_axis(cands, pick[..., None], axis=-1)[..., 0], 0.0)
        bend = m.axis_angle(h, phi)
    else:
        # no trigonometry: cos/sin of φ0 ± s from cos φ0 = A/amp, sin φ0 = B/amp, cos s = cosv; both solutions
        # reach d, so take the smaller turn (the larger cosine; the first on a tie)
        inv = 1.0 / np.where(amp > 1e-300, amp, 1.0)
        c0, s0 = big_a * inv, big_b * inv
        full = d >= length
        cs = np.where(full, 1.0, cosv)
        ss = np.where(full, 0.0, np.sqrt(np.maximum(1.0 - cosv * cosv, 0.0)))
        cos1, sin1 = c0 * cs - s0 * ss, s0 * cs + c0 * ss
        cos2, sin2 = c0 * cs + s0 * ss, s0 * cs - c0 * ss
        first = cos1 >= cos2
        cphi = np.where(bendable, np.where(first, cos1, cos2), 1.0)
        sphi = np.where(bendable, np.where(first, sin1, sin2), 0.0)
        bend = _half_turn_quat(h, cphi, sphi)
    new_mid = m.qmul(m.qconj(w_pm), m.qmul(bend, w_m))
    c1 = b + m.rot(bend, y)
    # turn the root: end onto the target direction
    end_dir = m.unit(c1 - a, m.unit(x, np.array([0.0, 1.0, 0.0])))
    tdir = m.unit(to_t, end_dir)
    q = m.between(c1 - a, tdir)
    # swivel about the root→target axis: the mid toward the pole (the turn about tdir taking the mid's
    # offset onto the pole's, both ⊥ tdir), then the extra twist
    swivel = np.broadcast_to(m.IDENTITY, q.shape)
    if pole is not None:
        b1 = m.rot(q, x)
        mp = b1 - m.dot(b1, tdir)[..., None] * tdir
        pp = (pole - a) - m.dot(pole - a, tdir)[..., None] * tdir
        nm, npp = m.norm(mp), m.norm(pp)
        ok = (nm > 1e-9 * np.maximum(l1, 1e-300)) & (npp > 1e-12)
        w = nm * npp + m.dot(mp, pp)
        axis_part = m.dot(tdir, m.cross(mp, pp))
        opposite = w <= 1e-12 * np.maximum(nm * npp, 1e-300)
        sw = np.concatenate([np.where(opposite, 0.0, w)[..., None],
                             np.where(opposite, 1.0, axis_part)[..., None] * tdir], axis=-1)  # fmt: skip
        swivel = np.where(ok[..., None], m.qnormalize(sw), m.IDENTITY)
    if twist:
        swivel = m.qmul(m.axis_angle(tdir, np.full(tdir.shape[:-1], float(twist))), swivel)
    big_q = m.qmul(swivel, q)
    new_root = m.qmul(m.qconj(w_pr), m.qmul(big_q, w_r))
    return m.qnormalize(new_root), m.qnormalize(new_mid)


def _half_turn_quat(h, cphi, sphi):
    """Rotation by φ about the unit h from cos φ and sin φ: normalize(1 + cos φ, sin φ h); (0, h) at φ = π."""
    w = 1.0 + cphi
    half = w < 1e-12
    q = np.concatenate([np.where(half, 0.0, w)[..., None], np.where(half, 1.0, sphi)[..., None] * h], axis=-1)
    return m.qnormalize(q)


def _wrap(x):
    return (x + np.pi) % (2 * np.pi) - np.pi
