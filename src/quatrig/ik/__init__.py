"""Joint limits and inverse kinematics: swing-twist limits, two-bone IK, FABRIK, CCD, foot locking.

numpy only (numba kernels for the hot loops when available, with numpy paths giving the same answers);
every solver is vectorized over frames.  Limits live on the skeleton (``skeleton.limits``).
"""

from .human import human_limits, limb_roles
from .limits import JointLimit, Limits, cone, fixed, hinge
from .lock import lock_feet
from .reach import LookAt, Reach, limits_from_spec
from .solve import IKResult, solve
from .two_bone import two_bone

__all__ = [
    "Limits",
    "JointLimit",
    "cone",
    "hinge",
    "fixed",
    "human_limits",
    "limb_roles",
    "two_bone",
    "lock_feet",
    "solve",
    "IKResult",
    "Reach",
    "LookAt",
    "limits_from_spec",
]
