"""glTF 2.0 (.gltf + .bin, .glb): skeletons, skins, animations and a generated body.

``quatrig.save(clip, "walk.glb")`` writes the skeleton as a node hierarchy, a
skin with inverse bind matrices, one animation per clip and (unless
``mesh=False``) a skinned capsule body, in metres (see :func:`infer_scale`).
``quatrig.load("fox.glb", animation="Walk")`` reads skins (or animated node
trees) back into clips.  See ``docs/gltf.md`` for the mapping in detail.

pygltflib and the buffer code are imported only when a file is read or written.
"""

from __future__ import annotations

from ._units import UNITS, ScaleChoice, infer_scale

__all__ = ["read", "write", "infer_scale", "ScaleChoice", "UNITS", "WriteReport"]


def read(path, **options):
    """Read a .gltf/.glb file into a clip (or a list of clips); see :func:`quatrig.io.gltf.reader.read`."""
    from .reader import read as _read

    return _read(path, **options)


def write(clip, path, **options):
    """Write a clip (or clips on one skeleton) to .gltf/.glb; see :func:`quatrig.io.gltf.writer.write`."""
    from .writer import write as _write

    return _write(clip, path, **options)


def __getattr__(name):
    if name == "WriteReport":
        from .writer import WriteReport

        return WriteReport
    raise AttributeError(name)
