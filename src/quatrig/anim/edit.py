"""Clip editing: slice, reverse, time scaling, shifting, concatenation — each returns a new clip.

Dense clips (:class:`FrameClip`) stay dense; keyframed clips stay keyframed
(except :func:`concatenate`, which gives frames).  Every produced rotation
track is sign-continuous (:func:`quatrig.quat.unroll`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import QuatrigError
from .clip import Clip, FrameClip, KeyframeClip
from .interpolants import Linear, Step, StepLeft
from .tracks import Track

__all__ = ["slice_clip", "reverse", "scale_time", "shift", "concatenate"]

_EPS = 1e-9


def _frames(like: FrameClip, rotations, translations, fps=None, start=None) -> FrameClip:
    return FrameClip(like.skeleton, rotations, translations, fps=like.fps if fps is None else fps,
                     start=like.start if start is None else start, name=like.name, metadata=dict(like.metadata),
                     interpolation=like.interpolation, meshes=like.meshes)  # fmt: skip


def _keyframes(like: KeyframeClip, rot: dict, trans: dict, window=None) -> KeyframeClip:
    return KeyframeClip(like.skeleton, rot, trans, name=like.name, metadata=dict(like.metadata), window=window,
                        meshes=like.meshes)  # fmt: skip


def _map_tracks(clip: KeyframeClip, fn, window_fn=None) -> KeyframeClip:
    """Each track mapped by ``fn``; the clip's window (if any) by ``window_fn`` ((t0, t1) → (t0', t1'))."""
    window = None if (clip.window is None or window_fn is None) else window_fn(*clip.window)
    return _keyframes(clip, {j: fn(t) for j, t in clip.rotation_tracks.items()},
                      {j: fn(t) for j, t in clip.translation_tracks.items()}, window)  # fmt: skip


def _slice_track(tr: Track, t0: float, t1: float) -> Track:
    if not isinstance(tr.interpolation, (Step, StepLeft, Linear)):
        # cubic / squad: a segment's curve depends on the keys around it (tangents from neighbours), so keep
        # the keys of the segments containing t0 and t1 and one more on each side; the clip's window clamps
        # sampling to [t0, t1], so the result is the original curve exactly
        lo = max(0, int(np.searchsorted(tr.times, t0, side="right")) - 2)
        hi = min(len(tr), int(np.searchsorted(tr.times, t1, side="left")) + 2)
        sel = slice(lo, max(hi, lo + 1))
        tan = None if tr.tangents is None else tr.tangents[sel]
        return Track(tr.times[sel], tr.values[sel], tr.interpolation, tan)
    inside = (tr.times > t0 + _EPS) & (tr.times < t1 - _EPS)
    times = np.concatenate([[t0], tr.times[inside], [t1]]) if t1 > t0 else np.array([t0])
    ends = tr.sample(np.array([t0, t1]))
    if t1 > t0:
        values = np.concatenate([ends[:1], tr.values[inside], ends[1:]])
    else:
        values = ends[:1]
    return Track(times, values, tr.interpolation)


def slice_clip(clip: Clip, t0: float, t1: float) -> Clip:
    """The part of ``clip`` between ``t0`` and ``t1`` seconds (times kept, not shifted to 0).

    A FrameClip keeps the frames inside [t0, t1].  A KeyframeClip is exact for
    every interpolant: step and linear tracks keep the keys inside and get keys at
    t0 and t1 on their curves; cubic and squad tracks keep the keys that shape
    the curve inside (those of the segments containing t0 and t1 and one
    neighbour each side), and the result's ``window = (t0, t1)`` clamps sampling.
    Use :func:`shift` to start the result at 0.

    Parameters
    ----------
    clip : Clip
    t0, t1 : float
        Seconds, t0 ≤ t1; clamped to the clip's [start, end].

    Returns
    -------
    Clip
        A FrameClip for a FrameClip (frames (F', J, ·)), else a KeyframeClip spanning [t0, t1].

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> tr = Track([0, 1, 2, 3], [[0, 0, 0], [1, 0, 0], [0, 2, 0], [3, 0, 0]], "cubic")
    >>> clip = KeyframeClip(humanoid(), translations={"Hips": tr})
    >>> part = clip.slice(0.5, 2.5)
    >>> t = [0.7, 2.2]
    >>> part.start, part.end, bool(np.allclose(part.sample(t).translations, clip.sample(t).translations))
    (0.5, 2.5, True)
    """
    t0, t1 = float(t0), float(t1)
    if not (np.isfinite(t0) and np.isfinite(t1)) or t1 < t0:
        raise QuatrigError(f"slice needs finite t0 ≤ t1, got {t0}, {t1}")
    t0, t1 = max(t0, clip.start), min(t1, clip.end)
    if t1 < t0:
        raise QuatrigError(f"slice [{t0}, {t1}] is outside the clip [{clip.start}, {clip.end}]")
    if isinstance(clip, FrameClip):
        ft = clip.frame_times
        idx = np.flatnonzero((ft >= t0 - _EPS) & (ft <= t1 + _EPS))
        if len(idx) == 0:
            raise QuatrigError(f"no frame lies in [{t0}, {t1}]; the frames are 1/{clip.fps:g} s apart")
        return _frames(clip, clip.rotations[idx], clip.translations[idx], start=ft[idx[0]])
    if isinstance(clip, KeyframeClip):
        rot = {j: _slice_track(tr, t0, t1) for j, tr in clip.rotation_tracks.items()}
        trans = {j: _slice_track(tr, t0, t1) for j, tr in clip.translation_tracks.items()}
        return _keyframes(clip, rot, trans, window=(t0, t1))
    return slice_clip(clip.to_frames(), t0, t1)


def _reverse_track(tr: Track, s: float) -> Track:
    """The track played backwards: r(τ) = tr(s - τ), exactly (tangents swap in/out and change sign).

    A step track (v_k held on [t_k, t_{k+1})) becomes a left-continuous step track (v_k held on
    (s - t_{k+1}, s - t_k]) and back, so key instants keep their values both ways.
    """
    times = s - tr.times[::-1]
    interp = tr.interpolation
    if isinstance(interp, Step):
        interp = StepLeft()
    elif isinstance(interp, StepLeft):
        interp = Step()
    tangents = None if tr.tangents is None else -tr.tangents[::-1, ::-1]
    return Track(times, tr.values[::-1], interp, tangents)


def reverse(clip: Clip) -> Clip:
    """The clip played backwards over the same time span: pose(t) = original(start + end - t).

    Exact for every interpolant (step tracks become left-continuous ``'step-left'``
    tracks and back; cubic tangents swap in/out and change sign).

    Parameters
    ----------
    clip : Clip

    Returns
    -------
    Clip
        Same kind as ``clip`` (a FrameClip's frames (F, J, ·) reversed), same start and end.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> clip = KeyframeClip(humanoid(), translations={"Hips": Track([0, 2], [[0, 0, 0], [2, 0, 0]])})
    >>> clip.reverse().sample([[0.0, 0.5], [1.5, 2.0]]).translations[..., 0, 0]
    array([[2. , 1.5],
           [0.5, 0. ]])
    """
    if isinstance(clip, FrameClip):
        return _frames(clip, clip.rotations[::-1], clip.translations[::-1])
    if isinstance(clip, KeyframeClip):
        s = clip.start + clip.end
        return _map_tracks(clip, lambda tr: _reverse_track(tr, s), lambda a, b: (s - b, s - a))
    return reverse(clip.to_frames())


def scale_time(clip: Clip, factor: float) -> Clip:
    """Stretch time by ``factor`` about the clip's start (2 = twice as long, half the speed).

    A FrameClip keeps its frames at ``fps / factor``; a KeyframeClip moves its keys
    (tangents, per second, are divided by ``factor``): new(start + factor·τ) = old(start + τ).

    Parameters
    ----------
    clip : Clip
    factor : float
        > 0.

    Returns
    -------
    Clip
        Same kind; duration × factor.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> clip = KeyframeClip(humanoid(), translations={"Hips": Track([0, 2], [[0, 0, 0], [2, 0, 0]])})
    >>> slow = clip.scale_time(2.0)
    >>> slow.duration, slow.sample([1.0, 4.0]).translations[:, 0, 0]
    (4.0, array([0.5, 2. ]))
    """
    factor = float(factor)
    if not np.isfinite(factor) or factor <= 0:
        raise QuatrigError(f"time scale factor must be a positive number, got {factor}")
    if isinstance(clip, FrameClip):
        return _frames(clip, clip.rotations, clip.translations, fps=clip.fps / factor)
    if isinstance(clip, KeyframeClip):
        t0 = clip.start

        def fn(tr: Track) -> Track:
            tan = None if tr.tangents is None else tr.tangents / factor
            return Track(t0 + (tr.times - t0) * factor, tr.values, tr.interpolation, tan)

        return _map_tracks(clip, fn, lambda a, b: (t0 + (a - t0) * factor, t0 + (b - t0) * factor))
    return scale_time(clip.to_frames(), factor)


def shift(clip: Clip, dt: float) -> Clip:
    """The clip moved in time by ``dt`` seconds (``shift(c, -c.start)`` starts it at 0).

    Parameters
    ----------
    clip : Clip
    dt : float
        Seconds (finite); new(t + dt) = old(t).

    Returns
    -------
    Clip
        Same kind, start and end moved by ``dt``.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> clip = KeyframeClip(humanoid(), translations={"Hips": Track([1, 3], [[0, 0, 0], [2, 0, 0]])})
    >>> moved = clip.shift(-1)
    >>> moved.start, moved.sample(np.array([[0.5], [1.0]])).translations.shape
    (0.0, (2, 1, 31, 3))
    """
    dt = float(dt)
    if not np.isfinite(dt):
        raise QuatrigError(f"time shift must be finite, got {dt}")
    if isinstance(clip, FrameClip):
        return _frames(clip, clip.rotations, clip.translations, start=clip.start + dt)
    if isinstance(clip, KeyframeClip):
        return _map_tracks(clip, lambda tr: Track(tr.times + dt, tr.values, tr.interpolation, tr.tangents),
                           lambda a, b: (a + dt, b + dt))  # fmt: skip
    return shift(clip.to_frames(), dt)


def _same_skeleton(a, b) -> bool:
    return a.names == b.names and np.array_equal(a.parents, b.parents)


def concatenate(clips: Sequence[Clip], fps: float | None = None) -> FrameClip:
    """Clips one after the other as frames at ``fps`` (default: the first clip's, else 30).

    Each clip's first frame follows the previous clip's last frame by 1/fps (each
    clip framed by :meth:`Clip.to_frames`, so each contributes its pose at its own
    end).  Signs are made continuous across the joins (each joint's quaternions
    flipped where the next clip starts in the other hemisphere), so slerp between
    the last and first frames takes the short way.

    Parameters
    ----------
    clips : sequence of Clip
        Same skeleton (names and parents).
    fps : float, optional

    Returns
    -------
    FrameClip
        Σ frames of the parts, rotations (F, J, 4), translations (F, J, 3), starting at the first clip's start.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> a = FrameClip(sk, np.tile(sk.rest_rotations, (10, 1, 1)), fps=30)
    >>> b = FrameClip(sk, -np.tile(sk.rest_rotations, (5, 1, 1)), fps=30)
    >>> ab = concatenate([a, b])
    >>> len(ab), bool(np.all(ab.rotations[:, :, 0] > 0))  # signs continuous across the join
    (15, True)
    """
    clips = list(clips)
    if not clips:
        raise QuatrigError("concatenate needs at least one clip")
    sk = clips[0].skeleton
    for c in clips[1:]:
        if not _same_skeleton(sk, c.skeleton):
            raise QuatrigError(f"cannot concatenate clips of different skeletons ({clips[0].name!r}, {c.name!r})")
    fps = float(fps or getattr(clips[0], "fps", None) or 30.0)
    parts = [c.to_frames(fps) if not (isinstance(c, FrameClip) and c.fps == fps) else c for c in clips]
    rot = np.concatenate([p.rotations for p in parts])
    trans = np.concatenate([p.translations for p in parts])
    first = parts[0]
    return FrameClip(sk, rot, trans, fps=fps, start=first.start, name=first.name,
                     metadata=dict(first.metadata), meshes=first.meshes)  # fmt: skip
