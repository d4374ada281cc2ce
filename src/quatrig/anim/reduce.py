"""Keyframe reduction with a hierarchical error bound (in the manner of ozz-animation's optimizer).

Every channel (a joint's rotation or translation) is decimated with
Ramer–Douglas–Peucker against linear interpolation (slerp), at a tolerance
derived from the world-space ``tolerance``:

- a rotation error θ at joint a moves a descendant d by at most θ·|p_d - p_a|, so
  joint a's angular tolerance is ε_a / reach_a, reach_a the largest distance from
  a to any of its descendants over the clip (a joint with none is given the
  median bone length, so its orientation is still kept);
- along any root-to-leaf path the errors add up, so each animated channel gets
  ε_a = s · tolerance / M_a, M_a the largest number of animated channels on a path
  through a; a channel whose whole motion moves no joint by more than 10⁻⁶·tolerance
  is constant (one key, or no track when equal to rest).

The bound is then checked by forward kinematics at every *check time*: the
frames of a :class:`~quatrig.anim.FrameClip`; for keyframed input, a dense
resample (the key times plus a uniform grid at ≥ 30 fps or the key density, so
a cubic curve is held between its keys too).  The decimation runs on those same
samples.  If the check fails, the scale s is halved; after the first success it
is bisected upward (the per-path split is conservative), keeping the result
with the fewest keys that holds the bound.

RDP is vectorized over all channels at once and over every open segment of a
level: each pass costs O(channels × frames) numpy work.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import QuatrigError
from ..quat.interp import unroll
from .clip import Clip, FrameClip, KeyframeClip
from .tracks import Track

__all__ = ["reduce_clip", "ReductionStats", "decimate", "decimate_many", "check_times"]

#: A channel whose largest effect on any joint stays below this fraction of the tolerance is constant.
NEGLIGIBLE = 1e-6


class ReductionStats(NamedTuple):
    """What :func:`reduce_clip` did.

    Attributes
    ----------
    keys_before : int
        Keys of the source's varying channels: for a FrameClip, frames × (joints with a rotation — every
        joint but end sites, plus any end site whose rotation varies — plus joints whose translation
        varies), i.e. what a BVH file stores; for a KeyframeClip, its keys (:attr:`KeyframeClip.n_keys`).
    keys_after : int
        Keys of the result (:attr:`KeyframeClip.n_keys`).
    ratio : float
        keys_after / keys_before.
    max_error : float
        Largest world-position error of any joint at any check time (skeleton units).
    tolerance : float
    """

    keys_before: int
    keys_after: int
    ratio: float
    max_error: float
    tolerance: float


def _quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle between unit quaternions, accurate for tiny angles: 4 atan2(|a - s b|, |a + s b|)."""
    s = np.where(np.einsum("...i,...i->...", a, b) < 0, -1.0, 1.0)[..., None]
    return 4 * np.arctan2(np.linalg.norm(a - s * b, axis=-1), np.linalg.norm(a + s * b, axis=-1))


def _chord2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared chord |a - s b|², s = sign(a·b), of unit quaternions: (2 sin(θ/4))² for a rotation angle θ."""
    s = np.where(np.einsum("...i,...i->...", a, b) < 0, -1.0, 1.0)[..., None]
    d = a - s * b
    return np.einsum("...i,...i->...", d, d)


def decimate_many(times: np.ndarray, values: np.ndarray, tolerance, rotation: bool) -> np.ndarray:
    """Ramer–Douglas–Peucker of C channels at once → (C, F) bool mask of kept keys.

    Parameters
    ----------
    times : (F,) array_like
        Increasing sample times shared by the channels.
    values : (C, F, D) array_like
        C channels; D = 4 (unit quaternions, sign-continuous) when ``rotation``, else vectors.
    tolerance : float or (C,) array_like
        Largest error per channel: the angle (radians) between quaternions, or the distance.

    Returns
    -------
    (C, F) bool
        First and last samples always kept; between kept neighbours the linear
        interpolation (slerp) is within ``tolerance`` of every dropped sample.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> v = np.array([[[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1, 0], [4, 2, 0]]], float)
    >>> decimate_many(t, np.concatenate([v, 0 * v]), [0.1, 0.1], False).astype(int)
    array([[1, 0, 1, 0, 1],
           [1, 0, 0, 0, 1]])
    """
    times = np.asarray(times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    c, f = values.shape[:2]
    keep = np.zeros((c, f), dtype=bool)
    if f == 0 or c == 0:
        return keep
    keep[:, [0, -1]] = True
    if f <= 2:
        return keep
    tol = np.broadcast_to(np.asarray(tolerance, dtype=np.float64), (c,))
    flat_keep = keep.ravel()  # a view: channel n's samples are flat[n f : (n + 1) f]
    flat_v = values.reshape(c * f, -1)
    flat_t = np.tile(times, c)
    # compare squared distances, or squared chords |q - p|² = (2 sin(θ/4))² of the rotation angle θ
    bound = np.repeat((2 * np.sin(np.minimum(tol, 2 * np.pi) / 4)) ** 2 if rotation else tol**2, f)
    idx = np.arange(c * f)
    active = np.flatnonzero(~flat_keep)  # samples whose segment is not yet known to be good (sorted)
    for level in range(f):
        if len(active) == 0:
            break
        left_all = np.maximum.accumulate(np.where(flat_keep, idx, 0))
        right_all = np.minimum.accumulate(np.where(flat_keep, idx, c * f - 1)[::-1])[::-1]
        li = left_all[active]
        # segments: runs of equal left key in the sorted active list
        starts = np.flatnonzero(np.r_[True, li[1:] != li[:-1]])
        counts = np.diff(np.r_[starts, len(active)])
        sl = li[starts]
        sr = right_all[active[starts]]
        u = (flat_t[active] - np.repeat(flat_t[sl], counts)) / np.repeat(flat_t[sr] - flat_t[sl], counts)
        qa, qb = flat_v[sl], flat_v[sr]
        v = flat_v[active]
        if rotation:  # slerp with the segment's angle computed once per segment
            d = np.einsum("ij,ij->i", qa, qb)
            qb = np.where((d < 0)[:, None], -qb, qb)
            theta = np.arccos(np.minimum(np.abs(d), 1.0))
            st = np.sin(theta)
            small = st < 1e-6
            inv = np.where(small, 1.0, 1.0 / np.where(small, 1.0, st))
            th, iv, sm = np.repeat(theta, counts), np.repeat(inv, counts), np.repeat(small, counts)
            wa = np.where(sm, 1.0 - u, np.sin((1.0 - u) * th) * iv)
            wb = np.where(sm, u, np.sin(u * th) * iv)
            est = wa[:, None] * np.repeat(qa, counts, axis=0) + wb[:, None] * np.repeat(qb, counts, axis=0)
            est /= np.sqrt(np.einsum("ij,ij->i", est, est))[:, None]
            err = _chord2(est, v)  # monotonic in the angle
        else:
            a = np.repeat(qa, counts, axis=0)
            dv = a + (np.repeat(qb, counts, axis=0) - a) * u[:, None] - v
            err = np.einsum("ij,ij->i", dv, dv)
        err = np.where(err > bound[active], err, 0.0)
        seg_max = np.maximum.reduceat(err, starts)
        seg_max_each = np.repeat(seg_max, counts)
        if not np.any(seg_max > 0):
            break
        if level >= 64:  # a long chain of one-sided splits: keep every offending sample at once
            hit = err > 0
        else:
            hit = (err == seg_max_each) & (err > 0)
            h = np.flatnonzero(hit)  # ties (a held pose): only the first of each segment
            seg_of = np.repeat(np.arange(len(starts)), counts)[h]
            hit[h[1:][seg_of[1:] == seg_of[:-1]]] = False
        flat_keep[active[hit]] = True
        active = active[(seg_max_each > 0) & ~hit]
    return keep


def decimate(times: np.ndarray, values: np.ndarray, tolerance: float, rotation: bool) -> np.ndarray:
    """Indices of the keys Ramer–Douglas–Peucker keeps for one channel (first and last always kept).

    Error is the angle (radians) between quaternions for rotations, the distance for vectors.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> decimate(t, np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1, 0], [4, 2, 0]], float), 0.1, False)
    array([0, 2, 4])
    """
    values = np.asarray(values, dtype=np.float64)
    return np.flatnonzero(decimate_many(times, values[None], tolerance, rotation)[0])


def _reach(skeleton, positions: np.ndarray) -> np.ndarray:
    nj = len(skeleton)
    reach = np.zeros(nj)
    for j in range(nj):
        sub = skeleton.subtree(j)[1:]
        if sub:
            reach[j] = float(np.max(np.linalg.norm(positions[:, sub] - positions[:, j : j + 1], axis=-1)))
    lengths = skeleton.bone_lengths()
    floor = float(np.median(lengths[lengths > 0])) if np.any(lengths > 0) else 1.0
    return np.where(reach > 0, reach, floor)


def check_times(clip: Clip, max_samples: int = 2_000_000) -> np.ndarray:
    """Times at which :func:`reduce_clip` holds its bound: a FrameClip's frames; otherwise the key times
    plus a uniform grid at max(30 fps, key density) (capped so that times × joints ≤ ``max_samples``).

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> clip = KeyframeClip(humanoid(), {"Head": Track([0, 1], [[1, 0, 0, 0], [0, 0, 1, 0]], "cubic")})
    >>> len(check_times(clip))
    31
    """
    if isinstance(clip, FrameClip):
        return clip.frame_times
    keys = np.asarray(clip.frame_times, dtype=np.float64)
    if clip.duration <= 0:
        return keys[:1]
    rate = max(30.0, (len(keys) - 1) / clip.duration)
    n = int(np.ceil(clip.duration * rate - 1e-9)) + 1
    n = max(2, min(n, max_samples // max(1, len(clip.skeleton))))
    grid = np.minimum(clip.start + np.arange(n) * (clip.duration / (n - 1)), clip.end)
    return np.unique(np.concatenate([grid, keys]))


def _source_keys(clip: Clip, rot_varies: np.ndarray, tr_varies: np.ndarray) -> int:
    if isinstance(clip, KeyframeClip):
        return clip.n_keys
    sk = clip.skeleton
    n = len(clip) if isinstance(clip, FrameClip) else len(clip.frame_times)
    rot_channels = int(np.sum(~np.asarray(sk.end_sites) | rot_varies))
    return n * (rot_channels + int(np.sum(tr_varies)))


def reduce_clip(clip: Clip, tolerance: float, max_rounds: int = 12, refine: int = 4) -> KeyframeClip:
    """A KeyframeClip with fewer keys whose joints stay within ``tolerance`` of ``clip``'s.

    Parameters
    ----------
    clip : Clip
    tolerance : float
        Largest world-position error allowed for any joint at any check time
        (:func:`check_times`: every frame of a FrameClip; dense samples of keyframed
        input), in skeleton units (metres for the humanoid).
    max_rounds : int
        Halvings of the channel tolerances allowed before giving up.
    refine : int
        Upward bisection steps of the tolerance scale after the first success (0 = none).

    Returns
    -------
    KeyframeClip
        Linear tracks; ``.reduction`` and ``metadata['reduction']`` hold a :class:`ReductionStats`.

    Examples
    --------
    >>> from quatrig.anim.demos import wave
    >>> clip = wave()
    >>> small = clip.reduce(0.005)
    >>> small.reduction.max_error <= 0.005, small.reduction.ratio < 0.2
    (True, True)
    """
    tolerance = float(tolerance)
    if not np.isfinite(tolerance) or tolerance <= 0:
        raise QuatrigError(f"tolerance must be a positive number, got {tolerance}")
    sk = clip.skeleton
    nj = len(sk)
    times = check_times(clip)
    pose = clip.sample(times)
    rot = unroll(pose.rotations)
    trans = pose.translations
    world = sk.fk(rot, trans).positions
    reach = _reach(sk, world)
    rot_dev = np.max(_quat_angle(rot, rot[:1]), axis=0)  # (J,) largest turn away from the first sample
    tr_dev = np.max(np.linalg.norm(trans - trans[:1], axis=-1), axis=0)
    rot_animated = rot_dev * reach > NEGLIGIBLE * tolerance
    tr_animated = tr_dev > NEGLIGIBLE * tolerance
    # joint rotations move descendants only; translations move the joint and its descendants
    count = np.zeros(nj, dtype=np.int64)  # animated channels on the path root..j affecting j's position
    for j in range(nj):
        p = sk.parents[j]
        count[j] = (count[p] + int(rot_animated[p]) if p >= 0 else 0) + int(tr_animated[j])
    most = count.copy()  # largest count over the subtree (paths through j)
    for j in range(nj - 1, -1, -1):
        p = sk.parents[j]
        if p >= 0:
            most[p] = max(most[p], most[j])
    most = np.maximum(most, 1)
    keys_before = _source_keys(clip, rot_dev > 0, tr_dev > 0)
    rj, tj = np.flatnonzero(rot_animated), np.flatnonzero(tr_animated)
    const_r = [j for j in range(nj) if not rot_animated[j] and _quat_angle(rot[0, j], sk.rest_rotations[j]) > 0]
    const_t = [j for j in range(nj) if not tr_animated[j] and np.any(trans[0, j] != sk.offsets[j])]
    rot_c = np.ascontiguousarray(np.moveaxis(rot[:, rj], 1, 0))
    tr_c = np.ascontiguousarray(np.moveaxis(trans[:, tj], 1, 0))

    def attempt(scale: float):
        eps = tolerance * scale * (1 - 1e-3) / most
        rk = decimate_many(times, rot_c, eps[rj] / reach[rj], True)
        tk = decimate_many(times, tr_c, eps[tj], False)
        rtracks = {int(j): Track(times[rk[n]], rot_c[n, rk[n]]) for n, j in enumerate(rj)}
        ttracks = {int(j): Track(times[tk[n]], tr_c[n, tk[n]]) for n, j in enumerate(tj)}
        rtracks.update({j: Track(times[:1], rot[:1, j]) for j in const_r})
        ttracks.update({j: Track(times[:1], trans[:1, j]) for j in const_t})
        out = KeyframeClip(sk, rtracks, ttracks, name=clip.name, metadata=dict(clip.metadata), meshes=clip.meshes)
        err = float(np.max(np.linalg.norm(out.world_positions(times) - world, axis=-1)))
        return out, err

    scale, best = 1.0, None
    for _ in range(max_rounds):
        out, err = attempt(scale)
        if err <= tolerance:
            best = (out, err)
            break
        scale *= 0.5
    if best is None:
        raise QuatrigError(f"keyframe reduction could not reach tolerance {tolerance} (error {err})")
    # lo holds the bound; try larger scales for fewer keys when there is slack (error well below the
    # tolerance) and something to gain (most samples were dropped), i.e. when it is cheap and pays
    lo, hi = scale, scale * min(4.0, 2 * tolerance / max(err, 1e-300))
    samples = len(times) * (len(rj) + len(tj))
    steps = refine if (err <= 0.7 * tolerance and best[0].n_keys < 0.5 * samples) else 0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        out, err = attempt(mid)
        if err <= tolerance:
            lo = mid
            if out.n_keys <= best[0].n_keys:
                best = (out, err)
        else:
            hi = mid
    out, err = best
    kept = out.n_keys
    stats = ReductionStats(keys_before, kept, kept / max(keys_before, 1), err, tolerance)
    out.metadata["reduction"] = stats
    out.reduction = stats
    return out
