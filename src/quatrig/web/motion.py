"""What the player is sent: one glb per file or clip, plus what quatrig knows about its skeleton.

A :class:`Motion` holds the glb bytes (a glTF 2.0 binary: the file's own for .glb, a .gltf packed with its
resources, or quatrig's writer's output for a clip, BVH or timeline) and the clips read back from those bytes,
so the player's overlay, ground and camera come from the same numbers the player shows.
"""

from __future__ import annotations

import base64
import binascii
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..anim import Clip
from ..errors import FormatError, QuatrigError

__all__ = ["Motion", "motion", "pack_gltf", "MAX_BYTES"]

#: Largest file (or .gltf resource) read, in bytes.
MAX_BYTES = 512 * 1024 * 1024

_MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp"}


@dataclass
class Motion:
    """One file or clip, ready for the player.

    Attributes
    ----------
    name : str
        Shown in the player's file list.
    glb : bytes
        The glTF binary the player loads.
    clips : list of Clip
        Every animation of ``glb`` as quatrig reads it back (in the glb's units, metres).
    joint_nodes : list of int
        glTF node index of each joint of ``clips[0].skeleton``.
    fps : float
        Frame rate for the player's frame counter (the source's, else 30).
    source : str
        Where it came from (a path, or 'clip').
    """

    name: str
    glb: bytes
    clips: list[Clip]
    joint_nodes: list[int]
    fps: float = 30.0
    source: str = "clip"

    @property
    def animations(self) -> list[str]:
        return [c.name for c in self.clips]


def _read_limited(path: Path, what: str) -> bytes:
    size = path.stat().st_size
    if size > MAX_BYTES:
        raise QuatrigError(f"{path}: {what} of {size} bytes is larger than the {MAX_BYTES} bytes the player takes")
    return path.read_bytes()


def _inside(folder: Path, uri: str, where: str) -> Path:
    """The file a relative glTF ``uri`` names, refusing absolute paths, '..' and symlinks out of ``folder``."""
    rel = unquote(uri)
    if not rel or rel.startswith(("/", "\\")) or "://" in rel or (len(rel) > 1 and rel[1] == ":"):
        raise FormatError(f"{where}: refusing uri {uri!r}: only files beside the .gltf are read", path=str(folder))
    base = folder.resolve()
    target = (folder / rel).resolve()
    if target != base and base not in target.parents:
        raise FormatError(f"{where}: refusing uri {uri!r}: it leads out of {base} (through '..' or a symlink)",
                          path=str(folder))  # fmt: skip
    if not target.is_file():
        raise FormatError(f"{where}: uri {uri!r}: no such file {target}", path=str(folder))
    return target


def _data_uri(uri: str, where: str) -> tuple[bytes, str | None]:
    head, _, payload = uri.partition(",")
    if not head.endswith(";base64"):
        raise FormatError(f"{where}: only base64 data URIs are supported, got {head[:40]!r}")
    try:
        return base64.b64decode(payload, validate=True), head[5:].split(";")[0] or None
    except (binascii.Error, ValueError):
        raise FormatError(f"{where}: malformed base64 in a data URI") from None


def pack_gltf(path) -> bytes:
    """A .gltf (JSON) file and its resources as one glb (bytes): buffers and images inlined.

    Relative URIs are read from the .gltf's folder only (no absolute paths, no '..', no symlinks leading out
    of it); data URIs are decoded.  Buffer views are moved into one BIN chunk, 4-byte aligned.
    """
    from ..io.gltf._container import pack_glb

    p = Path(path)
    try:
        doc = json.loads(_read_limited(p, "file").decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"not glTF JSON: {exc}", path=str(p)) from None
    if not isinstance(doc, dict):
        raise FormatError("the glTF JSON is not an object", path=str(p))
    blobs: list[bytes] = []
    starts: list[int] = []
    total = 0

    def add(data: bytes) -> int:
        nonlocal total
        pad = -total % 8
        blobs.append(b"\0" * pad)
        total += pad
        starts.append(total)
        blobs.append(data)
        total += len(data)
        return starts[-1]

    buffers = doc.get("buffers", [])
    if not isinstance(buffers, list):
        raise FormatError("/buffers must be an array", path=str(p))
    offsets = []
    for i, b in enumerate(buffers):
        where = f"/buffers/{i}"
        uri = b.get("uri") if isinstance(b, dict) else None
        if not isinstance(uri, str):
            raise FormatError(f"{where}: a .gltf buffer needs a uri", path=str(p))
        data = _data_uri(uri, where)[0] if uri.startswith("data:") else _read_limited(_inside(p.parent, uri, where),
                                                                                     "buffer")  # fmt: skip
        if len(data) < int(b.get("byteLength", 0)):
            raise FormatError(f"{where}: byteLength {b.get('byteLength')} but {len(data)} bytes", path=str(p))
        offsets.append(add(data))
    views = doc.get("bufferViews", [])
    for i, v in enumerate(views if isinstance(views, list) else []):
        if not isinstance(v, dict) or not isinstance(v.get("buffer"), int) or not 0 <= v["buffer"] < len(offsets):
            raise FormatError(f"/bufferViews/{i}/buffer: expected an index of /buffers", path=str(p))
        v["byteOffset"] = int(v.get("byteOffset", 0)) + offsets[v["buffer"]]
        v["buffer"] = 0
    for i, img in enumerate(doc.get("images", []) or []):
        uri = img.get("uri") if isinstance(img, dict) else None
        if not isinstance(uri, str):
            continue
        where = f"/images/{i}"
        if uri.startswith("data:"):
            data, mime = _data_uri(uri, where)
        else:
            f = _inside(p.parent, uri, where)
            data, mime = _read_limited(f, "image"), _MIME.get(f.suffix.lower())
        views.append({"buffer": 0, "byteOffset": add(data), "byteLength": len(data)})
        del img["uri"]
        img["bufferView"] = len(views) - 1
        img["mimeType"] = img.get("mimeType") or mime or "image/png"
    doc["bufferViews"] = views
    blob = b"".join(blobs)
    doc["buffers"] = [{"byteLength": len(blob)}] if blob else []
    if not blob:
        doc.pop("buffers")
    return pack_glb(json.dumps(doc, separators=(",", ":")).encode("utf-8"), blob if blob else None)


def _write_glb(clips: list[Clip], body) -> bytes:
    from ..io.gltf import write

    try:
        import pygltflib  # noqa: F401 - quatrig's glTF writer needs it
    except ImportError:
        msg = "showing BVH files, timelines and clips needs pygltflib: pip install 'quatrig[gltf]'"
        raise QuatrigError(msg) from None

    # a clip with meshes of its own (read from glTF: UVs, materials, textures) keeps them
    mesh = True if body is False and getattr(clips[0], "meshes", None) else body
    with tempfile.TemporaryDirectory(prefix="quatrig-web-") as d:
        out = Path(d) / "motion.glb"
        write(clips if len(clips) > 1 else clips[0], out, mesh=mesh, progress=False)
        return out.read_bytes()


def _fps_of(clip: Clip) -> float:
    fps = getattr(clip, "fps", None)
    if fps and np.isfinite(fps) and fps > 0:
        return float(round(fps, 3))
    ft = np.asarray(clip.frame_times, dtype=np.float64)
    if len(ft) > 2:
        dt = float(np.median(np.diff(ft)))
        if dt > 1e-4:
            return float(round(1.0 / dt, 3))
    return 30.0


def motion(source, *, name: str | None = None, body: bool | object = False, **load_options) -> Motion:
    """A :class:`Motion` from a Clip, a list of clips on one skeleton, or a path ``quatrig.load`` reads.

    Parameters
    ----------
    source : Clip, list of Clip, str or os.PathLike
        .glb files are sent as they are (their meshes, textures and animations kept), .gltf files packed into
        one glb with their resources; anything else (BVH, timeline TOML/JSON, clips) goes through quatrig's
        glTF writer.
    name : str, optional
        Name in the player's list (default: the file name or the clip's name).
    body : bool or SkinnedMesh
        For clips and files without a mesh of their own: False (default) draws the skeleton only, as
        quatrig's window does; True adds quatrig's generated capsule body; a SkinnedMesh is used as given.
        Clips with meshes of their own (``clip.meshes``, read from glTF) keep them.
    **load_options
        Passed to ``quatrig.load`` (e.g. ``strict=False`` for BVH).
    """
    from ..io import load
    from ..io.gltf.reader import read_bytes

    fps = None
    if isinstance(source, Clip) or (
        isinstance(source, (list, tuple)) and source and all(isinstance(c, Clip) for c in source)
    ):
        clips = [source] if isinstance(source, Clip) else list(source)
        glb = _write_glb(clips, body)
        label = name or clips[0].name or "clip"
        origin = "clip"
        fps = _fps_of(clips[0])
    elif isinstance(source, (str, os.PathLike)):
        p = Path(source)
        if not p.is_file():
            raise QuatrigError(f"{p}: no such file" if not p.exists() else f"{p}: not a file")
        ext = p.suffix.lower()
        if ext == ".glb":
            glb = _read_limited(p, "file")
        elif ext == ".gltf":
            glb = pack_gltf(p)
        else:
            clip = load(p, **load_options)
            clips = clip if isinstance(clip, list) else [clip]
            if not clips or not isinstance(clips[0], Clip):
                raise QuatrigError(f"{p}: quatrig.load gave {type(clip).__name__}, not a clip")
            fps = _fps_of(clips[0])
            glb = _write_glb(clips, body)
        label = name or p.name
        origin = str(p)
    else:
        raise QuatrigError(f"expected a Clip, a list of clips or a path, got {type(source).__name__}")
    back = read_bytes(glb, path=label, animation="all", meshes=False)
    back = back if isinstance(back, list) else [back]
    nodes = [int(n) for n in back[0].metadata.get("gltf", {}).get("nodes", range(len(back[0].skeleton)))]
    return Motion(label, glb, back, nodes, fps or _fps_of(back[0]), origin)
