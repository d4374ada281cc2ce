"""Motion across skeletons: canonical slots and name maps, retargeting, mirroring, root motion, trimming.

numpy only.  ``quatrig.retarget(clip, target)`` is :func:`~quatrig.retarget.core.retarget`.
"""

import sys as _sys
import types as _types

from .core import RetargetPlan, clear_plans, leg_length, plan, retarget
from .mapping import Drive, Mapping, auto_mapping, loads_mapping, read_mapping, resolve_mapping
from .slots import SLOTS, NotHumanoid, SlotMap, auto_slots, joint_side, mirror_name, normalize_name

__all__ = ["retarget", "plan", "clear_plans", "RetargetPlan", "leg_length", "Drive", "Mapping", "auto_mapping",
           "resolve_mapping", "read_mapping", "loads_mapping", "SLOTS", "SlotMap", "NotHumanoid", "auto_slots",
           "joint_side", "mirror_name", "normalize_name"]  # fmt: skip


class _CallableModule(_types.ModuleType):
    """``quatrig.retarget`` is this package and, called, :func:`~quatrig.retarget.core.retarget`."""

    def __call__(self, *args, **kwargs):
        return retarget(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
