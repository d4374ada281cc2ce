"""Built-in demo choreographies (what ``quatrig demo NAME`` plays).

``DEMOS`` maps a name to a function returning a :class:`~quatrig.anim.Clip`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..figures import humanoid
from ..quat import from_axis_angle, mul
from .clip import Clip, FrameClip

__all__ = ["wave", "DEMOS"]


def _smooth(t, t0, dur):
    u = np.clip((t - t0) / dur, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def wave(fps: float = 60.0) -> Clip:
    """The humanoid raises both arms, waves both hands, and lowers them (8 s, loops cleanly)."""
    sk = humanoid()
    t = np.arange(int(8.0 * fps) + 1) / fps
    rot = np.tile(sk.rest_rotations, (len(t), 1, 1))
    for side, sign, lag in (("Left", 1.0, 0.0), ("Right", -1.0, 0.25)):
        up = _smooth(t, 0.2 + lag, 1.2) - _smooth(t, 5.6 + lag, 1.4)
        bend = _smooth(t, 0.6 + lag, 1.0) - _smooth(t, 5.4 + lag, 1.2)
        waving = np.sin(2 * np.pi * (t - 1.8 - lag) / 0.8) * (_smooth(t, 1.6 + lag, 0.4) - _smooth(t, 4.8 + lag, 0.4))
        z = np.array([0.0, 0.0, sign])
        rot[:, sk.index(f"{side}Shoulder")] = from_axis_angle(z, np.radians(12) * up)
        rot[:, sk.index(f"{side}UpperArm")] = from_axis_angle(z, np.radians(30) * up)
        rot[:, sk.index(f"{side}LowerArm")] = from_axis_angle(z, np.radians(60) * bend + np.radians(25) * waving)
        rot[:, sk.index(f"{side}Hand")] = mul(
            from_axis_angle(z, np.radians(15) * bend),
            from_axis_angle(z, np.radians(15) * np.roll(waving, int(0.1 * fps))),
        )
    return FrameClip(sk, rot, fps=fps, name="wave")


DEMOS: dict[str, Callable[[], Clip]] = {"wave": wave}
