"""Keyframe reduction with a hierarchical error bound (in the manner of ozz-animation's optimizer).

Every channel (a joint's rotation or translation) is decimated on its own with
Ramer–Douglas–Peucker against linear interpolation (slerp), at a tolerance
derived from the world-space ``tolerance``:

- a rotation error θ at joint a moves a descendant d by at most θ·|p_d - p_a|, so
  joint a's angular tolerance is ε_a / reach_a, reach_a the largest distance from
  a to any of its descendants over the clip (a joint with none is given the
  median bone length, so its orientation is still kept);
- along any root-to-leaf path the errors add up, so each animated channel gets
  ε_a = tolerance / M_a, M_a the largest number of animated channels on a path
  through a; constant channels cost nothing (one key, or no track when equal to rest).

Then the bound is checked by forward kinematics at every original frame; if it
does not hold (it should), all channel tolerances are halved and it runs again.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import QuatrigError
from ..quat.interp import unroll
from .clip import Clip, KeyframeClip
from .interpolants import _slerp_unit
from .tracks import Track

__all__ = ["reduce_clip", "ReductionStats", "decimate"]


class ReductionStats(NamedTuple):
    """What :func:`reduce_clip` did.

    Attributes
    ----------
    keys_before, keys_after : int
        Keys of all channels (frames × 2 × joints for dense clips) before and after.
    ratio : float
        keys_after / keys_before.
    max_error : float
        Largest world-position error of any joint at any original frame (skeleton units).
    tolerance : float
    """

    keys_before: int
    keys_after: int
    ratio: float
    max_error: float
    tolerance: float


def _error(times, values, i, j, rotation: bool) -> np.ndarray:
    """Error at frames i+1..j-1 of the linear interpolation between keys i and j."""
    u = (times[i + 1 : j] - times[i]) / (times[j] - times[i])
    seg = values[i + 1 : j]
    if rotation:
        est = _slerp_unit(values[i][None], values[j][None], u)
        d = np.abs(np.sum(est * seg, axis=-1))
        return 2 * np.arccos(np.minimum(d, 1.0))
    est = values[i] + (values[j] - values[i]) * u[:, None]
    return np.linalg.norm(est - seg, axis=-1)


def decimate(times: np.ndarray, values: np.ndarray, tolerance: float, rotation: bool) -> np.ndarray:
    """Indices of the keys Ramer–Douglas–Peucker keeps (iterative; first and last always kept).

    Error is the angle (radians) between quaternions for rotations, the distance for vectors.

    Examples
    --------
    >>> t = np.arange(5.0)
    >>> decimate(t, np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 1, 0], [4, 2, 0]], float), 0.1, False)
    array([0, 2, 4])
    """
    n = len(times)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        err = _error(times, values, i, j, rotation)
        k = int(np.argmax(err))
        if err[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack.append((i, m))
            stack.append((m, j))
    return np.flatnonzero(keep)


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


def reduce_clip(clip: Clip, tolerance: float, max_rounds: int = 6) -> KeyframeClip:
    """A KeyframeClip with fewer keys whose joints stay within ``tolerance`` of ``clip``'s.

    Parameters
    ----------
    clip : Clip
    tolerance : float
        Largest world-position error allowed for any joint at any of the clip's
        frames (:attr:`Clip.frame_times`), in skeleton units (metres for the humanoid).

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
    times = clip.frame_times
    pose = clip.sample(times)
    rot = unroll(pose.rotations)
    trans = pose.translations
    world = sk.fk(rot, trans).positions
    reach = _reach(sk, world)
    rot_animated = np.max(1 - np.abs(np.sum(rot * rot[:1], axis=-1)), axis=0) > 1e-15
    tr_animated = np.max(np.abs(trans - trans[:1]), axis=(0, 2)) > 1e-12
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
    keys_before = len(times) * 2 * nj
    scale = 1.0
    for _ in range(max_rounds):
        eps = tolerance * scale / most
        rtracks, ttracks = {}, {}
        for j in range(nj):
            if rot_animated[j]:
                k = decimate(times, rot[:, j], eps[j] / reach[j], True)
                rtracks[j] = Track(times[k], rot[k, j])
            elif not np.allclose(rot[0, j], sk.rest_rotations[j], atol=1e-12) and not np.allclose(
                -rot[0, j], sk.rest_rotations[j], atol=1e-12
            ):
                rtracks[j] = Track(times[:1], rot[:1, j])
            if tr_animated[j]:
                k = decimate(times, trans[:, j], eps[j], False)
                ttracks[j] = Track(times[k], trans[k, j])
            elif not np.allclose(trans[0, j], sk.offsets[j], atol=1e-12, rtol=0):
                ttracks[j] = Track(times[:1], trans[:1, j])
        out = KeyframeClip(sk, rtracks, ttracks, name=clip.name, metadata=dict(clip.metadata))
        got = out.world_positions(times)
        err = float(np.max(np.linalg.norm(got - world, axis=-1)))
        if err <= tolerance:
            break
        scale *= 0.5
    else:  # pragma: no cover - the bound is a theorem; rounding would need to be extreme
        raise QuatrigError(f"keyframe reduction could not reach tolerance {tolerance} (error {err})")
    kept = out.n_keys
    stats = ReductionStats(keys_before, kept, kept / keys_before, err, tolerance)
    out.metadata["reduction"] = stats
    out.reduction = stats
    return out
