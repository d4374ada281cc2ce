"""Sources of a dataset build: files, folders (searched recursively) and glob patterns, as sorted paths."""

from __future__ import annotations

import glob
import os
from pathlib import Path

from ..errors import QuatrigError

__all__ = ["expand", "FOLDER_EXTENSIONS"]

#: What a folder contributes (recursively).  Timeline files (.toml, .json) are taken only when named
#: explicitly or matched by a glob: a dataset folder's .json files are usually metadata, not clips.
FOLDER_EXTENSIONS = (".bvh", ".glb", ".gltf")


def expand(sources) -> list[str]:
    """Absolute paths of every file ``sources`` names, sorted and without duplicates.

    Parameters
    ----------
    sources : str, os.PathLike or a sequence of them
        Files (any extension :func:`quatrig.load` reads), folders (every ``.bvh``, ``.glb`` and ``.gltf``
        below them) and glob patterns (``"mocap/**/*.bvh"``; ``**`` recurses).

    Raises
    ------
    QuatrigError
        A source that names nothing (no such file, an empty folder, a glob that matches nothing).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp()); _ = (d / "b.bvh").write_text(""); _ = (d / "a.BVH").write_text("")
    >>> [pathlib.Path(p).name for p in expand(d)]
    ['a.BVH', 'b.bvh']
    """
    if isinstance(sources, (str, os.PathLike)):
        sources = [sources]
    found: set[str] = set()
    for src in sources:
        text = os.fspath(src)
        p = Path(text)
        if p.is_dir():
            hits = [str(f) for f in p.rglob("*") if f.suffix.lower() in FOLDER_EXTENSIONS and f.is_file()]
            if not hits:
                raise QuatrigError(f"{text}: no {', '.join(FOLDER_EXTENSIONS)} files in this folder")
        elif p.is_file():
            hits = [text]
        elif glob.has_magic(text):
            hits = [h for h in glob.glob(text, recursive=True) if os.path.isfile(h)]
            if not hits:
                raise QuatrigError(f"{text}: the pattern matches no file")
        else:
            raise QuatrigError(f"{text}: no such file or folder")
        found.update(os.path.abspath(h) for h in hits)
    if not found:
        raise QuatrigError("no sources given")
    return sorted(found)
