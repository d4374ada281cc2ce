"""Write clips to glTF 2.0: nodes, a skin, animations and a generated skinned body.

Layout of what we write (validator-clean: 0 errors, 0 warnings):

- ``nodes[0 … J-1]`` are the skeleton's joints in stored (parents-first)
  order, with their names, rest ``translation`` (offsets × scale) and rest
  ``rotation``; roots sit at the scene root.  End Sites (``skeleton.end_sites``)
  carry ``extras: {"quatrig": {"end_site": true}}`` so the reader restores them.
- ``nodes[J]`` holds the skinned mesh, also at the scene root (a skinned
  mesh's own transform is ignored by glTF, so it must not sit under a joint).
- ``skins[0]`` lists every joint; its inverse bind matrices are the inverse
  rest-pose world matrices (the mesh is generated in the rest pose).
- one animation per clip, named after the clip: a rotation channel (x, y, z, w)
  and, where it moves, a translation channel per joint.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from ...anim import Clip, FrameClip, KeyframeClip
from ...errors import QuatrigError
from ...quat import to_matrix, to_xyzw, unroll
from ._container import pack_glb
from ._mesh_out import write_meshes
from ._units import UNITS, ScaleChoice, infer_scale

__all__ = ["write", "WriteReport"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
FLOAT = 5126
UNSIGNED_BYTE = 5121
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
_GLTF_INTERP = {"step": "STEP", "linear": "LINEAR", "cubic": "CUBICSPLINE"}


@dataclass
class WriteReport:
    """What :func:`write` wrote.

    Attributes
    ----------
    path : Path
        The .glb or .gltf file.
    bin_path : Path or None
        The .bin beside a .gltf.
    scale : float
        Metres per unit of the clip (positions were multiplied by it).
    unit, scale_reason : str
        The unit name ('m', 'cm', …, or 'given') and why it was chosen.
    animations : list of str
        Animation names, in file order.
    n_joints, n_vertices : int
    time_shifts : list of float
        Seconds added to each clip's times (non-zero only for clips starting before 0).
    """

    path: Path
    bin_path: Path | None
    scale: float
    unit: str
    scale_reason: str
    animations: list[str] = field(default_factory=list)
    n_joints: int = 0
    n_vertices: int = 0
    time_shifts: list[float] = field(default_factory=list)


class _Buffers:
    """Accumulates bufferViews and accessors over one binary blob (4-byte aligned)."""

    def __init__(self, pg) -> None:
        self.pg = pg
        self.blob = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, data: np.ndarray, gl_type: str, target: int | None = None, minmax: bool = False,
            normalized: bool = False) -> int:  # fmt: skip
        pg = self.pg
        data = np.ascontiguousarray(data)
        ctype = {np.dtype("float32"): FLOAT, np.dtype("uint8"): UNSIGNED_BYTE, np.dtype("uint16"): UNSIGNED_SHORT,
                 np.dtype("uint32"): UNSIGNED_INT}[data.dtype]  # fmt: skip
        count = data.shape[0]
        raw = data.astype(data.dtype.newbyteorder("<"), copy=False).tobytes()
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        offset = len(self.blob)
        self.blob.extend(raw)
        self.views.append(pg.BufferView(buffer=0, byteOffset=offset, byteLength=len(raw), target=target))
        acc = pg.Accessor(bufferView=len(self.views) - 1, componentType=ctype, count=count, type=gl_type,
                          normalized=normalized or None)  # fmt: skip
        if minmax:
            flat = data.reshape(count, -1)
            cast = float if ctype == FLOAT else int
            acc.min = [cast(v) for v in flat.min(axis=0)]
            acc.max = [cast(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def finish(self) -> bytes:
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        return bytes(self.blob)


def _as_clips(clip) -> list[Clip]:
    clips = list(clip) if isinstance(clip, (list, tuple)) else [clip]
    if not clips:
        raise QuatrigError("nothing to write: expected a clip or a non-empty list of clips")
    for k, c in enumerate(clips):
        if not isinstance(c, Clip):
            raise QuatrigError(f"item {k} to write is a {type(c).__name__}, expected a Clip")
    sk = clips[0].skeleton
    for k, c in enumerate(clips[1:], 1):
        o = c.skeleton
        if o is sk:
            continue
        if o.names != sk.names or not np.array_equal(o.parents, sk.parents):
            raise QuatrigError(
                f"clip {k} ({c.name!r}) has another skeleton (joint names or parents differ from clip 0)"
            )
        if not (np.allclose(o.offsets, sk.offsets, rtol=1e-6, atol=1e-9)
                and np.allclose(o.rest_rotations, sk.rest_rotations, atol=1e-9)):  # fmt: skip
            raise QuatrigError(f"clip {k} ({c.name!r}) has the same joints as clip 0 but other rest offsets/rotations")
    return clips


def _unique_names(clips: list[Clip]) -> list[str]:
    names, seen = [], set()
    for k, c in enumerate(clips):
        base = c.name or f"animation{k}"
        name, n = base, 1
        while name in seen:
            n += 1
            name = f"{base}.{n}"
        seen.add(name)
        names.append(name)
    return names


def _f32_times(t: np.ndarray, where: str) -> np.ndarray:
    t32 = np.asarray(t, dtype=np.float64).astype(np.float32)
    if len(t32) > 1 and np.any(np.diff(t32) <= 0):
        k = int(np.flatnonzero(np.diff(t32) <= 0)[0])
        raise QuatrigError(f"{where}: key times {t[k]!r} and {t[k + 1]!r} are equal in float32 (glTF stores float32 "
                           "seconds); resample the clip (fps=) or space the keys further apart")  # fmt: skip
    return t32


def _unit_xyzw(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return to_xyzw(q).astype(np.float32)


def _channels_of(clip: Clip, fps: float | None, joints_moving: set[tuple[int, str]] | None):
    """Channel data of a clip: list of (joint, path, times, values (K,C), interp, tangents (K,2,C)|None).

    Values are in the clip's units, quaternions (w, x, y, z).
    """
    sk = clip.skeleton
    if fps is not None and not (isinstance(clip, FrameClip) and abs(clip.fps - fps) < 1e-9):
        clip = clip.to_frames(fps)
    elif isinstance(clip, KeyframeClip) and getattr(clip, "window", None) is not None:
        # a sliced clip keeps keys outside its window that glTF would play: bake the window to frames
        clip = clip.to_frames(fps or 30.0)
    out = []
    if isinstance(clip, FrameClip):
        t = clip.frame_times
        interp = "step" if clip.interpolation == "step" else "linear"
        for j in range(len(sk)):
            rot = clip.rotations[:, j]
            tr = clip.translations[:, j]
            rot_moves = not np.all(1.0 - np.abs(rot @ sk.rest_rotations[j]) <= 1e-12)
            tr_moves = not np.allclose(tr, sk.offsets[j], rtol=0, atol=1e-9 * (1.0 + np.abs(sk.offsets[j]).max()))
            want = joints_moving if joints_moving is not None else set()
            if rot_moves or (j, "rotation") in want:
                out.append((j, "rotation", t, unroll(rot), interp, None))
            if tr_moves or (j, "translation") in want:
                out.append((j, "translation", t, tr, interp, None))
        return out, clip
    if isinstance(clip, KeyframeClip):
        for j, path, track in clip.tracks:
            name = track.interpolation.name
            if name in ("step", "linear") or (name == "cubic" and track.tangents is not None):
                values = unroll(track.values) if (path == "rotation" and name == "linear") else track.values
                out.append((j, path, track.times, values, name, track.tangents))
            else:  # an interpolant glTF lacks: sample it densely, write LINEAR
                rate = fps or 30.0
                n = max(2, int(np.ceil((track.end - track.start) * rate)) + 1)
                t = np.unique(np.concatenate([np.linspace(track.start, track.end, n), track.times]))
                v = track.sample(t)
                out.append((j, path, t, unroll(v) if path == "rotation" else v, "linear", None))
        if want := (joints_moving or set()):
            have = {(j, p) for j, p, *_ in out}
            t0 = np.array([clip.start])
            for j, p in sorted(want - have):
                v = sk.rest_rotations[j][None] if p == "rotation" else sk.offsets[j][None]
                out.append((j, p, t0, v, "step", None))
        return out, clip
    return _channels_of(clip.to_frames(fps or getattr(clip, "fps", None) or 30.0), None, joints_moving)


def _rest_world_matrices(sk, scale: float) -> np.ndarray:
    wp = sk.fk()
    m = np.zeros((len(sk), 4, 4))
    m[:, :3, :3] = to_matrix(wp.rotations)
    m[:, :3, 3] = wp.positions * scale
    m[:, 3, 3] = 1.0
    return m


def _resolve_scale(scale, sk, clips) -> ScaleChoice:
    if scale is None and all("gltf" in c.metadata for c in clips):
        return ScaleChoice(1.0, "m", "read from glTF, which is in metres already")
    if scale is None or (isinstance(scale, str) and scale == "auto"):
        return infer_scale(clips[0])
    try:
        s = float(scale)
    except (TypeError, ValueError):
        raise QuatrigError(f"scale must be a positive number or 'auto', got {scale!r}") from None
    if not (np.isfinite(s) and s > 0):
        raise QuatrigError(f"scale must be a positive number or 'auto', got {scale!r}")
    return ScaleChoice(s, "given", f"scale {s:g} given")


def _unit_name(scale: float) -> str | None:
    """The name in UNITS of a scale (metres per unit), or None."""
    return next((u for u, m in UNITS.items() if abs(scale - m) <= 1e-12 * m), None)


def _source_extras(clips: list[Clip], choice: ScaleChoice) -> dict:
    """What ``asset.extras.quatrig`` says about the file the clips came from (so BVH gets its units back).

    Clips read from BVH: ``source`` 'bvh', ``source_scale`` (metres per source unit, the scale used),
    ``source_unit`` ('cm', … or None) and ``source_channels`` (each joint's channel names, when the clips
    share them).  Clips read from a glTF quatrig wrote from a BVH and written again at scale 1 keep those;
    otherwise nothing.
    """
    metas = [c.metadata if isinstance(c.metadata, dict) else {} for c in clips]
    if all("bvh" in m for m in metas):
        unit = choice.unit if choice.unit in UNITS else _unit_name(choice.scale)
        out = {"source": "bvh", "source_scale": choice.scale, "source_unit": unit}
        return {**out, **_same_channels([_bvh_channels(c) for c in clips])}
    if choice.scale != 1.0:
        return {}
    found, channels = [], []
    for m in metas:
        g = m.get("gltf")
        ours = g.get("quatrig") if isinstance(g, dict) else None
        if not isinstance(ours, dict) or ours.get("source") != "bvh":
            return {}
        ss, su = ours.get("source_scale"), ours.get("source_unit")
        if not (isinstance(ss, (int, float)) and not isinstance(ss, bool) and np.isfinite(ss) and ss > 0):
            return {}
        found.append((float(ss), su if isinstance(su, str) else None))
        channels.append(ours.get("source_channels"))
    if not found or len(set(found)) != 1:
        return {}
    out = {"source": "bvh", "source_scale": found[0][0], "source_unit": found[0][1]}
    return {**out, **_same_channels(channels)}


def _bvh_channels(clip: Clip) -> list | None:
    """``[[joint name, [channel, ...]], ...]`` of a clip read from BVH (its channel layout as the BVH writer
    takes it), in skeleton order, End Sites left out; or None.  Pairs, not a dict: the glTF library drops empty
    lists from a dict, and a joint with ``CHANNELS 0`` must stay listed."""
    from ..bvh._write import _stored_layout

    sk = clip.skeleton
    layout = _stored_layout(clip)
    if layout is None or len(set(sk.names)) != len(sk.names):
        return None
    return [[n, list(ch)] for n, ch, end in zip(sk.names, layout, sk.end_sites, strict=True) if ch or not end]


def _same_channels(channels: list) -> dict:
    """``{"source_channels": ...}`` when every clip has the same BVH channels per joint, else nothing (the BVH
    written back from the glTF then lists each joint's channels in the order they had)."""
    if not channels or not isinstance(channels[0], list) or any(c != channels[0] for c in channels[1:]):
        return {}
    return {"source_channels": channels[0]}


def _meshes_to_write(mesh, clips, mesh_type, body_mesh) -> list:
    """The SkinnedMesh list ``mesh=`` asks for: the clip's own meshes or the generated body (True), none (False),
    or the given mesh(es)."""
    if mesh is False or mesh is None:
        return []
    if mesh is True:
        own = getattr(clips[0], "meshes", ())
        return list(own) if own else [body_mesh()]
    given = [mesh] if isinstance(mesh, mesh_type) else list(mesh) if isinstance(mesh, (list, tuple)) else [mesh]
    for m in given:
        if not isinstance(m, mesh_type):
            raise QuatrigError(f"mesh must be True, False, a SkinnedMesh or a list of them, got {type(m).__name__}")
    return given


def _file_mode(path: Path) -> int:
    """The mode a new file would get (0o666 less the umask), or the existing file's."""
    try:
        return path.stat().st_mode & 0o777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def _atomic_write(path: Path, data: bytes) -> None:
    """Write to a temporary file beside ``path``, then rename it into place (errors name ``path``)."""
    mode = _file_mode(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    except OSError as exc:
        raise QuatrigError(f"{path}: cannot write ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write(
    clip,
    path,
    *,
    scale=None,
    mesh=True,
    fps: float | None = None,
    name: str | None = None,
    progress: bool | None = None,
) -> WriteReport:
    """Write one clip, or several clips on one skeleton, to a .glb or .gltf (+ .bin) file.

    Parameters
    ----------
    clip : Clip or list of Clip
        Several clips become several animations (named after the clips) over one
        skeleton; their skeletons must have the same joints and rest pose.
    path : str or os.PathLike
        ``.glb`` (one binary file) or ``.gltf`` (JSON, with ``<stem>.bin`` beside it).
        The caller (``quatrig.save``) decides about overwriting ``path``; a ``.bin``
        that exists while the ``.gltf`` does not is never replaced.
    scale : float or 'auto' or None
        Metres per unit of the clip; positions are multiplied by it.  'auto':
        :func:`~quatrig.io.gltf.infer_scale` from the figure's height (first clip).  None (default):
        1 for clips read from glTF (already metres), else 'auto'.
    mesh : bool, SkinnedMesh or list of SkinnedMesh
        True: the first clip's own ``clip.meshes`` (with UVs, materials and textures), or a
        generated capsule body (:func:`quatrig.mesh.body_mesh`) when it has none; False: the
        skeleton only; a :class:`~quatrig.mesh.SkinnedMesh` or a list of them (in the clip's units)
        is used as given.
    fps : float, optional
        Resample every clip to this rate first (default: frames and keys as they are).
    name : str, optional
        Name of the scene and the mesh (default: the first clip's name, or 'quatrig').
    progress : bool, optional
        Show a progress bar (default: on a terminal, for long clips).

    Returns
    -------
    WriteReport
        The chosen scale and what was written.

    Notes
    -----
    Rotations are written as x, y, z, w unit quaternions (float32), sign-continuous
    for LINEAR; times are float32 seconds and must stay strictly increasing there.
    Tracks with a 'cubic' interpolant and tangents become CUBICSPLINE (tangents × scale
    for translations); other interpolants glTF lacks are sampled at ``fps`` (30) and
    written LINEAR.  Clips starting before 0 s are shifted to start at 0 (glTF times are ≥ 0).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from quatrig import FrameClip
    >>> from quatrig.figures import humanoid
    >>> sk = humanoid()
    >>> sk = sk.replace(offsets=sk.offsets * 100)  # centimetres
    >>> rot = np.tile(sk.rest_rotations, (10, 1, 1))  # (frames, joints, 4)
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> report = write(FrameClip(sk, rot, name="still"), d / "still.glb")
    >>> report.scale, report.unit, report.animations, report.n_joints
    (0.01, 'cm', ['still'], 31)
    >>> report = write([FrameClip(sk, rot, name="a"), FrameClip(sk, rot[:4], name="b")], d / "two.gltf",
    ...                scale=0.01, mesh=False)
    >>> report.animations, report.bin_path.name, report.n_vertices
    (['a', 'b'], 'two.bin', 0)
    """
    import pygltflib as pg

    from ..._progress import Progress
    from ...mesh import SkinnedMesh, body_for

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise QuatrigError(f"{path}: expected a .glb or .gltf file name")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise QuatrigError(f"fps must be a positive number, got {fps}")
    if not path.parent.is_dir():
        why = "does not exist" if not path.parent.exists() else "is not a folder"
        raise QuatrigError(f"{path}: cannot write, folder {path.parent} {why}")
    clips = _as_clips(clip)
    sk = clips[0].skeleton
    nj = len(sk)
    choice = _resolve_scale(scale, sk, clips)
    s = choice.scale
    bin_path = path.with_suffix(".bin") if suffix == ".gltf" else None
    if bin_path is not None and bin_path.exists() and not path.exists():
        raise QuatrigError(f"{bin_path} exists and would be overwritten by the buffer of {path.name}; "
                           "move it away or choose another name")  # fmt: skip
    title = name or clips[0].name or "quatrig"
    buf = _Buffers(pg)

    # ---------------------------------------------------------------- nodes
    children: list[list[int]] = [[] for _ in range(nj)]
    for j, p in enumerate(sk.parents):
        if p >= 0:
            children[p].append(j)
    nodes = []
    for j in range(nj):
        node = pg.Node(name=sk.names[j], children=children[j] or [])
        off = sk.offsets[j] * s
        if np.any(off != 0):
            node.translation = [float(v) for v in off]
        q = sk.rest_rotations[j]
        if not np.allclose(q, [1, 0, 0, 0], atol=0, rtol=0):
            node.rotation = [float(v) for v in _unit_xyzw(q)]
        if sk.end_sites[j]:  # read back into skeleton.end_sites (BVH End Sites again)
            node.extras = {"quatrig": {"end_site": True}}
        nodes.append(node)
    scene_nodes = list(sk.roots)

    # ---------------------------------------------------------------- skinned meshes
    to_write = _meshes_to_write(mesh, clips, SkinnedMesh,  # the rest pose, or the first frame if only it stands
                                lambda: body_for(sk, clip=clips[0]).replace(name=f"{title}_body"))  # fmt: skip
    written = write_meshes(pg, buf, to_write, sk, s, title, nj)
    meshes, skins, materials = written["meshes"], written["skins"], written["materials"]
    n_vertices = written["n_vertices"]
    nodes.extend(written["nodes"])
    scene_nodes.extend(range(nj, nj + len(written["nodes"])))

    # ---------------------------------------------------------------- animations
    names = _unique_names(clips)
    moving: set[tuple[int, str]] | None = None
    if len(clips) > 1:  # every animation keys every joint any of them moves (engines keep the last pose otherwise)
        moving = set()
        for c in clips:
            chans, _ = _channels_of(c, fps, None)
            moving |= {(j, p) for j, p, *_ in chans}
    animations = []
    shifts = []
    total_keys = sum(getattr(c, "n_keys", None) or len(c.frame_times) * nj for c in clips)
    with Progress(total_keys, "writing glTF", enabled=progress if progress is not None else
                  (None if total_keys > 200_000 else False), unit="keys") as bar:  # fmt: skip
        for c, anim_name in zip(clips, names, strict=True):
            chans, c2 = _channels_of(c, fps, moving)
            if not chans:  # glTF wants ≥ 1 channel: key the first root's rest rotation
                r = sk.roots[0]
                chans = [(r, "rotation", np.array([c2.start]), sk.rest_rotations[r][None], "step", None)]
            start = min(float(ch[2][0]) for ch in chans)
            shift = -start if start < 0 else 0.0
            shifts.append(shift)
            samplers, channels = [], []
            time_cache: dict[bytes, int] = {}
            for j, tpath, times, values, interp, tangents in chans:
                t32 = _f32_times(np.asarray(times) + shift, f"clip {anim_name!r}, joint {sk.names[j]!r}")
                key = t32.tobytes()
                if key not in time_cache:
                    time_cache[key] = buf.add(t32, "SCALAR", minmax=True)
                values = np.asarray(values, dtype=np.float64)
                if tpath == "rotation":
                    v = _unit_xyzw(values)
                    tan = None if tangents is None else to_xyzw(np.asarray(tangents)).astype(np.float32)
                    gl_type = "VEC4"
                else:
                    v = (values * s).astype(np.float32)
                    tan = None if tangents is None else (np.asarray(tangents) * s).astype(np.float32)
                    gl_type = "VEC3"
                if interp == "cubic":
                    v = np.stack([tan[:, 0], v, tan[:, 1]], axis=1).reshape(-1, v.shape[1])
                out_acc = buf.add(np.ascontiguousarray(v), gl_type)
                samplers.append(pg.AnimationSampler(input=time_cache[key], output=out_acc,
                                                    interpolation=_GLTF_INTERP[interp]))  # fmt: skip
                channels.append(pg.AnimationChannel(sampler=len(samplers) - 1,
                                                    target=pg.AnimationChannelTarget(node=j, path=tpath)))  # fmt: skip
                bar.update(len(times))
            animations.append(pg.Animation(name=anim_name, samplers=samplers, channels=channels))

    blob = buf.finish()
    doc = pg.GLTF2(
        asset=pg.Asset(
            generator="quatrig",
            version="2.0",
            extras={"quatrig": {"scale": s, "unit": choice.unit, **_source_extras(clips, choice)}},
        ),
        scene=0,
        scenes=[pg.Scene(name=title, nodes=scene_nodes)],
        nodes=nodes,
        meshes=meshes,
        skins=skins,
        materials=materials,
        textures=written["textures"],
        images=written["images"],
        samplers=written["samplers"],
        animations=animations,
        accessors=buf.accessors,
        bufferViews=buf.views,
        buffers=[pg.Buffer(byteLength=len(blob))],
    )
    if bin_path is not None:
        doc.buffers[0].uri = quote(bin_path.name)
        _atomic_write(bin_path, blob)
        _atomic_write(path, doc.to_json(indent=1).encode("utf-8"))
    else:
        _atomic_write(path, pack_glb(doc.to_json(separators=(",", ":")).encode("utf-8"), blob))
    return WriteReport(path=path, bin_path=bin_path, scale=s, unit=choice.unit, scale_reason=choice.reason,
                       animations=names, n_joints=nj, n_vertices=n_vertices, time_shifts=shifts)  # fmt: skip
