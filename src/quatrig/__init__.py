"""quatrig — quaternion skeletal animation.

Quaternions are numpy arrays of shape (..., 4), scalar first (w, x, y, z);
every function broadcasts over leading axes.  ``quatrig.quat`` has the algebra,
:class:`Skeleton` the tree and forward kinematics, ``quatrig.anim`` clips, and
:func:`load` / :func:`save` the files.
"""

from . import dualquat, figures, quat
from .anim import Clip, FrameClip, KeyframeClip, Track
from .errors import FormatError, QuatError, QuatrigError, RenderError, SkeletonError
from .io import load, save
from .quat import Quaternion
from .skeleton import Pose, Skeleton, WorldPose

__version__ = "0.1.0"

#: Public names imported on first use (``quatrig.retarget`` is a callable package; ``quatrig.ik`` joint limits
#: and inverse kinematics; ``quatrig.dataset`` needs zarr, and dask for clusters, when used; ``show`` is the
#: notebook player, which ``import quatrig`` never loads).
_LAZY = {"retarget": ".retarget", "mirror": ".retarget.mirror", "split_root": ".retarget.root",
         "join_root": ".retarget.root", "align": ".retarget.root", "ik": ".ik", "dataset": ".dataset",
         "show": ".web.widget"}  # fmt: skip


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        mod = importlib.import_module(_LAZY[name], __name__)
        return mod if name in ("retarget", "ik", "dataset") else getattr(mod, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "quat", "dualquat", "figures", "Quaternion", "Skeleton", "Pose", "WorldPose",
    "Clip", "FrameClip", "KeyframeClip", "Track", "load", "save",
    "retarget", "mirror", "split_root", "join_root", "align", "ik", "dataset", "show",
    "QuatrigError", "QuatError", "SkeletonError", "FormatError", "RenderError", "__version__",
]  # fmt: skip
