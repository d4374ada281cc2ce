"""Small motions made by quatrig itself for the web tests (no third-party files needed)."""

from __future__ import annotations

import numpy as np

from quatrig import FrameClip, quat
from quatrig.anim.demos import wave


def travelling_wave(seconds: float = 2.0, fps: float = 30.0, speed: float = 0.4) -> FrameClip:
    """quatrig's wave demo, its first ``seconds``, the hips moving along +X at ``speed`` units/s."""
    base = wave(fps)
    n = int(round(seconds * fps)) + 1
    sk = base.skeleton
    trans = np.tile(sk.offsets, (n, 1, 1)).astype(np.float64)
    t = np.arange(n) / fps
    trans[:, 0, 0] += speed * t
    return FrameClip(sk, base.rotations[:n], trans, fps=fps, name="travel")


def two_animations() -> list[FrameClip]:
    """Two clips on one skeleton: the wave and the wave with the spine bent forward 60°."""
    a = travelling_wave(speed=0.0)
    rot = a.rotations.copy()
    spine = next(j for j, n in enumerate(a.skeleton.names) if "spine" in n.lower() or "chest" in n.lower())
    bend = quat.from_axis_angle([1.0, 0.0, 0.0], np.radians(60.0))
    rot[:, spine] = quat.mul(bend, rot[:, spine])
    b = FrameClip(a.skeleton, rot, a.translations, fps=a.fps, name="bow")
    return [FrameClip(a.skeleton, a.rotations, a.translations, fps=a.fps, name="wave"), b]
