"""Animation: clips (dense frames or keyframe tracks), interpolation, timelines, blending, reduction.

Submodules are light (numpy only); ``demos`` (the built-in choreographies) is imported on use.
"""

from .blend import (
    add_layer,
    additive_clip,
    blend,
    blend_many,
    crossfade,
    difference,
    joint_mask,
    layer,
    upper_body_mask,
)
from .clip import Clip, FrameClip, KeyframeClip
from .contacts import Contacts, contacts, foot_joints, skating
from .easing import EASINGS, ease, get_easing
from .edit import concatenate, reverse, scale_time, shift, slice_clip
from .interpolants import INTERPOLANTS, Cubic, Interpolant, Linear, Squad, Step, StepLeft, get_interpolant
from .reduce import ReductionStats, reduce_clip
from .timeline import Move, Timeline, rotation, timeline_from_dict
from .tracks import Track

__all__ = ["Clip", "FrameClip", "KeyframeClip", "Track", "Contacts", "contacts", "foot_joints", "skating",
           "Interpolant", "Step", "StepLeft", "Linear", "Cubic", "Squad",
           "INTERPOLANTS", "get_interpolant", "EASINGS", "ease", "get_easing", "Move", "Timeline", "rotation",
           "timeline_from_dict", "blend", "blend_many", "joint_mask", "upper_body_mask", "crossfade", "difference",
           "add_layer", "additive_clip", "layer", "concatenate", "reverse", "scale_time", "shift", "slice_clip",
           "reduce_clip", "ReductionStats"]  # fmt: skip
