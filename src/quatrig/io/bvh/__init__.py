"""BVH motion capture files: read and write, exact, fast and strict about bad input.

``read(path_or_text)`` gives a :class:`~quatrig.anim.FrameClip` of local
quaternions in the file's joint order (End Sites as flagged leaf joints
``<parent>_End``) with the channel layout in ``clip.metadata['bvh']``;
``write(clip, path)`` writes any clip back, with that layout by default.
Semantics are Blender's: ``Zrotation Xrotation Yrotation`` is Rz·Rx·Ry
(intrinsic 'ZXY'), position channels replace the OFFSET, a missing position
component is 0.  See ``docs/bvh.md``.
"""

from __future__ import annotations

from ._read import read, read_header
from ._write import channel_layout, to_text, write

__all__ = ["read", "write", "to_text", "channel_layout", "read_header"]
