"""Animation: clips (dense frames or keyframe tracks), interpolation, sampling."""

from .clip import Clip, FrameClip, KeyframeClip
from .interpolants import INTERPOLANTS, Interpolant, Linear, Step, get_interpolant
from .tracks import Track

__all__ = ["Clip", "FrameClip", "KeyframeClip", "Track", "Interpolant", "Step", "Linear", "INTERPOLANTS",
           "get_interpolant"]  # fmt: skip
