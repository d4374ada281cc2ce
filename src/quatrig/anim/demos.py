"""Built-in demo choreographies (what ``quatrig demo NAME`` plays).

:data:`DEMOS` maps a name to a function returning a :class:`~quatrig.anim.Clip`.
Each demo is a per-bone :class:`~quatrig.anim.timeline.Timeline` written as
plain data in the schema of timeline files (``examples/wave.toml`` is the same
choreography as :func:`wave`).
"""

from __future__ import annotations

from collections.abc import Callable

from .clip import Clip
from .timeline import Timeline, timeline_from_dict

__all__ = ["wave", "wave_timeline", "WAVE", "DEMOS"]


def _arm(side: str, lag: float) -> list[dict]:
    """One arm's moves; the right arm mirrors the left (x → -x: Y and Z angles change sign)."""
    s = 1.0 if side == "Left" else -1.0
    p = side
    wave_start = 1.9 + lag
    moves = [
        # raise: shoulder girdle first, then the upper arm (up and a little forward), the elbow, the wrist
        {"bone": f"{p}Shoulder", "start": 0.0 + lag, "duration": 0.8, "axis": [0, 0, s], "angle": 12},
        {"bone": f"{p}UpperArm", "start": 0.15 + lag, "duration": 1.3, "euler": [-20 * s, 40 * s, -82],
         "order": "YZX", "easing": "ease-in-out-sine"},
        {"bone": f"{p}LowerArm", "start": 0.5 + lag, "duration": 1.1, "axis": [0, -s, 0], "angle": 45,
         "easing": "ease-in-out-sine"},
        {"bone": f"{p}Hand", "start": 0.9 + lag, "duration": 0.8, "axis": [0, 0, s], "angle": 15},
        # wave: the forearm swings in the frontal plane, the hand follows 0.12 s later
        {"bone": f"{p}LowerArm", "start": wave_start, "duration": 0.3, "axis": [0, -s, 0], "angle": 25,
         "relative": "parent", "easing": "ease-out-sine"},
        {"bone": f"{p}LowerArm", "start": wave_start + 0.3, "duration": 0.5, "axis": [0, -s, 0], "angle": -50,
         "relative": "parent", "easing": "ease-in-out-sine", "repeat": 6, "alternate": True},
        {"bone": f"{p}LowerArm", "start": wave_start + 3.3, "duration": 0.3, "axis": [0, -s, 0], "angle": -25,
         "relative": "parent", "easing": "ease-in-sine"},
        {"bone": f"{p}Hand", "start": wave_start + 0.12, "duration": 0.3, "axis": [0, -1, 0], "angle": 15,
         "relative": "local", "easing": "ease-out-sine"},
        {"bone": f"{p}Hand", "start": wave_start + 0.42, "duration": 0.5, "axis": [0, -1, 0], "angle": -30,
         "relative": "local", "easing": "ease-in-out-sine", "repeat": 6, "alternate": True},
        {"bone": f"{p}Hand", "start": wave_start + 3.42, "duration": 0.3, "axis": [0, -1, 0], "angle": -15,
         "relative": "local", "easing": "ease-in-sine"},
        # lower: wrist and elbow first, then the upper arm, the shoulder last; back to the relaxed start pose
        {"bone": f"{p}Hand", "start": 5.7 + lag, "duration": 0.7, "quat": [1, 0, 0, 0]},
        {"bone": f"{p}LowerArm", "start": 5.8 + lag, "duration": 1.0, **_relaxed(side)[f"{p}LowerArm"],
         "easing": "ease-in-out-sine"},
        {"bone": f"{p}UpperArm", "start": 6.0 + lag, "duration": 1.3, **_relaxed(side)[f"{p}UpperArm"],
         "easing": "ease-in-out-sine"},
        {"bone": f"{p}Shoulder", "start": 6.6 + lag, "duration": 0.8, "quat": [1, 0, 0, 0]},
    ]  # fmt: skip
    return moves


def _relaxed(side: str) -> dict[str, dict]:
    """Initial orientations of one arm, hanging relaxed: the upper arm 78° down from the T-pose, the elbow
    bent 15° so the hand is a little in front of the hip (degrees; the right arm mirrors the left)."""
    s = 1.0 if side == "Left" else -1.0
    return {f"{side}UpperArm": {"axis": [0, 0, s], "angle": -78},
            f"{side}LowerArm": {"axis": [0, s, 0], "angle": -15}}  # fmt: skip


#: The wave choreography as timeline-file data (angles in degrees).
WAVE: dict = {
    "name": "wave",
    "fps": 60,
    "duration": 8.0,
    "degrees": True,
    "skeleton": {"figure": "humanoid"},
    "initial": {**_relaxed("Left"), **_relaxed("Right")},
    "move": _arm("Left", 0.0) + _arm("Right", 0.25),
}


def wave_timeline() -> Timeline:
    """The wave choreography as a :class:`Timeline` (see :data:`WAVE`)."""
    return timeline_from_dict(WAVE)


def wave(fps: float | None = None) -> Clip:
    """The humanoid raises both arms, waves both hands six times, and lowers them.

    Each bone's initial orientation is set on its own (the seed's wish): the arms
    start hanging relaxed (upper arms 78° down, elbows bent 15°), not in the
    T-pose.  Staggered per bone (shoulder, upper arm, elbow, wrist each with its
    own start and duration; the right arm 0.25 s behind the left); 8 s at 60 fps;
    ends in the start pose, at rest, so it loops cleanly.

    Examples
    --------
    >>> clip = wave()
    >>> clip.duration, len(clip), clip.rotations.shape
    (8.0, 481, (481, 31, 4))
    """
    return wave_timeline().to_clip(fps)


#: name → function returning a Clip; ``quatrig demo NAME`` plays ``DEMOS[NAME]()``.
DEMOS: dict[str, Callable[[], Clip]] = {"wave": wave}
