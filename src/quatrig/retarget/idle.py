"""Dropping still frames at both ends of a clip (mocap takes start and end standing around)."""

from __future__ import annotations

import numpy as np

from ..errors import QuatrigError

__all__ = ["trim_idle", "idle_span"]


def idle_span(clip, threshold: float | None = None, *, joints=None) -> tuple[int, int]:
    """(first, last) frame index (inclusive) of the moving part of a clip.

    A frame is still when every joint's speed (world, clip units per second) is under ``threshold``
    (default 25 % of the figure's rest height per second, ≈ 0.4 m/s on a 1.7 m figure: above the jitter of
    hands and fingers in mocap of a figure standing still).  Speeds are
    central differences; the span runs from the first to the last moving frame.
    """
    from ..anim.contacts import figure_height

    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    sk = frames.skeleton
    thr = 0.25 * figure_height(sk) if threshold is None else float(threshold)
    if not thr > 0:
        raise QuatrigError(f"trim_idle: threshold must be > 0, got {threshold}")
    idx = slice(None) if joints is None else [sk.index(j) for j in joints]
    pos = frames.world_positions()[:, idx]
    if len(frames) < 2:
        return 0, len(frames) - 1
    v = np.linalg.norm(np.gradient(pos, frames.frame_times, axis=0), axis=-1).max(axis=1)
    moving = np.flatnonzero(v >= thr)
    if len(moving) == 0:
        return 0, -1
    return int(moving[0]), int(moving[-1])


def trim_idle(clip, threshold: float | None = None, *, keep: float = 0.0, joints=None):
    """The clip without its still frames at both ends.

    Parameters
    ----------
    clip : Clip
    threshold : float, optional
        Speed under which a frame is still (clip units per second); see :func:`idle_span`.
    keep : float
        Seconds of still frames kept before the motion starts and after it ends.
    joints : sequence of str, optional
        Only these joints count (default all).

    Returns
    -------
    FrameClip
        A clip of the kept frames (its ``start`` is the time of the first kept frame); a clip that never
        moves keeps its first frame only.

    Examples
    --------
    >>> from quatrig.anim import FrameClip
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> tr = np.broadcast_to(sk.offsets, (30, 31, 3)).copy()
    >>> tr[10:20, 0, 0] += np.linspace(0, 0.5, 10); tr[20:, 0, 0] += 0.5
    >>> out = trim_idle(FrameClip(sk, np.tile(sk.rest_rotations, (30, 1, 1)), tr, fps=30))
    >>> len(out), round(out.start * 30)
    (10, 10)
    """
    frames = clip if hasattr(clip, "rotations") else clip.to_frames()
    if keep < 0:
        raise QuatrigError(f"trim_idle: keep must be ≥ 0 seconds, got {keep}")
    a, b = idle_span(frames, threshold, joints=joints)
    if b < a:
        return frames.frames(slice(0, 1))
    pad = int(round(keep * frames.fps))
    a, b = max(0, a - pad), min(len(frames) - 1, b + pad)
    return frames.frames(slice(a, b + 1))
