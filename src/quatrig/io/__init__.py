"""Reading and writing files, dispatched by extension through a registry.

``load(path)`` and ``save(clip, path)`` look the extension up; unknown
extensions get an error listing the supported ones.  Format modules are
imported only when used, so ``import quatrig`` stays fast.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

from ..errors import FormatError, QuatrigError

__all__ = ["load", "save", "register_reader", "register_writer", "readers", "writers"]

# extension → "module:function"
_READERS: dict[str, str] = {}
_WRITERS: dict[str, str] = {}


def __getattr__(name: str):
    """``quatrig.io.bvh``, ``quatrig.io.gltf``, ``quatrig.io.timeline`` import on first use."""
    if name in ("bvh", "gltf", "timeline"):
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def register_reader(ext: str, target: str) -> None:
    """Register ``target`` ("package.module:function") as the reader of ``ext`` ('.bvh')."""
    _READERS[ext.lower()] = target


def register_writer(ext: str, target: str) -> None:
    """Register ``target`` ("package.module:function") as the writer of ``ext``."""
    _WRITERS[ext.lower()] = target


def readers() -> list[str]:
    """Extensions :func:`load` reads."""
    return sorted(_READERS)


def writers() -> list[str]:
    """Extensions :func:`save` writes."""
    return sorted(_WRITERS)


def _resolve(target: str):
    mod, _, fn = target.partition(":")
    return getattr(importlib.import_module(mod), fn)


def _ext(path) -> str:
    name = os.fspath(path).lower()
    for ext in sorted(set(_READERS) | set(_WRITERS), key=len, reverse=True):
        if name.endswith(ext):
            return ext
    return Path(name).suffix


def load(path, **options):
    """Read a file into a clip (or what the format holds), chosen by extension.

    Parameters
    ----------
    path : str or os.PathLike
    **options
        Passed to the format's reader (e.g. ``animation="Walk"`` for glTF,
        ``strict=False`` for BVH).

    Raises
    ------
    FormatError
        Unknown extension (the message lists the supported ones) or a malformed file.
    """
    if os.path.isdir(path):
        raise QuatrigError(f"{os.fspath(path)} is a folder, not a file")
    ext = _ext(path)
    if ext not in _READERS:
        raise FormatError(
            f"no reader for {ext or 'files without an extension'!r}; supported: {', '.join(readers())}",
            path=os.fspath(path),
        )
    if not os.path.exists(path):
        raise QuatrigError(f"{os.fspath(path)}: no such file")
    try:
        return _resolve(_READERS[ext])(path, **options)
    except FormatError as e:
        hint = _other_format(path, ext)
        if hint is None:
            raise
        e.message = f"{e.message} ({hint})"
        e.args = (e._compose(),)
        raise


#: (first bytes, what the file is, the extension to give it): read only when a reader has failed
_SIGNATURES = ((b"HIERARCHY", "a BVH file", ".bvh"), (b"glTF", "a binary glTF file", ".glb"))


def _other_format(path, ext: str) -> str | None:
    """'the file is a BVH file: rename it to .bvh' when a file that failed to read under ``ext`` starts like
    another format (a BVH named .glb, a GLB named .bvh, glTF JSON named .bvh); else None."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    for magic, what, to in _SIGNATURES:
        if text[: len(magic)].upper() == magic.upper() and ext != to:
            return f"it is {what}: rename it to {to}"
    gltf_keys = (b'"asset"', b'"accessors"', b'"nodes"', b'"scenes"', b'"buffers"')
    if text.startswith(b"{") and any(k in head for k in gltf_keys) and ext not in (".gltf", ".json"):
        return "it is a glTF JSON file: rename it to .gltf"
    return None


def save(clip, path, *, overwrite: bool = False, **options) -> Path:
    """Write a clip to a file, format chosen by extension.

    An existing file is never replaced unless ``overwrite=True``.  Every
    registered writer writes to a temporary name in the target folder first and
    moves it into place, so a failed write leaves nothing half-written and the
    old file intact.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    if path.is_dir():
        raise QuatrigError(f"{path} is a folder; give a file name")
    ext = _ext(path)
    if ext not in _WRITERS:
        raise FormatError(
            f"no writer for {ext or 'files without an extension'!r}; supported: {', '.join(writers())}",
            path=str(path),
        )
    if path.exists() and not overwrite:
        raise QuatrigError(f"{path} exists; pass overwrite=True to replace it")
    _resolve(_WRITERS[ext])(clip, path, **options)
    return path


register_reader(".bvh", "quatrig.io.bvh:read")
register_writer(".bvh", "quatrig.io.bvh:write")
register_reader(".glb", "quatrig.io.gltf:read")
register_reader(".gltf", "quatrig.io.gltf:read")
register_writer(".glb", "quatrig.io.gltf:write")
register_writer(".gltf", "quatrig.io.gltf:write")
register_reader(".toml", "quatrig.io.timeline:read")
register_reader(".json", "quatrig.io.timeline:read")
