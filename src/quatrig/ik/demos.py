"""The ``reach`` demo: the humanoid follows a moving target with its left hand, within its joint limits,
and the same reach with the limits off (the elbow then bends backwards, the shoulder twists through).

The target circles in front of the left shoulder at chest height, coming close to the chest (where a
real elbow must fold forward); the hand follows it with FABRIK from the left clavicle
(:class:`quatrig.ik.Reach`), eased in over the first second.  With limits the hand stays on the target
and every joint within its human range; without them FABRIK reaches just as well, with the elbow bent
the wrong way by up to ~140°.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..anim.clip import FrameClip
from ..anim.timeline import Timeline
from .reach import Reach

__all__ = ["ReachDemo", "reach_demo", "reach_target"]

#: Centre, radius (metres) and period (seconds) of the target's loop (horizontal, in front of the shoulder).
CENTER = np.array([0.25, 1.30, 0.20])
RADIUS = 0.25
PERIOD = 4.0
DURATION = 8.0


def reach_target(t) -> np.ndarray:
    """(T, 3) world position of the target at times t: a horizontal circle in front of the left shoulder."""
    t = np.asarray(t, dtype=np.float64)
    a = 2 * np.pi * t / PERIOD
    return CENTER + RADIUS * np.stack([np.cos(a), 0 * a, np.sin(a)], axis=-1)


@dataclass
class ReachDemo:
    """The demo's data: the same reach with and without limits."""

    times: np.ndarray
    target: np.ndarray  # (T, 3)
    clip_limited: FrameClip
    clip_free: FrameClip

    def violations(self) -> tuple[float, float]:
        """Largest limit violation (radians) over every joint and frame: (limits on, limits off)."""
        lim = self.clip_limited.skeleton.limits
        return float(lim.violations(self.clip_limited.rotations).max()), float(
            lim.violations(self.clip_free.rotations).max()
        )


def _relaxed(sk):
    """The start pose: arms hanging (upper arms 75° down, elbows bent 20° forward)."""
    from ..quat import from_axis_angle

    rot = np.array(sk.rest_rotations)
    for side, s in (("Left", 1.0), ("Right", -1.0)):
        rot[sk.index(f"{side}UpperArm")] = from_axis_angle([0, 0, s], np.radians(-75))
        rot[sk.index(f"{side}LowerArm")] = from_axis_angle([0, -s, 0], np.radians(20))
    return rot


def reach_demo(fps: float = 60.0) -> ReachDemo:
    """Both clips of the demo (8 s at ``fps``).

    Examples
    --------
    >>> d = reach_demo(fps=10)
    >>> on, off = d.violations()
    >>> on < 1e-7 < 0.1 < off
    True
    """
    from ..figures import humanoid

    sk = humanoid()
    initial = _relaxed(sk)
    clips = []
    for limits in (None, False):
        tl = Timeline(sk, initial={n: initial[j] for j, n in enumerate(sk.names)}, duration=DURATION,
                      name="reach, limits " + ("on" if limits is None else "off"))  # fmt: skip
        tl.constrain(Reach("LeftHand", reach_target, 0.0, 1.0, root="LeftShoulder", limits=limits))
        clips.append(tl.to_clip(fps))
    t = clips[0].frame_times
    return ReachDemo(t, reach_target(t), clips[0], clips[1])
