"""quatrig — quaternion skeletal animation.

Quaternions are numpy arrays of shape (..., 4), scalar first (w, x, y, z);
every function broadcasts over leading axes.  ``quatrig.quat`` has the algebra,
:class:`Skeleton` the tree and forward kinematics, ``quatrig.anim`` clips, and
:func:`load` / :func:`save` the files.
"""

from . import figures, quat
from .anim import Clip, FrameClip, KeyframeClip, Track
from .errors import FormatError, QuatError, QuatrigError, RenderError, SkeletonError
from .io import load, save
from .quat import Quaternion
from .skeleton import Pose, Skeleton, WorldPose

__version__ = "0.1.0"

__all__ = [
    "quat", "figures", "Quaternion", "Skeleton", "Pose", "WorldPose",
    "Clip", "FrameClip", "KeyframeClip", "Track", "load", "save",
    "QuatrigError", "QuatError", "SkeletonError", "FormatError", "RenderError", "__version__", "show",
]  # fmt: skip


def __getattr__(name: str):
    """``quatrig.show`` imports the notebook player on first use (``import quatrig`` stays numpy-only)."""
    if name == "show":
        from .web.widget import show

        return show
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
