"""Foot contacts: when a joint rests on the ground, and how much it slides while it does.

One detector shared by foot locking (``quatrig.ik``), retargeting checks and dataset features.
A joint is in contact at a frame when it is **low** (height above the ground under a threshold) and
**slow** (speed under a threshold); a hysteresis band keeps a contact from flickering on and off
while the foot hovers at the thresholds, and contacts shorter than ``min_duration`` are dropped.

Heights are along +Y (Y up); the ground is estimated from the clip (a low percentile of the lowest
foot's height) unless given.  Thresholds default to fractions of the figure's rest height, so the
same call works in metres (glTF, the humanoid) and centimetres (CMU BVH).  numpy only, vectorized
over frames and joints (the hysteresis is a forward fill of the last decisive frame, no loop).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import QuatrigError

__all__ = ["Contacts", "contacts", "foot_joints", "skating", "figure_height"]

_FOOT = re.compile(r"(foot|ankle|toe|ball)", re.IGNORECASE)
_END = re.compile(r"(_?end(site)?|_end\d*|end$|site$|_nub$|nub$|tip$)", re.IGNORECASE)


def figure_height(skeleton) -> float:
    """Height of the skeleton's rest pose along Y (top joint minus bottom joint), in its units (> 0)."""
    y = skeleton.world_positions()[:, 1]
    h = float(y.max() - y.min())
    if not h > 0:
        ext = np.ptp(skeleton.world_positions(), axis=0)
        h = float(ext.max())
    return h if h > 0 else 1.0


def foot_joints(skeleton) -> tuple[str, ...]:
    """Names of the joints that touch the ground when walking: feet/ankles and toes (End Sites excluded).

    Recognised by name (``foot``, ``ankle``, ``toe``, ``ball``, any case: CMU ``LeftFoot``/``LeftToeBase``,
    Mixamo ``mixamorig:LeftToeBase``, Unreal ``foot_l``/``ball_l``, SMPL ``L_Ankle``/``left_foot``).  When no
    name matches, the lowest non-End-Site leaf's parent on each side of the root is used.

    Examples
    --------
    >>> from quatrig.figures import humanoid
    >>> foot_joints(humanoid())
    ('LeftFoot', 'LeftToe', 'RightFoot', 'RightToe')
    """
    ends = np.asarray(skeleton.end_sites, dtype=bool)
    names = [n for k, n in enumerate(skeleton.names) if not ends[k] and _FOOT.search(n) and not _END.search(n)]
    if names:
        return tuple(names)
    # structural fallback: the two lowest joints in the rest pose that are not End Sites
    y = skeleton.world_positions()[:, 1]
    order = [k for k in np.argsort(y, kind="stable") if not ends[k]]
    return tuple(skeleton.names[k] for k in order[:2])


@dataclass(frozen=True)
class Contacts:
    """Contact intervals of some joints over a clip's frames.

    Attributes
    ----------
    joints : tuple of str
        The K joints, in the order of the mask's columns.
    times : (F,) float64 ndarray
        Seconds of each frame.
    mask : (F, K) bool ndarray
        True where the joint is in contact.
    ground : (K,) float64 ndarray
        Height (Y) of each joint when planted, in the clip's units (see :func:`contacts`).
    """

    joints: tuple[str, ...]
    times: np.ndarray
    mask: np.ndarray
    ground: np.ndarray

    def intervals(self, joint: str | int) -> list[tuple[int, int]]:
        """Contacts of one joint as (first frame, last frame) pairs, inclusive, in time order."""
        k = self.joints.index(joint) if isinstance(joint, str) else int(joint)
        m = np.concatenate([[False], self.mask[:, k], [False]]).astype(np.int8)
        d = np.diff(m)
        starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
        return list(zip(starts.tolist(), stops.tolist(), strict=True))

    def count(self) -> np.ndarray:
        """(K,) number of contact intervals (foot plants, i.e. steps) per joint."""
        m = self.mask.astype(np.int8)
        return (np.diff(m, axis=0, prepend=0) == 1).sum(axis=0)

    def __repr__(self) -> str:
        frac = ", ".join(f"{j} {p:.0%}" for j, p in zip(self.joints, self.mask.mean(axis=0), strict=True))
        return f"Contacts({len(self.times)} frames: {frac})"


def _positions_at(clip, joints, times):
    sk = clip.skeleton
    idx = [sk.index(j) for j in joints]
    if times is None:
        times = clip.frame_times
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    pos = clip.world_positions(times)[:, idx]
    return times, pos


def _speeds(pos: np.ndarray, times: np.ndarray, horizontal: bool) -> np.ndarray:
    """(F, K) speed of each joint (central differences), horizontal (X, Z) only if asked."""
    if len(times) < 2:
        return np.zeros(pos.shape[:2])
    p = pos[..., [0, 2]] if horizontal else pos
    v = np.gradient(p, times, axis=0)
    return np.linalg.norm(v, axis=-1)


def _hysteresis(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """State per frame: True after an ``on`` frame until the next ``off`` frame (on wins ties)."""
    f = on.shape[0]
    decisive = on | off
    idx = np.where(decisive, np.arange(f)[:, None], -1)
    last = np.maximum.accumulate(idx, axis=0)
    cols = np.arange(on.shape[1])[None, :]
    state = np.where(last >= 0, on[np.clip(last, 0, None), cols], False)
    return state


def _drop_short(mask: np.ndarray, min_frames: int) -> np.ndarray:
    if min_frames <= 1:
        return mask
    out = mask.copy()
    for k in range(mask.shape[1]):  # a loop over joints, not frames
        m = np.concatenate([[False], mask[:, k], [False]]).astype(np.int8)
        d = np.diff(m)
        starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        short = stops - starts < min_frames
        for s, e in zip(starts[short], stops[short], strict=True):
            out[s:e, k] = False
    return out


def contacts(
    clip,
    joints=None,
    *,
    height: float | None = None,
    speed: float | None = None,
    ground: float | None = None,
    hysteresis: float = 0.5,
    min_duration: float = 0.05,
    times=None,
) -> Contacts:
    """Detect ground contacts of ``joints`` over a clip (height and speed thresholds with hysteresis).

    Parameters
    ----------
    clip : Clip
    joints : sequence of str or int, optional
        Default :func:`foot_joints` of the clip's skeleton.
    height : float, optional
        A joint is low when its height above ``ground`` is under this (clip units).  Default 6 % of the
        figure's rest height (≈ 10 cm on a 1.7 m figure).
    speed : float, optional
        A joint is slow when its speed (3-D, units per second) is under this.  Default 35 % of the figure's
        rest height per second (≈ 0.6 m/s).
    ground : float, optional
        Ground height (Y).  Default: the 2nd percentile of the lowest tested joint's height over the clip.
        Each joint's height is measured from its own planted level: its 2nd-percentile height, when that
        is within 15 % of the figure's height of the ground (an ankle rests ~8 cm above a toe), else the
        ground (a foot held up the whole clip is never planted).
    hysteresis : float
        Width of the band, as a fraction of each threshold: a contact starts when the joint is under both
        thresholds and ends when it exceeds either by this fraction (0: no band).
    min_duration : float
        Contacts shorter than this (seconds) are dropped.
    times : (F,) array_like, optional
        Times to test (default: the clip's frames).

    Returns
    -------
    Contacts
        ``mask`` (F, K) bool, True in contact.

    Examples
    --------
    >>> from quatrig.anim import demos
    >>> c = contacts(demos.wave())
    >>> c.joints, bool(c.mask.all())   # the wave demo stands still: both feet always planted
    (('LeftFoot', 'LeftToe', 'RightFoot', 'RightToe'), True)
    """
    sk = clip.skeleton
    if joints is None:
        joints = foot_joints(sk)
    joints = tuple(sk.names[sk.index(j)] for j in ([joints] if isinstance(joints, (str, int)) else joints))
    if not joints:
        raise QuatrigError("contacts: expected at least one joint")
    if hysteresis < 0:
        raise QuatrigError(f"contacts: hysteresis must be ≥ 0, got {hysteresis}")
    h = figure_height(sk)
    height = 0.06 * h if height is None else float(height)
    speed = 0.35 * h if speed is None else float(speed)
    if not (height > 0 and speed > 0):
        raise QuatrigError(f"contacts: height and speed thresholds must be > 0, got {height} and {speed}")
    t, pos = _positions_at(clip, joints, times)
    return _detect(joints, t, pos, h, height, speed, ground, hysteresis, min_duration)


def _detect(joints, t, pos, h, height, speed, ground, hysteresis, min_duration) -> Contacts:
    """:func:`contacts` on the joints' world positions ``pos`` (F, K, 3) at times ``t`` (F,), figure height h."""
    y = pos[..., 1]
    if ground is None:
        ground = float(np.percentile(y.min(axis=1), 2.0))
    own = np.percentile(y, 2.0, axis=0)
    level = np.where(own - ground <= 0.15 * h, np.maximum(own, ground), ground)
    above = y - level
    v = _speeds(pos, t, horizontal=False)
    on = (above < height) & (v < speed)
    off = (above > height * (1 + hysteresis)) | (v > speed * (1 + hysteresis))
    mask = _hysteresis(on, off)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    mask = _drop_short(mask, int(np.ceil(min_duration / dt - 1e-9)) if dt > 0 else 1)
    return Contacts(joints, t, mask, level)


def skating(clip, contact: Contacts | None = None) -> np.ndarray:
    """Foot skating: mean horizontal speed (X, Z; clip units per second) of each joint during its contacts.

    The usual metric of motion-synthesis papers: a planted foot should not slide.  0 for a joint with no
    contact frames.

    Parameters
    ----------
    clip : Clip
    contact : Contacts, optional
        Default ``contacts(clip)``.  Its times are re-used, so a clip edited after detection (e.g. foot
        locking) is measured at the same frames and joints.

    Returns
    -------
    (K,) float64 ndarray
    """
    if contact is None:
        contact = contacts(clip)
    t, pos = _positions_at(clip, contact.joints, contact.times)
    v = _speeds(pos, t, horizontal=True)
    n = contact.mask.sum(axis=0)
    s = np.where(contact.mask, v, 0.0).sum(axis=0)
    return np.divide(s, n, out=np.zeros(len(contact.joints)), where=n > 0)
