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


def __getattr__(name: str):
    """``quatrig.dataset`` imports on first use (it needs zarr, and dask for clusters)."""
    if name == "dataset":
        import importlib

        return importlib.import_module(f"{__name__}.dataset")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "quat", "figures", "Quaternion", "Skeleton", "Pose", "WorldPose",
    "Clip", "FrameClip", "KeyframeClip", "Track", "load", "save",
    "QuatrigError", "QuatError", "SkeletonError", "FormatError", "RenderError", "__version__",
]  # fmt: skip
